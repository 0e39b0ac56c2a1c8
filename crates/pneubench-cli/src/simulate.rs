//! `pneubench simulate CONFIG.toml [MORE.toml ...] [--out DIR] [--format text|json]`: later
//! files override earlier ones key by key.

use crate::campaign::TraceArg;
use crate::output::{Format, Transaction};
use pneubench_sim::config::name_of;
use pneubench_sim::{Config, Experiment, Metrics};
use std::path::PathBuf;

/// Arguments of `simulate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The experiment config (TOML); several files merge key by key, later ones over earlier
    /// ones (e.g. a rig, then gains, then an experiment).
    #[arg(required = true, num_args = 1..)]
    config: Vec<PathBuf>,
    /// Where to write trace.csv, metrics.json and config.toml [default: out/<last config's
    /// name>].
    #[arg(long)]
    out: Option<PathBuf>,
    /// What to print on stdout.
    #[arg(long, value_enum, default_value = "text")]
    format: Format,
    /// `csv` writes trace.csv; `npy` writes trace.npy (a NumPy structured array, bit-exact,
    /// one field per CSV column); `none` writes no trace (nothing is formatted).
    #[arg(long, value_enum, default_value = "csv")]
    trace: TraceArg,
}

/// Runs `simulate`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let origin = pneubench_sim::config::origin_of(&args.config);
    let config = Config::from_paths(&args.config)?;
    let experiment = Experiment::from_config(&config, &origin)?;
    if let Some(warning) = experiment.continuous_fixed_step_warning() {
        eprintln!("warning: {origin}: {warning}");
    }
    let out = args.out.unwrap_or_else(|| {
        let stem = args
            .config
            .last()
            .and_then(|path| path.file_stem())
            .map_or_else(|| "simulate".into(), |s| s.to_string_lossy().into_owned());
        PathBuf::from("out").join(stem)
    });
    let transaction = Transaction::dir(&out)?;
    let outcome = experiment.simulate();
    if let Some(failure) = &outcome.metrics.plant_failure {
        anyhow::bail!("{origin}: {failure}");
    }

    match args.trace {
        TraceArg::Csv => transaction.write("trace.csv", &outcome.trace.to_csv_bytes())?,
        TraceArg::Npy => transaction.write("trace.npy", &outcome.trace.to_npy_bytes())?,
        TraceArg::None => {}
    }
    let metrics_json = serde_json::to_string_pretty(&outcome.metrics)? + "\n";
    transaction.write("metrics.json", metrics_json.as_bytes())?;
    // Every resolved value (gains, the law's model, windows): running it again gives the same
    // trace, byte for byte.
    let effective = config.effective().to_toml_string();
    transaction.write("config.toml", effective.as_bytes())?;
    transaction.commit()?;

    match args.format {
        Format::Json => println!("{}", serde_json::to_string(&outcome.metrics)?),
        Format::Text => print_text(&config, &experiment, &outcome.metrics, &out, args.trace),
    }
    Ok(())
}

/// The gains' origin as the header names it: the preset, and which of its gains the config
/// overrides (`table_4_1 gains, lambda and k overridden`), or that none of the preset's gains
/// is used.
pub fn gains_label(c: &pneubench_sim::config::ControllerConfig) -> String {
    let preset = name_of(&c.gains);
    let overridden: Vec<&str> = [
        ("lambda", c.lambda),
        ("k", c.k),
        ("boundary", c.boundary),
        ("exponent", c.exponent),
        ("zeta", c.zeta),
    ]
    .into_iter()
    .filter_map(|(name, value)| value.map(|_| name))
    .collect();
    match overridden.as_slice() {
        [] => format!("{preset} gains"),
        [_, _, _, _, _] => format!("gains set in the config; every {preset} gain overridden"),
        [one] => format!("{preset} gains, {one} overridden"),
        [rest @ .., last] => format!("{preset} gains, {} and {last} overridden", rest.join(", ")),
    }
}

fn show(value: Option<f64>, unit: &str, digits: usize) -> String {
    value.map_or_else(|| "none".to_string(), |v| format!("{v:.digits$} {unit}"))
}

fn print_text(
    config: &Config,
    experiment: &Experiment,
    m: &Metrics,
    out: &std::path::Path,
    trace: TraceArg,
) {
    let c = &config.controller;
    println!(
        "{} {} ({}), {} mode at {} Hz, {} valve, {} s",
        name_of(&c.scheme),
        m.trajectory,
        gains_label(c),
        name_of(&config.run.control),
        config.run.control_rate_hz,
        name_of(&config.plant.valve),
        config.run.duration_s
    );
    let (g, model) = (&experiment.law.gains, &experiment.law.model);
    println!(
        "  gains              lambda {} 1/s, k {}, boundary {} m/s, exponent {}, zeta {} m/s^2",
        g.lambda, g.k, g.boundary, g.exponent, g.zeta
    );
    println!(
        "  law's model        mass {} kg, viscous {} N s/m, Coulomb {} N",
        model.mass_kg, model.viscous_friction_ns_per_m, model.coulomb_friction_n
    );
    if let Some(t) = m.fault_time_s {
        println!(
            "  FAULT {} at {t:.3} s: {}; {}. The metrics below describe the rig stopped by it.",
            m.fault,
            pneubench_sim::fault_meaning(&m.fault),
            pneubench_sim::SAFE_STATE
        );
    }
    println!(
        "  time_to_band_s     {}  (|error| <= {} mm from then on){}",
        show(m.time_to_band_s, "s", 3),
        m.band_mm,
        if pneubench_lab::report::entered_late(m) {
            "; entered the band only in the last 5 % of the run: a longer run would tell"
        } else {
            ""
        }
    );
    println!("  overshoot_mm       {}", show(m.overshoot_mm, "mm", 4));
    println!("  ss_position_mm     {}", show(m.ss_position_mm, "mm", 4));
    println!("  sse_mm             {}", show(m.sse_mm, "mm", 4));
    println!(
        "  rms_error_mm       {:.4} mm  over {:.3} to {:.3} s",
        m.rms_error_mm, m.rms_window_s[0], m.rms_window_s[1]
    );
    println!("  rise_time_10_90_s  {}", show(m.rise_time_10_90_s, "s", 3));
    println!("  max_pressure_pa    {:.0} Pa", m.max_pressure_pa);
    if config.plant.rod_diameter_m == pneubench_sim::config::PlantConfig::default().rod_diameter_m {
        println!(
            "  note: rod_diameter_m = 0.003175 is an assumption (the thesis does not give it)"
        );
    }
    println!(
        "  wrote {}/{}metrics.json, config.toml, manifest.json",
        out.display(),
        match trace {
            TraceArg::Csv => "trace.csv, ",
            TraceArg::Npy => "trace.npy, ",
            TraceArg::None => "",
        }
    );
}

#[cfg(test)]
mod tests {
    use super::gains_label;
    use pneubench_sim::Config;

    fn controller(toml: &str) -> pneubench_sim::config::ControllerConfig {
        let config: Config = toml::from_str(toml).expect("a config");
        config.controller
    }

    #[test]
    fn the_header_says_which_gains_a_config_overrides() {
        assert_eq!(gains_label(&controller("")), "table_4_1 gains");
        assert_eq!(
            gains_label(&controller("[controller]\nlambda = 24.8\n")),
            "table_4_1 gains, lambda overridden"
        );
        assert_eq!(
            gains_label(&controller(
                "[controller]\ngains = \"table_5_13\"\nk = 46.0\nlambda = 24.8\nzeta = 3.0\n"
            )),
            "table_5_13 gains, lambda, k and zeta overridden"
        );
        assert_eq!(
            gains_label(&controller(
                "[controller]\nlambda = 1.0\nk = 2.0\nboundary = 0.01\nexponent = 0.5\nzeta = 1.0\n"
            )),
            "gains set in the config; every table_4_1 gain overridden"
        );
    }
}
