//! `pneubench identify run CONFIG.toml --out DIR` and `pneubench identify fit DIR [--format json]`.

use crate::output::Format;
use pneubench_lab::identify;
use pneubench_sim::Experiment;
use std::path::PathBuf;

/// Arguments of `identify`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    action: Action,
}

#[derive(Debug, clap::Subcommand)]
enum Action {
    /// Run the identification experiments on the simulated rig of CONFIG and write their logs.
    Run {
        /// The rig ([plant]) and control rate ([run]).
        config: PathBuf,
        /// Where the logs and experiments.toml go.
        #[arg(long)]
        out: PathBuf,
    },
    /// Fit the logs of DIR: valve gain, time constant and dead time; friction per direction.
    Fit {
        /// A directory written by `identify run`.
        dir: PathBuf,
        /// What to print: the estimates as a [plant] TOML section, or JSON with intervals.
        #[arg(long, value_enum, default_value = "text")]
        format: Format,
    },
}

/// Runs `identify`.
pub fn run(args: Args) -> anyhow::Result<()> {
    match args.action {
        Action::Run { config, out } => {
            let experiment = Experiment::from_path(&config)?;
            let (manifest, logs) = identify::run_experiments(&experiment);
            identify::write(&out, &manifest, &logs)?;
            println!(
                "wrote {} logs and experiments.toml to {}",
                logs.len(),
                out.display()
            );
        }
        Action::Fit { dir, format } => {
            let (manifest, logs) = identify::read(&dir)?;
            let estimates = identify::fit(&manifest, &logs)?;
            match format {
                Format::Json => println!("{}", serde_json::to_string(&estimates)?),
                Format::Text => print!("{}", estimates.to_plant_toml()),
            }
        }
    }
    Ok(())
}
