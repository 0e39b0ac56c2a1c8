//! `pneubench campaign NAME|FILE.toml --out DIR`, or `pneubench campaign NAME --dump [FILE]`
//! to write a built-in campaign as a file to start from.

use crate::output::{create_dir, write_atomically};
use anyhow::Context;
use pneubench_lab::campaign::ResultsKind;
use pneubench_lab::report::{ReportInfo, render, utc_now};
use pneubench_lab::results::{Quantity, comparisons, to_csv, to_json};
use pneubench_lab::{Campaign, RunResult};
use pneubench_sim::config::SchemeName;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `campaign`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A built-in campaign (`thesis`, `faults`, `tune_chapter_5`) or a campaign file (TOML).
    campaign: String,
    /// Output directory: results.csv, results.json, report.html, runs/*.csv.
    #[arg(long, required_unless_present = "dump")]
    out: Option<PathBuf>,
    /// Write the built-in campaign's file to FILE [default: NAME.toml] instead of running it
    /// (an existing file is not overwritten).
    #[arg(long, value_name = "FILE", num_args = 0..=1, default_missing_value = "", conflicts_with = "out")]
    dump: Option<PathBuf>,
    /// Worker threads [default: all cores].
    #[arg(long)]
    threads: Option<usize>,
}

/// Runs `campaign`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if let Some(dump) = &args.dump {
        return dump_builtin(&args.campaign, dump);
    }
    let Some(out) = args.out.clone() else {
        anyhow::bail!("--out DIR is needed to run a campaign");
    };
    let started = Instant::now();
    let campaign = Campaign::load(&args.campaign)?;
    if let Some(threads) = args.threads {
        anyhow::ensure!(threads > 0, "--threads must be at least 1");
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build_global()
            .context("cannot start the worker threads")?;
    }
    let runs_dir = out.join("runs");
    create_dir(&runs_dir)?;

    let bar = if std::io::stdout().is_terminal() {
        let bar = indicatif::ProgressBar::new(campaign.runs.len() as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} runs  {elapsed}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar
    } else {
        indicatif::ProgressBar::hidden()
    };
    let results = campaign.run(Some(&runs_dir), &|| bar.inc(1))?;
    bar.finish_and_clear();

    let faults = campaign.results == ResultsKind::Faults;
    let csv = if faults {
        pneubench_lab::faults::to_csv(&results)?
    } else {
        to_csv(&results)?
    };
    write_atomically(&out.join("results.csv"), &csv)?;
    write_atomically(
        &out.join("results.json"),
        (to_json(&campaign, &results)? + "\n").as_bytes(),
    )?;
    let info = ReportInfo {
        command: format!(
            "pneubench campaign {} --out {}",
            args.campaign,
            out.display()
        ),
        date: utc_now(),
    };
    write_atomically(
        &out.join("report.html"),
        render(&campaign, &results, &info).as_bytes(),
    )?;

    if faults {
        print_faults(&results);
    } else {
        print_summary(&campaign, &results);
    }
    println!(
        "{} runs in {:.2} s; wrote {}/results.csv, results.json, report.html, runs/",
        results.len(),
        started.elapsed().as_secs_f64(),
        out.display()
    );
    Ok(())
}

/// Writes the text of a built-in campaign to `path` (`NAME.toml` when empty), refusing to
/// overwrite a file.
fn dump_builtin(name: &str, path: &std::path::Path) -> anyhow::Result<()> {
    let Some(text) = pneubench_lab::campaign::builtin(name) else {
        let names: Vec<&str> = pneubench_lab::campaign::BUILTIN
            .iter()
            .map(|(n, _)| *n)
            .collect();
        anyhow::bail!(
            "--dump: no built-in campaign `{name}` (built-in: {})",
            names.join(", ")
        );
    };
    let path = if path.as_os_str().is_empty() {
        PathBuf::from(format!("{name}.toml"))
    } else {
        path.to_path_buf()
    };
    let mut file = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&path)
        .with_context(|| {
            format!(
                "--dump: cannot create {} (it is not overwritten)",
                path.display()
            )
        })?;
    std::io::Write::write_all(&mut file, text.as_bytes())
        .with_context(|| format!("--dump: cannot write {}", path.display()))?;
    println!(
        "wrote the built-in campaign `{name}` to {}; run it with pneubench campaign {} --out DIR",
        path.display(),
        path.display()
    );
    Ok(())
}

fn print_faults(results: &[RunResult]) {
    println!(
        "{:<30} {:<20} {:>12} {:>14} {:>14} {:>12} {:>5}",
        "fault", "detected as", "detected ms", "safe state ms", "excursion mm", "max kPa", "safe"
    );
    for result in results {
        let o = pneubench_lab::faults::outcome(result);
        let ms = |v: Option<f64>| v.map_or("never".to_string(), |v| format!("{v:.0}"));
        println!(
            "{:<30} {:<20} {:>12} {:>14} {:>14.3} {:>12.0} {:>5}",
            o.fault,
            o.code,
            ms(o.detected_after_ms),
            ms(o.safe_state_after_ms),
            o.max_excursion_mm,
            o.max_pressure_pa / 1000.0,
            o.safe
        );
    }
}

fn show(value: Option<f64>) -> String {
    value.map_or_else(|| "none".to_string(), |v| format!("{v:.3}"))
}

fn print_summary(campaign: &Campaign, results: &[RunResult]) {
    let schemes = [SchemeName::Smc1, SchemeName::Smc2, SchemeName::Smc3];
    let all = comparisons(campaign, results);
    if campaign.tables.is_empty() {
        println!(
            "{:<44} {:>10} {:>10} {:>9} {:>9}",
            "run", "t_band_s", "over_mm", "sse_mm", "rms_mm"
        );
        for r in results {
            let m = &r.outcome.metrics;
            println!(
                "{:<44} {:>10} {:>10} {:>9} {:>9.4}",
                r.spec.id,
                show(m.time_to_band_s),
                m.overshoot_mm.map_or("-".into(), |v| format!("{v:.4}")),
                m.sse_mm.map_or("-".into(), |v| format!("{v:.4}")),
                m.rms_error_mm
            );
        }
        return;
    }
    println!("time to band in s (sine: RMS error in mm), ours (thesis)");
    println!(
        "{:<12} {:>18} {:>18} {:>18}",
        "table", "scheme 1", "scheme 2", "scheme 3"
    );
    for table in &campaign.tables {
        let quantity = if table.rms_error_mm.is_empty() {
            Quantity::TimeToBandS
        } else {
            Quantity::RmsErrorMm
        };
        let cells: Vec<String> = schemes
            .iter()
            .map(|s| {
                let ours = campaign
                    .table_run(table, *s)
                    .and_then(|i| quantity.ours(&results[i].outcome.metrics));
                let thesis = all
                    .iter()
                    .find(|c| c.table == table.id && c.scheme == *s && c.quantity == quantity)
                    .map(|c| format!(" ({:.3})", c.thesis))
                    .unwrap_or_default();
                format!("{}{thesis}", show(ours))
            })
            .collect();
        println!(
            "{:<12} {:>18} {:>18} {:>18}",
            table.id, cells[0], cells[1], cells[2]
        );
    }
}
