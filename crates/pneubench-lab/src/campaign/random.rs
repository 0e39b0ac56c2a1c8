//! Random cases: `[cases.random]` draws config values from named distributions.
//!
//! ```toml
//! [cases.random]
//! draws = 1000
//! overshoot_tolerance_mm = 0.0   # optional: the yield's "no overshoot" (default 0)
//! "plant.static_friction_n" = { dist = "uniform", low = 0.54, high = 1.26 }
//! "plant.valve_dead_time_s" = { dist = "truncated_normal", mean = 0.03, std = 0.005, low = 0.02, high = 0.04 }
//! "plant.added_mass_kg" = { dist = "log_normal", mu = -1.0, sigma = 0.5 }
//! "plant.damper_ns_per_m" = { dist = "normal", mean = 5.0, std = 1.0 }
//! ```
//!
//! Distributions (all values `f64`):
//! - `uniform`: `low`, `high` (`low < high`), density `1 / (high - low)` on `[low, high)`;
//! - `normal`: `mean`, `std` (`std > 0`);
//! - `log_normal`: `mu`, `sigma` (`sigma > 0`): `exp(mu + sigma Z)`, Z standard normal, so
//!   the median is `exp(mu)`;
//! - `truncated_normal`: `mean`, `std`, `low`, `high`: the normal conditioned on
//!   `[low, high]` (rejection sampling; the interval must hold at least 0.1 % of the normal's
//!   mass, checked with `libm::erfc`).
//!
//! Draw `k` of a key takes its value from a [`PortableRng`] seeded with FNV-1a of the
//! campaign seed and `CASE/k/KEY`: the same on every platform, unchanged by adding cases,
//! keys or draws, and the same at every matrix point of the case (the points see the same
//! drawn rigs, common random numbers).

use pneubench_core::rng::PortableRng;

/// Most draws one random case may have.
pub const MAX_DRAWS: usize = 10_000_000;

/// Least share of the normal's mass a truncated normal's interval must hold.
const MIN_TRUNCATED_MASS: f64 = 1e-3;

/// A named distribution of one config value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Dist {
    /// Uniform on `[low, high)`.
    Uniform {
        /// Lower bound.
        low: f64,
        /// Upper bound.
        high: f64,
    },
    /// Normal.
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation.
        std: f64,
    },
    /// `exp(mu + sigma Z)`.
    LogNormal {
        /// Mean of the logarithm.
        mu: f64,
        /// Standard deviation of the logarithm.
        sigma: f64,
    },
    /// A normal conditioned on `[low, high]`.
    TruncatedNormal {
        /// Mean of the untruncated normal.
        mean: f64,
        /// Its standard deviation.
        std: f64,
        /// Lower bound.
        low: f64,
        /// Upper bound.
        high: f64,
    },
}

/// A case's `[cases.random]`, checked.
#[derive(Debug, Clone, PartialEq)]
pub struct RandomSpec {
    /// Draws per matrix point.
    pub draws: usize,
    /// Dotted keys and their distributions, in file order.
    pub keys: Vec<(String, Dist)>,
    /// Overshoot that still counts as none for the yield, mm.
    pub overshoot_tolerance_mm: f64,
}

const NAMES: &str = "uniform, normal, log_normal, truncated_normal";

fn param(table: &toml::Table, name: &str, what: &str) -> Result<f64, String> {
    let value = match table.get(name) {
        Some(toml::Value::Float(f)) => *f,
        Some(toml::Value::Integer(i)) => *i as f64,
        Some(other) => {
            return Err(format!(
                "{what}: parameter `{name}` must be a number, not {other}"
            ));
        }
        None => return Err(format!("{what}: needs the parameter `{name}`")),
    };
    if !value.is_finite() {
        return Err(format!("{what}: parameter `{name}` must be finite"));
    }
    Ok(value)
}

fn positive(value: f64, name: &str, what: &str) -> Result<f64, String> {
    if value > 0.0 {
        Ok(value)
    } else {
        Err(format!(
            "{what}: `{name}` must be greater than 0 (it is {value})"
        ))
    }
}

fn ordered(low: f64, high: f64, what: &str) -> Result<(), String> {
    if low < high {
        Ok(())
    } else {
        Err(format!(
            "{what}: `low` ({low}) must be less than `high` ({high})"
        ))
    }
}

/// The standard normal's distribution function.
fn phi(x: f64) -> f64 {
    0.5 * libm::erfc(-x / std::f64::consts::SQRT_2)
}

impl Dist {
    /// Parses `{ dist = "...", ... }` for `key`; `what` names it in errors.
    fn parse(value: &toml::Value, what: &str) -> Result<Self, String> {
        let toml::Value::Table(table) = value else {
            return Err(format!(
                "{what}: must be a table such as {{ dist = \"uniform\", low = 0.5, high = 1.5 }}"
            ));
        };
        let Some(toml::Value::String(name)) = table.get("dist") else {
            return Err(format!("{what}: needs `dist = \"NAME\"` (one of {NAMES})"));
        };
        let allowed: &[&str] = match name.as_str() {
            "uniform" => &["dist", "low", "high"],
            "normal" => &["dist", "mean", "std"],
            "log_normal" => &["dist", "mu", "sigma"],
            "truncated_normal" => &["dist", "mean", "std", "low", "high"],
            other => {
                return Err(format!(
                    "{what}: unknown distribution `{other}` (known: {NAMES})"
                ));
            }
        };
        if let Some(extra) = table.keys().find(|k| !allowed.contains(&k.as_str())) {
            return Err(format!(
                "{what}: `{extra}` is not a parameter of `{name}` (it takes {})",
                allowed[1..].join(", ")
            ));
        }
        let p = |n: &str| param(table, n, what);
        Ok(match name.as_str() {
            "uniform" => {
                let (low, high) = (p("low")?, p("high")?);
                ordered(low, high, what)?;
                Dist::Uniform { low, high }
            }
            "normal" => Dist::Normal {
                mean: p("mean")?,
                std: positive(p("std")?, "std", what)?,
            },
            "log_normal" => Dist::LogNormal {
                mu: p("mu")?,
                sigma: positive(p("sigma")?, "sigma", what)?,
            },
            _ => {
                let (mean, std) = (p("mean")?, positive(p("std")?, "std", what)?);
                let (low, high) = (p("low")?, p("high")?);
                ordered(low, high, what)?;
                let mass = phi((high - mean) / std) - phi((low - mean) / std);
                if mass.is_nan() || mass < MIN_TRUNCATED_MASS {
                    return Err(format!(
                        "{what}: [low, high] = [{low}, {high}] holds {:.2e} of the normal's \
                         mass (at least {MIN_TRUNCATED_MASS} is needed); widen it or move the mean",
                        mass.max(0.0)
                    ));
                }
                Dist::TruncatedNormal {
                    mean,
                    std,
                    low,
                    high,
                }
            }
        })
    }

    /// One draw.
    pub fn sample(&self, rng: &mut PortableRng) -> f64 {
        match *self {
            Dist::Uniform { low, high } => low + (high - low) * rng.next_f64(),
            Dist::Normal { mean, std } => mean + std * rng.standard_normal(),
            Dist::LogNormal { mu, sigma } => libm::exp(mu + sigma * rng.standard_normal()),
            Dist::TruncatedNormal {
                mean,
                std,
                low,
                high,
            } => {
                // The interval holds at least 0.1 % of the mass (checked by `parse`): the
                // expected number of tries is at most 1000, and 10^6 failures in a row have
                // probability below e^-1000. The cap only guarantees termination.
                for _ in 0..1_000_000 {
                    let x = mean + std * rng.standard_normal();
                    if (low..=high).contains(&x) {
                        return x;
                    }
                }
                mean.clamp(low, high)
            }
        }
    }
}

/// A case's random part, or `None` without `[cases.random]`.
pub fn parse(random: &toml::Table, where_case: &str) -> Result<Option<RandomSpec>, String> {
    if random.is_empty() {
        return Ok(None);
    }
    let mut draws = None;
    let mut keys = Vec::new();
    let mut tolerance = 0.0;
    for (key, value) in random {
        let what = format!("{where_case}: random key \"{key}\"");
        match key.as_str() {
            "draws" => {
                let n = value.as_integer().filter(|n| *n >= 1).ok_or_else(|| {
                    format!("{where_case}: random `draws` must be a whole number of at least 1")
                })?;
                let n = usize::try_from(n)
                    .ok()
                    .filter(|n| *n <= MAX_DRAWS)
                    .ok_or_else(|| {
                        format!(
                            "{where_case}: random `draws` = {n} is more than {MAX_DRAWS} (the \
                         limit of one random case)"
                        )
                    })?;
                draws = Some(n);
            }
            "overshoot_tolerance_mm" => {
                tolerance = value
                    .as_float()
                    .or_else(|| value.as_integer().map(|i| i as f64))
                    .filter(|t| t.is_finite() && *t >= 0.0)
                    .ok_or_else(|| {
                        format!(
                            "{where_case}: random `overshoot_tolerance_mm` must be a number of \
                             at least 0"
                        )
                    })?;
            }
            _ if key.split('.').count() == 2 => {
                keys.push((key.clone(), Dist::parse(value, &what)?))
            }
            _ => {
                return Err(format!(
                    "{what}: must be SECTION.KEY (e.g. \"plant.static_friction_n\"), `draws` or \
                     `overshoot_tolerance_mm`"
                ));
            }
        }
    }
    let draws = draws.ok_or_else(|| format!("{where_case}: [cases.random] needs `draws = N`"))?;
    if keys.is_empty() {
        return Err(format!(
            "{where_case}: [cases.random] draws no key (add e.g. \"plant.static_friction_n\" = \
             {{ dist = \"uniform\", low = 0.54, high = 1.26 }})"
        ));
    }
    Ok(Some(RandomSpec {
        draws,
        keys,
        overshoot_tolerance_mm: tolerance,
    }))
}

/// The drawn values of draw `draw` of `case`.
pub fn draw_values(
    spec: &RandomSpec,
    campaign_seed: u64,
    case: &str,
    draw: usize,
) -> Vec<(String, toml::Value)> {
    spec.keys
        .iter()
        .map(|(key, dist)| {
            let seed = super::expand::derive_seed(campaign_seed, &format!("{case}/{draw}/{key}"));
            let mut rng = PortableRng::seed_from_u64(seed);
            (key.clone(), toml::Value::Float(dist.sample(&mut rng)))
        })
        .collect()
}
