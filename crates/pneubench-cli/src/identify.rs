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
    /// Run the identification experiments on the simulated rig of CONFIG (or on a board with
    /// --connect) and write their logs.
    Run {
        /// The rig (`[plant]`: its geometry and maximum pressure for a board) and control rate.
        config: PathBuf,
        /// Where the logs and experiments.toml go.
        #[arg(long)]
        out: PathBuf,
        /// Run on a board instead: tcp://HOST:PORT or serial:///dev/ttyX?baud=N.
        #[arg(long)]
        connect: Option<String>,
        /// Frame format of the board's link.
        #[arg(long, value_enum, default_value = "checksum")]
        framing: crate::board::FramingArg,
    },
    /// Fit the logs of DIR: valve gain, time constant and dead time; friction per direction.
    Fit {
        /// A directory written by `identify run`.
        dir: PathBuf,
        /// What to print: the estimates as a `[plant]` TOML section with their 95 % intervals in
        /// comments (text), or one JSON object keyed by the `[plant]` names, each estimate with
        /// `value`, `ci95_low` and `ci95_high`, and the fit's residuals (json).
        #[arg(long, value_enum, default_value = "text")]
        format: Format,
    },
}

/// Runs `identify`.
pub fn run(args: Args) -> anyhow::Result<()> {
    match args.action {
        Action::Run {
            config,
            out,
            connect,
            framing,
        } => {
            let experiment = Experiment::from_path(&config)?;
            let transaction = crate::output::Transaction::dir(&out)?;
            let (manifest, logs) = match connect {
                None => identify::run_experiments(&experiment),
                Some(url) => {
                    let link =
                        pneubench_link::connect(&url, std::time::Duration::from_millis(500))?;
                    let mut client = pneubench_host::Client::new(link, framing.framing());
                    identify::run_on_board(&mut client, &experiment.plant.rig, experiment.period_s)
                        .map_err(|e| anyhow::anyhow!("identification on {url}: {e}"))?
                }
            };
            identify::write(transaction.path(), &manifest, &logs)?;
            transaction.commit()?;
            println!(
                "wrote {} logs and experiments.toml to {}",
                logs.len(),
                out.display()
            );
        }
        Action::Fit { dir, format } => {
            let (manifest, logs) = identify::read(&dir)?;
            let estimates = identify::fit(&manifest, &logs)?;
            // Refused unless `simulate` would take the section it prints.
            let section = estimates.to_checked_plant_toml(&dir.display().to_string())?;
            match format {
                Format::Json => println!("{}", serde_json::to_string(&estimates)?),
                Format::Text => print!("{section}"),
            }
        }
    }
    Ok(())
}
