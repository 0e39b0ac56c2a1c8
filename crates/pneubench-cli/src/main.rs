//! `pneubench`: the command-line shell over the pneubench libraries. One module per
//! subcommand; each parses its arguments, calls a library and reports.

mod campaign;
mod output;
mod simulate;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Develop and test position control of MRI-compatible pneumatic actuators.
#[derive(Debug, Parser)]
#[command(name = "pneubench", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run one experiment on the simulated rig.
    Simulate(simulate::Args),
    /// Run a test matrix (built-in `thesis`, or a campaign file) and write its report.
    Campaign(campaign::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Simulate(args) => simulate::run(args),
        Command::Campaign(args) => campaign::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error:#}");
            ExitCode::FAILURE
        }
    }
}
