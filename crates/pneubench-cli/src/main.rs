//! `pneubench`: the command-line shell over the pneubench libraries. One module per
//! subcommand; each parses its arguments, calls a library and reports.

mod board;
mod calibrate;
mod campaign;
mod host;
mod host_axes;
mod identify;
mod igtl;
mod output;
mod pil;
mod simulate;
mod stage;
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
    /// Run a test matrix (built-in `thesis`, `faults`, `control`, `tune_chapter_5`, `tune_robust`, `tune_held_out`, or a campaign file) and
    /// write its results and report.
    Campaign(campaign::Args),
    /// Run the emulated servo board over Bowler (TCP or a pseudo-terminal).
    Board(board::Args),
    /// Drive a servo board, emulated or real, over Bowler.
    Host(host::Args),
    /// Identify the rig's valve and friction from experiment logs.
    Identify(identify::Args),
    /// Tune a scheme's gains over a case set.
    Tune(tune::Args),
    /// Fit candidate plants on the thesis's chapter 5 and score them on its held-out tables.
    Calibrate(calibrate::Args),
    /// Run the firmware in QEMU processor-in-the-loop against the simulated plant.
    Pil(pil::Args),
    /// Serve OpenIGTLink (3D Slicer) in front of a servo board: targets in, pose and state out.
    Igtl(igtl::Args),
    /// The bench, live in a browser (or a finished run for review).
    View(view::Args),
    /// Run a stage campaign: cases that move several axes of one board together.
    Stage(stage::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // The commands that write output sets stop cleanly on SIGINT/SIGTERM; the others (the
    // board, servers) install their own handler.
    let writes_output = matches!(
        cli.command,
        Command::Simulate(_)
            | Command::Campaign(_)
            | Command::Host(_)
            | Command::Identify(_)
            | Command::Tune(_)
            | Command::Calibrate(_)
            | Command::Stage(_)
    );
    output::quiet_on_broken_stdout();
    if writes_output && let Err(error) = output::install_signal_handler() {
        eprintln!("error: {error:#}");
        return ExitCode::FAILURE;
    }
    let result = match cli.command {
        Command::Simulate(args) => simulate::run(args),
        Command::Campaign(args) => campaign::run(args),
        Command::Board(args) => board::run(args),
        Command::Host(args) => host::run(args),
        Command::Identify(args) => identify::run(args),
        Command::Tune(args) => tune::run(args),
        Command::Calibrate(args) => calibrate::run(args),
        Command::Pil(args) => pil::run(args),
        Command::Igtl(args) => igtl::run(args),
        Command::View(args) => view::run(args),
        Command::Stage(args) => stage::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            // An error that a signal caused: the handler exits with 130 and says what was kept.
            output::wait_for_signal_exit();
            eprintln!("error: {error:#}");
            ExitCode::FAILURE
        }
    }
}
