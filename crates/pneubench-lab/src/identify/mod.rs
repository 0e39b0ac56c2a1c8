//! Identification of the rig from logs (thesis sections 3.2 and 4.5), done in software.
//!
//! Experiments ([`run_experiments`], open loop on the simulated rig; each writes one log):
//!
//! - `valve_step`: the piston held at the back stop, chamber 2's valve stepped from 0 to half
//!   the maximum pressure (section 3.2: the piston at the end so it cannot move);
//! - `constant_forward_Npsi`, `constant_backward_Npsi`: one chamber at a constant 15, 20, 25, 30,
//!   35 psi, the other vented, from rest at one end (section 4.5);
//! - `valve_prbs`: the same held piston, chamber 2 driven by a pseudo-random binary sequence
//!   (PRBS-9, 20 ms bits, 15 to 55 % of the maximum pressure) for a general fit of the valve;
//! - `ramp_forward`, `ramp_backward`: the pressure force raised slowly from zero until the piston
//!   breaks away;
//! - `vent_pulse_chamberC_Nms`: from both chambers vented, the piston held at a stop, one
//!   chamber's command at half the maximum pressure for 3 to 60 ms, then vent (`pulse`: a dead
//!   time on reopening from vent blocks the pulses shorter than it; an always-on one passes
//!   them all, delayed).
//!
//! Fits ([`fit`]):
//!
//! - valve: first order plus dead time (eq. 3.9, MATLAB `procest` P1D): for each dead time on
//!   the sample grid, gain K in closed form and time constant tau by golden-section search on
//!   the squared error; the dead time of least error wins. 95 % intervals for K and tau from the
//!   analytic Jacobian at the optimum (`s^2 (J'J)^-1`, by SVD of J; Student t quantile with
//!   n - 3 degrees of freedom); for the dead time, +-1 sample;
//! - viscous and Coulomb friction per direction: eq. 3.5 with one chamber driven,
//!   `m x'' + mu_v x' + mu_c = F`, integrated twice from breakaway (v = 0) so that it is linear
//!   in (m, mu_v, mu_c) and needs no differentiation of the encoder; least squares over the five
//!   runs of a direction (by SVD, not the normal equations), F from the pressure sensor times the
//!   piston area. 95 % intervals from the regression, Student t with n - 3 degrees of freedom
//!   (optimistic: the integrated residuals are correlated);
//! - static friction per direction: the pressure force at breakaway (the first encoder count
//!   change), from a line fitted to the force over the 0.3 s before it;
//! - the valve again from the PRBS run, by simulation error of the discrete model (a cross-check
//!   of the step fit, reported beside it).
//!
//! Logs are CSV with the columns `t_s, command1_pa, command2_pa, p1_sensor_pa, p2_sensor_pa,
//! encoder_counts, x_m`; `experiments.toml` beside them says what each is and the geometry.
//!
//! The module tree: `plan` (the experiments, [`plans`], and when a run ends), the runners
//! (`sim`: [`run_experiments`] on the simulated rig; `board`: [`run_on_board`] through the
//! host), `log` (the log types and their files, [`read`], [`write()`]), the fits (`valve`,
//! `friction`, and `fit`, which runs them all: [`fit`]) and `stats`, their numerics: least
//! squares by singular value decomposition (nalgebra), Student t quantiles for the 95 %
//! intervals (statrs), golden-section search (argmin).

mod board;
mod discriminate;
mod fit;
mod friction;
mod log;
mod plan;
mod pulse;
mod sim;
mod stats;
mod valve;

pub use board::run_on_board;
pub use discriminate::{
    Discrimination, IdleChamberTest, LARGEST_DEAD_VOLUME_M3, MIN_RISE_PA, NOISE_SIGMAS,
    NotExcluded, discriminate, idle_chamber_test,
};
pub use fit::{Estimate, Estimates, fit};
pub use log::{
    Log, LogKind, LogRow, LogSpec, Manifest, log_from_reader, manifest_from_str, read, write,
};
pub use plan::{CONSTANT_PRESSURES_PSI, Plan, STOP_BEFORE_END_M, Start, plans};
pub use pulse::{
    MARGIN_SAMPLES, PULSE_LENGTHS_S, PulseResult, PulseTest, SMOOTHING_SAMPLES, pulse_test,
};
pub use sim::run_experiments;

/// Why identification failed.
#[derive(Debug, thiserror::Error)]
pub enum IdentifyError {
    /// A file could not be read or written.
    #[error("{path}: {cause}")]
    Io {
        /// The file.
        path: String,
        /// Why.
        cause: String,
    },
    /// A log cannot be fitted.
    #[error("{file}: {why}")]
    BadLog {
        /// The log.
        file: String,
        /// What is wrong and what the fit needs.
        why: String,
    },
}
