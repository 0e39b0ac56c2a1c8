//! The estimates and their 95 % intervals, and [`fit`]: every parameter the logs allow.

use super::friction::{breakaway_force, integrated_rows};
use super::stats::{LinearFit, least_squares, t95};
use super::valve::{fit_fill_exhaust, fit_valve, fit_valve_general};
use super::{IdentifyError, Log, LogKind, Manifest};
use serde::Serialize;

/// An estimate with its 95 % interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Estimate {
    /// Value.
    pub value: f64,
    /// Lower end of the 95 % interval.
    pub ci95_low: f64,
    /// Upper end.
    pub ci95_high: f64,
}

impl Estimate {
    pub(super) fn pm(value: f64, half: f64) -> Self {
        Self {
            value,
            ci95_low: value - half,
            ci95_high: value + half,
        }
    }
}

/// The fitted parameters, keyed as `[plant]` keys, with residuals.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Estimates {
    /// `valve_gain`.
    pub valve_gain: Estimate,
    /// `valve_time_constant_s`.
    pub valve_time_constant_s: Estimate,
    /// `valve_dead_time_s`: the dead time of the step from vent.
    pub valve_dead_time_s: Estimate,
    /// The dead time of a pressurised chamber (the PRBS run once pressurised), s; `None`
    /// without a PRBS log.
    pub valve_dead_time_from_pressure_s: Option<Estimate>,
    /// The valve model the logs support: the pulses' verdict where they decide it
    /// ([`super::pulse_test`]); else from the two dead times, `"vent_dead_time"` where the one
    /// from vent exceeds the one from pressure by `MODEL_MARGIN_SAMPLES` (2) samples or more
    /// (beyond both intervals of one sample), `"fopdt"` otherwise (or without a PRBS log).
    pub valve_model: &'static str,
    /// The candidate plant the logs support and the ones they cannot exclude
    /// ([`super::discriminate`]).
    pub candidates: super::Discrimination,
    /// `viscous_friction_ns_per_m` (forward).
    pub viscous_friction_ns_per_m: Estimate,
    /// `viscous_friction_backward_ns_per_m`.
    pub viscous_friction_backward_ns_per_m: Estimate,
    /// `coulomb_friction_n` (forward).
    pub coulomb_friction_n: Estimate,
    /// `coulomb_friction_backward_n`.
    pub coulomb_friction_backward_n: Estimate,
    /// `static_friction_n` (forward).
    pub static_friction_n: Estimate,
    /// `static_friction_backward_n`.
    pub static_friction_backward_n: Estimate,
    /// RMS residual of the valve fit, Pa.
    pub valve_residual_rms_pa: f64,
    /// The valve from the PRBS run (a cross-check of the step fit): gain, time constant (s),
    /// dead time (s), RMS residual (Pa).
    pub prbs_valve: Option<[f64; 4]>,
    /// The fill and exhaust time constants apart, s, from the PRBS run once pressurised
    /// (`None` without one): `valve_time_constant_s` and `valve_exhaust_time_constant_s` of the
    /// vent dead-time valve.
    pub fill_exhaust_time_constants_s: Option<[f64; 2]>,
    /// RMS residual of the friction fits (double-integrated force), N s^2 (forward, backward).
    pub friction_residual_rms_n: [f64; 2],
}

/// How many sample periods the dead time from vent must exceed the one from pressure by for
/// `valve_model = "vent_dead_time"`: each is known to one sample, so two apart are distinct.
pub const MODEL_MARGIN_SAMPLES: f64 = 2.0;

/// Fits every parameter the logs allow.
pub fn fit(manifest: &Manifest, logs: &[Log]) -> Result<Estimates, IdentifyError> {
    let a1 = std::f64::consts::FRAC_PI_4 * manifest.bore_diameter_m.powi(2);
    let a2 = std::f64::consts::FRAC_PI_4
        * (manifest.bore_diameter_m.powi(2) - manifest.rod_diameter_m.powi(2));
    let need = |what: &str| IdentifyError::BadLog {
        file: "experiments.toml".into(),
        why: format!("no {what} log: run `pneubench identify run` first"),
    };
    let step = logs
        .iter()
        .find(|l| l.spec.kind == LogKind::ValveStep)
        .ok_or_else(|| need("valve_step"))?;
    let (valve_gain, valve_time_constant_s, valve_dead_time_s, valve_residual_rms_pa) =
        fit_valve(step)?;
    let mut fill_exhaust = None;
    let prbs_valve = match logs.iter().find(|l| l.spec.kind == LogKind::ValvePrbs) {
        Some(log) => {
            let (gain, tau, dead, rms) = fit_valve_general(log)?;
            fill_exhaust = Some(fit_fill_exhaust(log, gain, tau, dead));
            Some([gain, tau, dead, rms])
        }
        None => None,
    };
    let period = step.rows[step.rows.len() - 1].t_s - step.rows[0].t_s;
    let period = period / (step.rows.len() - 1).max(1) as f64;
    let valve_dead_time_from_pressure_s =
        prbs_valve.map(|[_, _, dead, _]| Estimate::pm(dead, period));
    let prbs_model = valve_dead_time_from_pressure_s.map(|p| {
        if valve_dead_time_s.value - p.value > (MODEL_MARGIN_SAMPLES - 0.5) * period {
            "vent_dead_time"
        } else {
            "fopdt"
        }
    });
    let lags = fill_exhaust.map_or([valve_time_constant_s.value; 2], |(_, e)| {
        [valve_time_constant_s.value, e]
    });
    let pulses = super::pulse_test(logs, valve_dead_time_s.value, lags, period);
    let pulse_model = pulses
        .as_ref()
        .map(|p| p.verdict)
        .filter(|v| *v != "cannot tell");
    let valve_model = pulse_model.or(prbs_model).unwrap_or("fopdt");
    let mut friction = Vec::new();
    let mut residuals = [0.0; 2];
    for (index, chamber) in [1u8, 2].into_iter().enumerate() {
        let area = if chamber == 1 { a1 } else { a2 };
        let ramp = logs
            .iter()
            .find(|l| l.spec.kind == LogKind::Ramp && l.spec.chamber == chamber)
            .ok_or_else(|| need(&format!("ramp (chamber {chamber})")))?;
        let (static_n, static_ci) = breakaway_force(ramp, area)?;
        let runs: Vec<&Log> = logs
            .iter()
            .filter(|l| l.spec.kind == LogKind::ConstantPressure && l.spec.chamber == chamber)
            .collect();
        if runs.len() < 2 {
            return Err(need(&format!(
                "set of two or more constant-pressure (chamber {chamber})"
            )));
        }
        let mut rows = Vec::new();
        for run in runs {
            rows.extend(integrated_rows(run, area, static_n)?);
        }
        let Some(LinearFit {
            coefficients: [_mass, viscous, coulomb],
            standard_errors: errors,
            residual_rms: rms,
            dof,
        }) = least_squares(&rows)
        else {
            return Err(IdentifyError::BadLog {
                file: "experiments.toml".into(),
                why: format!(
                    "the chamber {chamber} runs do not determine mass, viscous and Coulomb friction (too alike)"
                ),
            });
        };
        residuals[index] = rms;
        let t = t95(dof);
        let (viscous_ci, coulomb_ci) = (t * errors[1], t * errors[2]);
        friction.push((
            Estimate::pm(viscous, viscous_ci),
            Estimate::pm(coulomb, coulomb_ci),
            Estimate::pm(static_n, static_ci),
        ));
    }
    let mut candidates = super::discriminate(
        valve_model,
        valve_dead_time_from_pressure_s.map(|e| e.value),
        period,
        super::idle_chamber_test(manifest, logs),
    );
    let other = if valve_model == "fopdt" {
        "vent_dead_time"
    } else {
        "fopdt"
    };
    let why = match (pulse_model, prbs_model) {
        (Some(p), Some(q)) if p != q => Some(format!(
            "the pulses from vent support `{p}`, the dead times of the step and the pressurised PRBS `{q}`"
        )),
        (None, None) if valve_dead_time_s.value >= MODEL_MARGIN_SAMPLES * period => Some(format!(
            "{} and no pressurised-chamber (PRBS) log to compare the step's dead time with",
            pulses
                .as_ref()
                .map_or("no pulses from vent".to_string(), |p| p.why.clone())
        )),
        _ => None,
    };
    if let Some(why) = why {
        candidates.not_excluded.insert(
            0,
            super::NotExcluded {
                name: other.into(),
                why,
            },
        );
    }
    candidates.vent_pulses = pulses;
    Ok(Estimates {
        candidates,
        valve_gain,
        valve_time_constant_s,
        valve_dead_time_s,
        valve_dead_time_from_pressure_s,
        valve_model,
        viscous_friction_ns_per_m: friction[0].0,
        viscous_friction_backward_ns_per_m: friction[1].0,
        coulomb_friction_n: friction[0].1,
        coulomb_friction_backward_n: friction[1].1,
        static_friction_n: friction[0].2,
        static_friction_backward_n: friction[1].2,
        valve_residual_rms_pa,
        prbs_valve,
        fill_exhaust_time_constants_s: fill_exhaust.map(|(f, e)| [f, e]),
        friction_residual_rms_n: residuals,
    })
}

impl Estimates {
    /// [`Self::to_plant_toml`], checked: the section is parsed and validated as a config
    /// (`pneubench simulate` would take it), else an error naming the key the config refuses
    /// and what it accepts (`origin` names the logs).
    pub fn to_checked_plant_toml(&self, origin: &str) -> Result<String, IdentifyError> {
        let text = self.to_plant_toml();
        pneubench_sim::Config::from_toml_str(&text, "the fitted [plant] section")
            .and_then(|config| {
                pneubench_sim::Experiment::from_config(&config, "the fitted [plant] section")
                    .map(|_| ())
            })
            .map_err(|e| IdentifyError::BadLog {
                file: origin.to_string(),
                why: format!(
                    "the logs fit to a [plant] section no config accepts ({e}); check the logs' \
                     units and values"
                ),
            })?;
        Ok(text)
    }

    /// The estimates as a `[plant]` TOML section, intervals in comments.
    pub fn to_plant_toml(&self) -> String {
        let rows: [(&str, &Estimate); 9] = [
            ("valve_gain", &self.valve_gain),
            ("valve_time_constant_s", &self.valve_time_constant_s),
            ("valve_dead_time_s", &self.valve_dead_time_s),
            ("viscous_friction_ns_per_m", &self.viscous_friction_ns_per_m),
            (
                "viscous_friction_backward_ns_per_m",
                &self.viscous_friction_backward_ns_per_m,
            ),
            ("coulomb_friction_n", &self.coulomb_friction_n),
            (
                "coulomb_friction_backward_n",
                &self.coulomb_friction_backward_n,
            ),
            ("static_friction_n", &self.static_friction_n),
            (
                "static_friction_backward_n",
                &self.static_friction_backward_n,
            ),
        ];
        let mut out = String::from(
            "# Identified by pneubench identify fit; 95 % intervals in the comments.\n[plant]\n",
        );
        out += &format!(
            "# the logs support the candidate plant `{}`\n",
            self.candidates.supported
        );
        for n in &self.candidates.not_excluded {
            out += &format!("# not excluded: `{}`: {}\n", n.name, n.why);
        }
        if let Some(idle) = &self.candidates.idle_chamber {
            if idle.verdict == "trapped" {
                out += "idle_chamber = \"trapped\"    # the idle chamber's pressure rose as the piston compressed it\n";
                if let Some(v0) = idle.dead_volume_m3 {
                    out += &format!(
                        "chamber_dead_volume_m3 = {v0:.3e}    # from its isothermal compression\n"
                    );
                }
            }
        }
        if self.valve_model == "vent_dead_time" {
            // The dead time from vent is valve_dead_time_s; the one from pressure is the line.
            out += "valve = \"vent_dead_time\"    # the step from vent waits longer than a pressurised chamber, or short pulses from vent do not pass\n";
            if let Some(e) = self.valve_dead_time_from_pressure_s {
                out += &format!(
                    "valve_line_delay_s = {:.6}    # [{:.6}, {:.6}]\n",
                    e.value, e.ci95_low, e.ci95_high
                );
            }
        }
        for (key, e) in rows {
            out += &format!(
                "{key} = {:.6}    # [{:.6}, {:.6}]\n",
                e.value, e.ci95_low, e.ci95_high
            );
        }
        out += &format!(
            "# residuals: valve {:.0} Pa RMS; friction fits {:.3e} N s^2 (forward), {:.3e} N s^2 (backward) RMS\n",
            self.valve_residual_rms_pa,
            self.friction_residual_rms_n[0],
            self.friction_residual_rms_n[1]
        );
        if let Some([fill, exhaust]) = self.fill_exhaust_time_constants_s {
            out += &format!(
                "# fill and exhaust lags apart (PRBS, pressurised): {fill:.6} s filling, {exhaust:.6} s exhausting\n"
            );
            if self.valve_model == "vent_dead_time" {
                out += &format!("valve_exhaust_time_constant_s = {exhaust:.6}\n");
            }
        }
        if let Some([gain, tau, dead, rms]) = self.prbs_valve {
            out += &format!(
                "# cross-check from the PRBS run: valve_gain {gain:.6}, valve_time_constant_s {tau:.6}, valve_dead_time_s {dead:.6} ({rms:.0} Pa RMS)\n"
            );
        }
        out
    }
}
