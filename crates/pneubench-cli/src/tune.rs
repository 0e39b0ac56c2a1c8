//! `pneubench tune CONFIG.toml --scheme smc1|smc2|smc3|psmc|dsmc [--cases FILE.toml] [--held-out
//! FILE.toml|none] [--bound GAIN=LOW:HIGH ...] --out GAINS.toml [--format json]` (GAIN a gain,
//! or for psmc and dsmc a move-profile key).

use crate::output::{Format, Transaction};
use anyhow::Context;
use pneubench_lab::tune::bounds::parse_bound_arg;
use pneubench_lab::tune::{Budget, Tuner};
use pneubench_sim::config::{MAX_CONFIG_BYTES, SchemeName, read_bounded};
use std::io::IsTerminal;
use std::path::PathBuf;

/// Most particles of the swarm.
const MAX_PARTICLES: usize = 10_000;
/// Most iterations of the swarm.
const MAX_ITERATIONS: u64 = 100_000;
/// Most candidates (particles times iterations plus one) of one tuning.
const MAX_CANDIDATES: u64 = 1_000_000;

/// Arguments of `tune`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The rig to tune on (`[plant]`, `[run]`, `[metrics]` of this config); its `[controller]`
    /// keys other than the scheme and the tuned gains (a move profile, the estimates, a bias)
    /// are every case's defaults.
    config: PathBuf,
    /// The scheme whose gains to tune.
    #[arg(long, value_enum)]
    scheme: SchemeArg,
    /// A campaign file whose runs are the cases, or a built-in case set's name
    /// (`tune_robust`, `tune_chapter_5`) [default: the built-in robust set
    /// `tune_robust`: loads known and unknown up to 1 kg, dead times of 20 to 40 ms, friction
    /// within 40 % of nominal, the twin's candidate plants and random rigs, 40 cases; the
    /// chapter 5 set of earlier versions is `--cases tune_chapter_5`].
    #[arg(long)]
    cases: Option<PathBuf>,
    /// A campaign file of held-out cases, run with the tuned and the baseline gains after the
    /// search (never seen by it), or `none` [default: the built-in held-out set
    /// `tune_held_out`: other targets, loads, dead times, frictions, plants and random draws
    /// than the default cases, 29 cases].
    #[arg(long, value_name = "FILE|none")]
    held_out: Option<PathBuf>,
    /// A gain's search range, `GAIN=LOW:HIGH` (e.g. `k=5:200`; repeat for several gains), over
    /// the defaults and the case set's `[bounds]` table. For psmc and dsmc, GAIN may also be a
    /// move-profile key (`move_acceleration_mps2`, `move_speed_mps`, `move_landing_speed_mps`,
    /// `move_landing_m`; e.g. `move_landing_m=0.0005:0.005`), which is then searched with the
    /// gains (none is unless named): its partner searched too or above 0 in CONFIG, and the
    /// landing speed's upper bound at most the move speed's lower bound (or CONFIG's speed).
    #[arg(long = "bound", value_name = "GAIN=LOW:HIGH")]
    bounds: Vec<String>,
    /// Where to write the tuned `[controller]` gains.
    #[arg(long)]
    out: PathBuf,
    /// What to print: the tuned `[controller]` section and its table against Table 4.1 case by
    /// case (text), or one JSON object: scheme, tuned and baseline gains, their cases and
    /// costs, evaluations, faulted_candidates, bounds, on_bounds and the held-out cases and
    /// costs, and `tuned_move` / `baseline_move` where a move key was searched (json).
    #[arg(long, value_enum, default_value = "text")]
    format: Format,
    /// Particles of the swarm.
    #[arg(long, default_value_t = 24)]
    particles: usize,
    /// Iterations of the swarm.
    #[arg(long, default_value_t = 25)]
    iterations: u64,
    /// Seed of the swarm.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum SchemeArg {
    Smc1,
    Smc2,
    Smc3,
    /// The predictor sliding-mode law.
    Psmc,
    /// The discrete-time sliding-mode law.
    Dsmc,
}

/// Runs `tune`.
pub fn run(args: Args) -> anyhow::Result<()> {
    anyhow::ensure!(
        (2..=MAX_PARTICLES).contains(&args.particles),
        "--particles {}: expected 2 to {MAX_PARTICLES}",
        args.particles
    );
    anyhow::ensure!(
        args.iterations <= MAX_ITERATIONS,
        "--iterations {}: expected at most {MAX_ITERATIONS}",
        args.iterations
    );
    let candidates = (args.particles as u64).saturating_mul(args.iterations + 1);
    anyhow::ensure!(
        candidates <= MAX_CANDIDATES,
        "--particles {} --iterations {}: {candidates} candidates, more than the limit of \
         {MAX_CANDIDATES} (each runs every case)",
        args.particles,
        args.iterations
    );
    let scheme = match args.scheme {
        SchemeArg::Smc1 => SchemeName::Smc1,
        SchemeArg::Smc2 => SchemeName::Smc2,
        SchemeArg::Smc3 => SchemeName::Smc3,
        SchemeArg::Psmc => SchemeName::Psmc,
        SchemeArg::Dsmc => SchemeName::Dsmc,
    };
    let config_text = read_bounded(&args.config, MAX_CONFIG_BYTES)
        .with_context(|| format!("cannot read config {}", args.config.display()))?;
    let (cases_text, cases_origin) = match &args.cases {
        // A built-in case set by name (`tune_chapter_5`, `tune_robust`) where no such file is.
        Some(path)
            if !path.exists()
                && pneubench_lab::campaign::builtin(&path.to_string_lossy()).is_some() =>
        {
            let name = path.to_string_lossy().into_owned();
            (
                pneubench_lab::campaign::builtin(&name)
                    .unwrap_or_default()
                    .to_string(),
                name,
            )
        }
        Some(path) => (
            read_bounded(path, pneubench_lab::campaign::MAX_CAMPAIGN_BYTES)
                .with_context(|| format!("cannot read cases {}", path.display()))?,
            path.display().to_string(),
        ),
        None => (
            pneubench_lab::tune::ROBUST.to_string(),
            pneubench_lab::tune::ROBUST_NAME.to_string(),
        ),
    };
    let held_out = match &args.held_out {
        Some(path) if path.as_os_str() == "none" => None,
        Some(path) => Some((
            read_bounded(path, pneubench_lab::campaign::MAX_CAMPAIGN_BYTES)
                .with_context(|| format!("cannot read held-out cases {}", path.display()))?,
            path.display().to_string(),
        )),
        None => Some((
            pneubench_lab::tune::HELD_OUT.to_string(),
            "tune_held_out".to_string(),
        )),
    };
    let bounds = args
        .bounds
        .iter()
        .map(|b| parse_bound_arg(b).map_err(anyhow::Error::msg))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let transaction = Transaction::file(&args.out)?;
    let total = args.particles as u64 * (args.iterations + 1) + 2;
    let bar = if std::io::stdout().is_terminal() {
        let bar = indicatif::ProgressBar::new(total);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} candidates  {elapsed}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar
    } else {
        indicatif::ProgressBar::hidden()
    };
    let progress = || bar.inc(1);
    let mut tuner = Tuner::new(
        &config_text,
        &args.config.display().to_string(),
        &cases_text,
        &cases_origin,
        scheme,
        &progress,
    )?;
    if let Some((text, origin)) = &held_out {
        tuner = tuner.with_held_out(text, origin)?;
    }
    for (gain, low, high) in &bounds {
        tuner.set_bound(gain, *low, *high)?;
    }
    let result = tuner.tune(Budget {
        particles: args.particles,
        iterations: args.iterations,
        seed: args.seed,
    })?;
    bar.finish_and_clear();
    transaction.write_file(result.to_controller_toml().as_bytes())?;
    transaction.commit()?;
    match args.format {
        Format::Json => println!("{}", serde_json::to_string(&result)?),
        Format::Text => {
            print!("{}", result.to_controller_toml());
            print!("{}", result.table());
            println!(
                "{} candidates evaluated; wrote {}",
                result.evaluations,
                args.out.display()
            );
        }
    }
    // A gain on a search bound, on the terminal (GAINS.toml and the JSON have it too).
    for warning in result.warnings() {
        eprintln!("warning: {warning}");
    }
    Ok(())
}
