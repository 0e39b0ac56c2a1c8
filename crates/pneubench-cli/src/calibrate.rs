//! `pneubench calibrate [--candidates FILE] [--only NAME,...] [--budget N] [--threads N]
//! [--seed N] [--weights pattern=5,final=0.5,time=1,sine=1] --out DIR [--format json]`.

use crate::output::{CANCELLED, Format, Transaction};
use anyhow::Context;
use pneubench_lab::calibrate::candidates::BUILTIN_CANDIDATES;
use pneubench_lab::calibrate::loss::LossWeights;
use pneubench_lab::calibrate::targets::Setup;
use pneubench_lab::calibrate::{Settings, calibrate, html, load_candidates, output};
use pneubench_sim::config::read_bounded;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;

/// Most evaluations per candidate.
const MAX_BUDGET: usize = 100_000;
/// Largest candidates file, bytes.
const MAX_CANDIDATES_BYTES: u64 = 1 << 20;

/// Arguments of `calibrate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A candidates file [default: the built-in one, crates/pneubench-lab/calibrate/candidates.toml].
    #[arg(long)]
    candidates: Option<PathBuf>,
    /// Calibrate only these candidates (comma-separated names).
    #[arg(long, value_delimiter = ',')]
    only: Option<Vec<String>>,
    /// Loss evaluations per candidate (each runs the fitted tables once).
    #[arg(long, default_value_t = 60)]
    budget: usize,
    /// Worker threads [default: all cores].
    #[arg(long)]
    threads: Option<usize>,
    /// Seed of the search.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Loss weights, `NAME=VALUE` comma-separated: pattern (per mismatch), final (per count),
    /// time (per 0.1 s), sine (per ln 1.3), band_mm, overshoot_threshold_mm.
    #[arg(long, value_delimiter = ',')]
    weights: Vec<String>,
    /// Output directory: calibration.json, calibration.csv, ranking.json, NAME.toml per candidate,
    /// report.html, manifest.json.
    #[arg(long)]
    out: PathBuf,
    /// What to print: the ranking table (text) or calibration.json (json).
    #[arg(long, value_enum, default_value = "text")]
    format: Format,
}

fn parse_weights(items: &[String]) -> anyhow::Result<LossWeights> {
    let mut w = LossWeights::default();
    for item in items {
        let (name, value) = item
            .split_once('=')
            .with_context(|| format!("--weights {item}: expected NAME=VALUE"))?;
        let value: f64 = value
            .trim()
            .parse()
            .with_context(|| format!("--weights {item}: `{value}` is not a number"))?;
        let slot = match name.trim() {
            "pattern" => &mut w.pattern,
            "final" => &mut w.final_position,
            "time" => &mut w.time,
            "sine" => &mut w.sine,
            "band_mm" => &mut w.band_mm,
            "overshoot_threshold_mm" => &mut w.overshoot_threshold_mm,
            other => anyhow::bail!(
                "--weights: unknown weight `{other}` (pattern, final, time, sine, band_mm, \
                 overshoot_threshold_mm)"
            ),
        };
        *slot = value;
    }
    w.validate()
        .map_err(|e| anyhow::anyhow!("--weights: {e}"))?;
    Ok(w)
}

/// Runs `calibrate`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let started = Instant::now();
    anyhow::ensure!(
        (1..=MAX_BUDGET).contains(&args.budget),
        "--budget {}: expected 1 to {MAX_BUDGET}",
        args.budget
    );
    if let Some(threads) = args.threads {
        anyhow::ensure!(
            (1..=pneubench_lab::runner::MAX_THREADS).contains(&threads),
            "--threads {threads}: expected 1 to {}",
            pneubench_lab::runner::MAX_THREADS
        );
    }
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let weights = parse_weights(&args.weights)?;
    let (text, origin) = match &args.candidates {
        Some(path) => (
            read_bounded(path, MAX_CANDIDATES_BYTES)
                .with_context(|| format!("cannot read candidates {}", path.display()))?,
            path.display().to_string(),
        ),
        None => (
            BUILTIN_CANDIDATES.to_string(),
            "built-in candidates".to_string(),
        ),
    };
    let setup = Setup::thesis()?;
    let (candidates, skipped) = load_candidates(&setup, &text, &origin, args.only.as_deref())?;
    let transaction = Transaction::dir(&args.out)?;
    let settings = Settings {
        budget: args.budget,
        seed: args.seed,
        threads,
        weights,
    };
    let total: u64 = candidates
        .iter()
        .map(|c| {
            if c.free.is_empty() {
                1
            } else {
                args.budget as u64
            }
        })
        .sum();
    let bar = if std::io::stderr().is_terminal() {
        let bar = indicatif::ProgressBar::new(total);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} evaluations  {elapsed}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar
    } else {
        indicatif::ProgressBar::hidden()
    };
    let progress = || bar.inc(1);
    let calibration = calibrate(
        &setup,
        &candidates,
        skipped,
        &settings,
        &CANCELLED,
        &progress,
    )?;
    bar.finish_and_clear();
    let json = output::to_json(&calibration)?;
    transaction.write("calibration.json", json.as_bytes())?;
    transaction.write("calibration.csv", &output::to_csv(&calibration)?)?;
    transaction.write(
        "ranking.json",
        output::ranking_json(&calibration)?.as_bytes(),
    )?;
    for c in &calibration.candidates {
        transaction.write(
            &format!("{}.toml", c.name),
            output::fitted_toml(c).as_bytes(),
        )?;
    }
    transaction.write("report.html", html::report_html(&calibration).as_bytes())?;
    transaction.commit()?;
    match args.format {
        Format::Json => {
            for c in &calibration.candidates {
                for w in &c.warnings {
                    eprintln!("warning: {w}");
                }
            }
            for s in &calibration.skipped {
                eprintln!("warning: skipped {}: {}", s.name, s.reason);
            }
            print!("{json}");
        }
        Format::Text => {
            print!("{}", output::ranking_table(&calibration));
            println!(
                "{} candidates in {:.1} s; wrote {}/calibration.json, calibration.csv, \
                 ranking.json, report.html, NAME.toml per candidate, manifest.json",
                calibration.candidates.len(),
                started.elapsed().as_secs_f64(),
                args.out.display()
            );
        }
    }
    Ok(())
}
