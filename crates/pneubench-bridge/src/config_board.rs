//! The checks of `board_axis` over a stage's axes (see [`crate::config`]).

use crate::config::{AxisConfig, BoardSpec, invalid};
use pneubench_sim::config::ConfigError;

/// Two axes on one axis of one board, or a simulated board of several axes whose
/// `board_axis` values are not 0 to n - 1.
pub(crate) fn check_board_axes(axes: &[AxisConfig], origin: &str) -> Result<(), ConfigError> {
    for (i, a) in axes.iter().enumerate() {
        // An axis without board_axis has a board (a link) of its own.
        let Some(k) = a.board_axis else { continue };
        if usize::from(k) >= crate::frame::MAX_AXES {
            return Err(invalid(
                origin,
                "axes",
                "board_axis",
                k,
                &format!("0 to 3 (a board has at most 4 axes; {})", a.name),
            ));
        }
        let same = axes[..i]
            .iter()
            .find(|b| b.board == a.board && b.board_axis == Some(k));
        if let Some(b) = same {
            return Err(invalid(
                origin,
                "axes",
                "board_axis",
                k,
                &format!(
                    "an axis of the board that no other stage axis drives ({} and {} both drive it)",
                    b.name, a.name
                ),
            ));
        }
    }
    let mut simulated: Vec<u8> = axes
        .iter()
        .filter(|a| a.board == Some(BoardSpec::Simulated))
        .filter_map(|a| a.board_axis)
        .collect();
    simulated.sort_unstable();
    if simulated
        .iter()
        .enumerate()
        .any(|(i, k)| usize::from(*k) != i)
    {
        return Err(invalid(
            origin,
            "axes",
            "board_axis",
            &simulated,
            "for the simulated board of several axes, each of 0 to n - 1 once (board = \"sim\" axes that set board_axis make that one board)",
        ));
    }
    Ok(())
}
