//! `pneubench campaign NAME|FILE.toml --out DIR`, or `pneubench campaign NAME --dump [FILE]`
//! to write a built-in campaign as a file to start from; `--shard K/N` runs one part,
//! `pneubench campaign merge DIR... --out DIR` joins the parts ([`shard`]), and `--slurm`
//! writes (and with `--submit` submits) the sharded campaign as Slurm jobs ([`slurm`]).

mod shard;
mod slurm;

use crate::output::{CANCELLED, Transaction};
use anyhow::Context;
use pneubench_lab::RunResult;
use pneubench_lab::campaign::ResultsKind;
use pneubench_lab::campaign::{MAX_PLAN_RUNS, Plan, RunSet};
use pneubench_lab::faults::FaultOutcome;
use pneubench_lab::report::{Kept, MAX_TABLE_RUNS, ReportInfo, render_kept, selection, utc_now};
use pneubench_lab::results::{Quantity, ResultsWriter, comparisons_with};
use pneubench_lab::runner::{RunOptions, Shard, TraceOutput, run_streaming};
use pneubench_lab::stats::Observation;
use pneubench_sim::config::SchemeName;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `campaign`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A built-in campaign (`thesis`, `faults`, `control`, `tune_chapter_5`, `tune_robust`, `tune_held_out`) or a campaign file (TOML);
    /// or `merge`, followed by the shard outputs to merge.
    campaign: String,
    /// With `merge`: the shard outputs (directories written with `--shard K/N`).
    #[arg(value_name = "DIR")]
    shard_dirs: Vec<PathBuf>,
    /// Run only part K of N (K from 1 to N): the runs whose index i has i % N = K - 1; the
    /// output is a shard output for `pneubench campaign merge`.
    #[arg(long, value_name = "K/N", conflicts_with = "slurm")]
    shard: Option<String>,
    /// Write the campaign as Slurm jobs (a job array of shards and a merge job that depends
    /// on it) into DIR.slurm/ and print the command that submits them.
    #[arg(long)]
    slurm: bool,
    /// With --slurm: the number of shards [default: 1 per 1000 runs, at most 100].
    #[arg(long, requires = "slurm")]
    shards: Option<usize>,
    /// With --slurm: submit the jobs with sbatch (honouring SLURM_CONF) and return.
    #[arg(long, requires = "slurm")]
    submit: bool,
    /// With --slurm: report the shards of an earlier submission by state and write (and with
    /// --submit, submit) jobs for the failed or missing shards only, and the merge.
    #[arg(long, requires = "slurm")]
    resume: bool,
    /// Output directory: results.csv, results.json, report.html, runs/*.csv, manifest.json.
    #[arg(long, required_unless_present = "dump")]
    out: Option<PathBuf>,
    /// Write the built-in campaign's file to FILE [default: NAME.toml] instead of running it
    /// (an existing file is not overwritten).
    #[arg(long, value_name = "FILE", num_args = 0..=1, conflicts_with = "out")]
    dump: Option<Option<PathBuf>>,
    /// Worker threads [default: all cores].
    #[arg(long)]
    threads: Option<usize>,
    /// Per-run traces: `csv` writes `runs/<id>.csv` for every run, `npy` writes
    /// `runs/<id>.npy` (NumPy structured arrays, bit-exact, a fraction of the CSV's cost);
    /// `none` writes none (the report still draws the runs it shows).
    #[arg(long, value_enum, default_value = "csv")]
    trace: TraceArg,
}

/// Whether to write traces.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TraceArg {
    /// No trace file.
    None,
    /// CSV trace files.
    Csv,
    /// NumPy `.npy` trace files (structured arrays, one field per CSV column).
    Npy,
}

impl TraceArg {
    /// What the campaign runner writes for it.
    pub fn output(self) -> TraceOutput {
        match self {
            Self::None => TraceOutput::None,
            Self::Csv => TraceOutput::Csv,
            Self::Npy => TraceOutput::Npy,
        }
    }
}

/// Runs `campaign`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if let Some(dump) = &args.dump {
        return dump_builtin(&args.campaign, dump.as_deref());
    }
    let Some(out) = args.out.clone() else {
        anyhow::bail!("--out DIR is needed to run a campaign");
    };
    if args.campaign == "merge" {
        return shard::merge(&args.shard_dirs, &out);
    }
    anyhow::ensure!(
        args.shard_dirs.is_empty(),
        "campaign takes one campaign (extra arguments {:?}); to merge shards, run `pneubench \
         campaign merge DIR... --out DIR`",
        args.shard_dirs
    );
    if let Some(threads) = args.threads {
        anyhow::ensure!(
            (1..=pneubench_lab::runner::MAX_THREADS).contains(&threads),
            "--threads {threads}: expected 1 to {}",
            pneubench_lab::runner::MAX_THREADS
        );
    }
    if args.slurm {
        return slurm::run(&args, &out);
    }
    let shard = match &args.shard {
        Some(text) => Some(shard::parse_shard(text)?),
        None => None,
    };
    run_plan(&args, &out, shard)
}

/// Runs the campaign (or one shard of it) into `out`.
fn run_plan(args: &Args, out: &std::path::Path, shard: Option<Shard>) -> anyhow::Result<()> {
    let started = Instant::now();
    let text = pneubench_lab::campaign::campaign_text(&args.campaign)?;
    let plan = Plan::from_toml_str(&text, &args.campaign, MAX_PLAN_RUNS)?;
    plan.check()?;
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let part = shard.unwrap_or(Shard::ALL);
    let count = part.count(plan.len());
    let transaction = Transaction::dir(out)?;
    let staging = transaction.path().to_path_buf();
    let trace = args.trace.output();
    if trace != TraceOutput::None {
        transaction.create_subdir("runs")?;
    }
    let runs_dir = staging.join("runs");

    let bar = if std::io::stdout().is_terminal() {
        let bar = indicatif::ProgressBar::new(count as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} runs  {elapsed}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar
    } else {
        indicatif::ProgressBar::hidden()
    };
    let chosen = selection(&plan);
    let mut kept = Kept::new(&plan);
    let mut writer = ResultsWriter::create(&staging, &plan)?;
    let mut observations = match shard {
        Some(_) => Some(pneubench_lab::shard::ObservationWriter::create(&staging)?),
        None => None,
    };
    let keep_trace = |i: usize| chosen.traces.contains(&i);
    let options = RunOptions {
        traces: Some((&runs_dir, trace)),
        keep_trace: &keep_trace,
        cancel: &CANCELLED,
        threads,
        progress: &|| bar.inc(1),
    };
    run_streaming(&plan, part, &options, |finished| {
        let spec = &finished.spec;
        writer.push(spec, &finished.outcome.metrics, finished.fault.as_ref())?;
        let observation = Observation::of(&finished.outcome.metrics);
        if let Some(o) = &mut observations {
            o.push(finished.index, &observation)?;
        }
        kept.observe_run(
            Some(finished.index),
            spec.case,
            &spec.id,
            &spec.point,
            &observation,
        );
        if let Some(fault) = finished.fault
            && kept.faults.len() < MAX_TABLE_RUNS
        {
            kept.faults.push(fault);
        }
        if chosen.metrics.contains(&finished.index) {
            kept.runs.insert(
                finished.index,
                RunResult {
                    spec: finished.spec.into_owned(),
                    outcome: finished.outcome,
                },
            );
        }
        Ok(())
    })?;
    bar.finish_and_clear();
    let comparisons = comparisons_with(&plan, &|i| kept.metrics(i));
    if let (Some(part), Some(observations)) = (shard, observations) {
        writer.finish(&comparisons)?;
        observations.finish()?;
        shard::write_extras(
            &transaction,
            &plan,
            &args.campaign,
            &text,
            part,
            count,
            trace.name(),
        )?;
        transaction.commit()?;
        println!(
            "shard {}/{}: {count} of {} runs in {:.2} s; wrote {}/results.csv, results.json, \
             {}, {}, {}, {}manifest.json",
            part.k,
            part.n,
            plan.len(),
            started.elapsed().as_secs_f64(),
            out.display(),
            pneubench_lab::shard::OBSERVATIONS_CSV,
            pneubench_lab::shard::CAMPAIGN_TOML,
            pneubench_lab::shard::SHARD_JSON,
            if trace != TraceOutput::None {
                "runs/, "
            } else {
                ""
            }
        );
        return Ok(());
    }
    writer.finish_with(&comparisons, kept.random_summary().as_ref())?;
    let info = ReportInfo {
        command: format!(
            "pneubench campaign {} --out {}",
            args.campaign,
            out.display()
        ),
        date: utc_now(),
    };
    transaction.write("report.html", render_kept(&plan, &kept, &info).as_bytes())?;
    transaction.commit()?;

    if plan.campaign.results == ResultsKind::Faults {
        print_faults(&kept.faults);
    } else {
        print_summary(&plan, &kept);
    }
    println!(
        "{} runs in {:.2} s; wrote {}/results.csv, results.json, report.html, {}manifest.json",
        plan.len(),
        started.elapsed().as_secs_f64(),
        out.display(),
        if trace != TraceOutput::None {
            "runs/, "
        } else {
            ""
        }
    );
    Ok(())
}

/// Writes the text of a built-in campaign to `path` (`NAME.toml` when none is given), refusing
/// to overwrite a file.
fn dump_builtin(name: &str, path: Option<&std::path::Path>) -> anyhow::Result<()> {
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
    let path = match path {
        Some(path) => path.to_path_buf(),
        None => PathBuf::from(format!("{name}.toml")),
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

fn print_faults(outcomes: &[FaultOutcome]) {
    println!(
        "{:<30} {:<20} {:>12} {:>14} {:>14} {:>12} {:>5}",
        "fault", "detected as", "detected ms", "safe state ms", "excursion mm", "max kPa", "safe"
    );
    for o in outcomes {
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

fn print_summary(plan: &Plan, kept: &Kept) {
    let campaign = &plan.campaign;
    let schemes = [SchemeName::Smc1, SchemeName::Smc2, SchemeName::Smc3];
    let all = comparisons_with(plan, &|i| kept.metrics(i));
    print_random(kept);
    if campaign.tables.is_empty() {
        println!(
            "{:<44} {:>10} {:>10} {:>9} {:>9}  fault",
            "run", "t_band_s", "over_mm", "sse_mm", "rms_mm"
        );
        for r in kept.runs.values() {
            let m = &r.outcome.metrics;
            let late = if pneubench_lab::report::entered_late(m) {
                "+"
            } else {
                ""
            };
            println!(
                "{:<44} {:>10} {:>10} {:>9} {:>9.4}  {}",
                r.spec.id,
                format!("{}{late}", show(m.time_to_band_s)),
                m.overshoot_mm.map_or("-".into(), |v| format!("{v:.4}")),
                m.sse_mm.map_or("-".into(), |v| format!("{v:.4}")),
                m.rms_error_mm,
                m.fault_time_s
                    .map_or(String::new(), |t| format!("{} at {t:.3} s", m.fault))
            );
        }
        if kept
            .runs
            .values()
            .any(|r| pneubench_lab::report::entered_late(&r.outcome.metrics))
        {
            println!("(+: entered the band only in the last 5 % of the run)");
        }
        if kept.runs.len() < plan.len() {
            println!(
                "(the first runs of each case; all {} are in results.csv)",
                plan.len()
            );
        }
        return;
    }
    println!(
        "time to band in s (sine: RMS error in mm), ours ({})",
        pneubench_lab::report::reference_word(campaign)
    );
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
                let ours = plan
                    .table_run(table, *s)
                    .and_then(|i| kept.metrics(i))
                    .and_then(|m| quantity.ours(m));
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

/// The random cases' yields and percentiles.
fn print_random(kept: &Kept) {
    for g in kept.finished_groups() {
        let point: Vec<String> = g.point.iter().map(|(k, v)| format!("{k} = {v}")).collect();
        println!(
            "random case {}{}: {} runs, yield {:.2} %; time to band p50 {} p90 {} p99 {} s; final \
             |error| p99 {} mm; worst {}",
            g.case,
            if point.is_empty() {
                String::new()
            } else {
                format!(" ({})", point.join(", "))
            },
            g.runs,
            100.0 * g.yield_fraction,
            show(g.time_to_band_s.p50),
            show(g.time_to_band_s.p90),
            show(g.time_to_band_s.p99),
            show(g.final_abs_error_mm.p99),
            g.worst.first().map_or("-", |w| w.run.as_str())
        );
    }
}
