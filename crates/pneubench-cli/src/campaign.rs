//! `pneubench campaign NAME|FILE.toml --out DIR`.

use std::path::PathBuf;

/// Arguments of `campaign`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A built-in campaign (`thesis`) or a campaign file (TOML).
    campaign: String,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
}

/// Runs `campaign`.
pub fn run(args: Args) -> anyhow::Result<()> {
    anyhow::bail!(
        "campaign {} -> {}: not built yet",
        args.campaign,
        args.out.display()
    )
}
