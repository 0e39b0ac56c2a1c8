//! `pneubench`: the command-line shell over the pneubench libraries. One module per
//! subcommand; each parses its arguments, calls a library and reports.

mod board;
mod campaign;
mod host;
mod identify;
mod output;
mod pil;
mod simulate;
mod tune;
mod view;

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
    /// Run the emulated servo board over Bowler (TCP or a pseudo-terminal).
    Board(board::Args),
    /// Drive a servo board, emulated or real, over Bowler.
    Host(host::Args),
    /// Identify the rig's valve and friction from experiment logs.
    Identify(identify::Args),
    /// Tune a scheme's gains over a case set.
    Tune(tune::Args),
    /// Run the firmware in QEMU processor-in-the-loop against the simulated plant.
    Pil(pil::Args),
    /// The bench, live in a browser (or a finished run for review).
    View(view::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Simulate(args) => simulate::run(args),
        Command::Campaign(args) => campaign::run(args),
        Command::Board(args) => board::run(args),
        Command::Host(args) => host::run(args),
        Command::Identify(args) => identify::run(args),
        Command::Tune(args) => tune::run(args),
        Command::Pil(args) => pil::run(args),
        Command::View(args) => view::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error:#}");
            ExitCode::FAILURE
        }
    }
}
