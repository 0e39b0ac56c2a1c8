//! `pneubench stage CAMPAIGN.toml --out DIR [--format text|json]`: a stage campaign
//! (`pneubench_lab::stage_campaign`): cases that move a stage of several axes on the emulated
//! board of several axes, with `results.csv`, `results.json` and `report.html`.

use crate::output::{Format, Transaction};
use pneubench_lab::stage_campaign::{StageCampaign, report_html, results_csv};
use std::path::PathBuf;

/// Arguments of `stage`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The stage campaign file.
    campaign: PathBuf,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
    /// What to print on stdout.
    #[arg(long, value_enum, default_value = "text")]
    format: Format,
}

/// Runs `stage`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let transaction = Transaction::dir(&args.out)?;
    let text = pneubench_sim::config::read_bounded(&args.campaign, 4 << 20)
        .map_err(|e| anyhow::anyhow!("cannot read {}: {e}", args.campaign.display()))?;
    let campaign = StageCampaign::from_toml_str(&text, &args.campaign.display().to_string())?;
    let results = campaign.run()?;
    transaction.write("results.csv", results_csv(&results).as_bytes())?;
    let json = serde_json::to_string_pretty(&results)? + "\n";
    transaction.write("results.json", json.as_bytes())?;
    transaction.write(
        "report.html",
        report_html(&campaign.name, &results).as_bytes(),
    )?;
    transaction.commit()?;
    match args.format {
        Format::Json => println!("{}", serde_json::to_string(&results)?),
        Format::Text => {
            for r in &results {
                let opt =
                    |v: Option<f64>, s: f64| v.map_or("-".into(), |v| format!("{:.4}", v * s));
                println!(
                    "{}: worst final error {:.4} mm, arrival spread {} ms, largest distance from the line {} mm{}",
                    r.name,
                    r.stage.worst_final_error_mm,
                    opt(r.stage.arrival_spread_s, 1e3),
                    opt(r.stage.max_path_deviation_mm, 1.0),
                    r.fault_axis
                        .map_or(String::new(), |a| format!("; fault on axis {a}"))
                );
            }
            println!(
                "wrote {}/results.csv, results.json, report.html, manifest.json",
                args.out.display()
            );
        }
    }
    Ok(())
}
