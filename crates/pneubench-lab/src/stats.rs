//! Streaming summary statistics of random campaigns, in memory independent of the run count.
//!
//! - [`LogHistogram`]: counts in logarithmic bins of ratio 1.01 from 1e-6 to 1e6 (2 777 bins),
//!   a bin below 1e-6 (with its exact largest value) and one from 1e6 up; exact count, sum,
//!   minimum and maximum. A quantile (nearest rank: the smallest value with at least a share
//!   `q` of the values at or below it) is the bin's value `2 low high / (low + high)`, clamped
//!   to the exact minimum and maximum: within 0.5 % of the exact nearest-rank quantile for
//!   values from 1e-6 to 1e6 (a relative error of at most (1.01 - 1) / (1.01 + 1)), within
//!   1e-6 absolute below. The logarithms are `libm`'s, so the bins are the same everywhere.
//! - [`Observation`]: what the statistics and the report's case summaries take from a run's
//!   metrics, written to and read from a shard's `observations.csv` exactly (shortest
//!   round-trip decimal text).
//! - [`GroupStats`]: one matrix point of a random case: runs, yield (the share that ends
//!   within the band, with no fault and an overshoot of at most the case's tolerance), the
//!   histograms of time to band, final error, RMS error and overshoot, and the worst draws.

use pneubench_sim::Metrics;
use serde::Serialize;

const LOW: f64 = 1e-6;
const HIGH: f64 = 1e6;
const GAMMA: f64 = 1.01;

/// Worst draws kept per group.
pub const WORST: usize = 10;

/// Bins of a [`LogHistogram`] between 1e-6 and 1e6.
pub fn log_bins() -> usize {
    (libm::log(HIGH / LOW) / libm::log(GAMMA)).ceil() as usize
}

/// A logarithmic histogram of values at least 0 (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct LogHistogram {
    counts: Vec<u64>,
    below: u64,
    below_max: f64,
    above: u64,
    /// Values counted.
    pub n: u64,
    /// Their sum.
    pub sum: f64,
    /// The smallest.
    pub min: f64,
    /// The largest.
    pub max: f64,
}

impl Default for LogHistogram {
    fn default() -> Self {
        Self {
            counts: vec![0; log_bins()],
            below: 0,
            below_max: 0.0,
            above: 0,
            n: 0,
            sum: 0.0,
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
        }
    }
}

impl LogHistogram {
    fn bin_low(i: usize) -> f64 {
        LOW * libm::pow(GAMMA, i as f64)
    }

    /// Counts one value (negative values count as 0; a NaN is not counted).
    pub fn add(&mut self, value: f64) {
        if value.is_nan() {
            return;
        }
        let x = value.max(0.0);
        self.n += 1;
        self.sum += x;
        self.min = self.min.min(x);
        self.max = self.max.max(x);
        if x < LOW {
            self.below += 1;
            self.below_max = self.below_max.max(x);
        } else if x >= HIGH {
            self.above += 1;
        } else {
            let i = (libm::log(x / LOW) / libm::log(GAMMA)) as usize;
            let last = self.counts.len() - 1;
            self.counts[i.min(last)] += 1;
        }
    }

    /// The mean, if any value was counted.
    pub fn mean(&self) -> Option<f64> {
        (self.n > 0).then(|| self.sum / self.n as f64)
    }

    /// The nearest-rank quantile `q` (0 to 1), if any value was counted.
    pub fn quantile(&self, q: f64) -> Option<f64> {
        if self.n == 0 {
            return None;
        }
        let rank = ((q * self.n as f64).ceil() as u64).clamp(1, self.n);
        let mut seen = self.below;
        if seen >= rank {
            return Some(self.below_max);
        }
        for (i, count) in self.counts.iter().enumerate() {
            seen += count;
            if seen >= rank {
                let (lo, hi) = (Self::bin_low(i), Self::bin_low(i + 1));
                return Some((2.0 * lo * hi / (lo + hi)).clamp(self.min, self.max));
            }
        }
        Some(self.max)
    }

    /// `bins` equal bins from the minimum to the maximum, each with the count of the values
    /// whose logarithmic bin's value falls in it: `(low, high, count)`.
    pub fn linear(&self, bins: usize) -> Vec<(f64, f64, u64)> {
        if self.n == 0 || bins == 0 {
            return Vec::new();
        }
        let (lo, hi) = (self.min, self.max.max(self.min + 1e-12));
        let width = (hi - lo) / bins as f64;
        let mut out: Vec<(f64, f64, u64)> = (0..bins)
            .map(|b| (lo + b as f64 * width, lo + (b + 1) as f64 * width, 0))
            .collect();
        let mut put = |value: f64, count: u64| {
            let b = (((value - lo) / width) as usize).min(bins - 1);
            out[b].2 += count;
        };
        put(self.below_max.clamp(lo, hi), self.below);
        for (i, &count) in self.counts.iter().enumerate() {
            if count > 0 {
                let (a, b) = (Self::bin_low(i), Self::bin_low(i + 1));
                put((2.0 * a * b / (a + b)).clamp(lo, hi), count);
            }
        }
        put(hi, self.above);
        out
    }

    /// The empirical distribution function at the top of every non-empty bin: `(x, F(x))`.
    pub fn cdf(&self) -> Vec<(f64, f64)> {
        let n = self.n as f64;
        let mut out = Vec::new();
        let mut seen = self.below;
        if self.n == 0 {
            return out;
        }
        out.push((self.min, 0.0));
        if seen > 0 {
            out.push((self.below_max, seen as f64 / n));
        }
        for (i, &count) in self.counts.iter().enumerate() {
            if count > 0 {
                seen += count;
                out.push((Self::bin_low(i + 1).min(self.max), seen as f64 / n));
            }
        }
        if self.above > 0 {
            out.push((self.max, 1.0));
        }
        out
    }

    /// Count, mean, minimum, the 50th, 90th and 99th percentiles and the maximum.
    pub fn summary(&self) -> Quantiles {
        Quantiles {
            count: self.n,
            mean: self.mean(),
            min: (self.n > 0).then_some(self.min),
            p50: self.quantile(0.5),
            p90: self.quantile(0.9),
            p99: self.quantile(0.99),
            max: (self.n > 0).then_some(self.max),
        }
    }
}

/// A [`LogHistogram`]'s summary, as `results.json` writes it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Quantiles {
    /// Values counted.
    pub count: u64,
    /// Exact mean.
    pub mean: Option<f64>,
    /// Exact minimum.
    pub min: Option<f64>,
    /// Median (within 0.5 %).
    pub p50: Option<f64>,
    /// 90th percentile (within 0.5 %).
    pub p90: Option<f64>,
    /// 99th percentile (within 0.5 %).
    pub p99: Option<f64>,
    /// Exact maximum.
    pub max: Option<f64>,
}

/// What the summaries take from one run's metrics.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    /// Time to band, s.
    pub time_to_band_s: Option<f64>,
    /// Whether it entered the band only in the last 5 % of the run.
    pub late: bool,
    /// Overshoot, mm.
    pub overshoot_mm: Option<f64>,
    /// RMS error, mm.
    pub rms_error_mm: f64,
    /// Final |error|, mm.
    pub final_abs_error_mm: f64,
    /// The latched fault (`none` without one).
    pub fault: String,
    /// When it latched, s.
    pub fault_time_s: Option<f64>,
}

/// The columns of a shard's `observations.csv`.
pub const OBSERVATION_COLUMNS: &[&str] = &[
    "index",
    "time_to_band_s",
    "late",
    "overshoot_mm",
    "rms_error_mm",
    "final_abs_error_mm",
    "fault",
    "fault_time_s",
];

fn cell(value: Option<f64>) -> String {
    value.map_or_else(String::new, |v| format!("{v}"))
}

impl Observation {
    /// From a run's metrics.
    pub fn of(m: &Metrics) -> Self {
        Self {
            time_to_band_s: m.time_to_band_s,
            late: crate::report::entered_late(m),
            overshoot_mm: m.overshoot_mm,
            rms_error_mm: m.rms_error_mm,
            final_abs_error_mm: m.final_abs_error_mm,
            fault: m.fault.clone(),
            fault_time_s: m.fault_time_s,
        }
    }

    /// A row of `observations.csv` for run `index`.
    pub fn record(&self, index: usize) -> Vec<String> {
        vec![
            index.to_string(),
            cell(self.time_to_band_s),
            u8::from(self.late).to_string(),
            cell(self.overshoot_mm),
            format!("{}", self.rms_error_mm),
            format!("{}", self.final_abs_error_mm),
            self.fault.clone(),
            cell(self.fault_time_s),
        ]
    }

    /// Parses a row of `observations.csv`: the run index and the observation.
    pub fn parse(record: &csv::StringRecord) -> Result<(usize, Self), String> {
        if record.len() != OBSERVATION_COLUMNS.len() {
            return Err(format!(
                "{} fields, not {}",
                record.len(),
                OBSERVATION_COLUMNS.len()
            ));
        }
        let number = |i: usize| -> Result<f64, String> {
            record[i]
                .parse::<f64>()
                .map_err(|e| format!("{}: {e}", OBSERVATION_COLUMNS[i]))
        };
        let optional = |i: usize| -> Result<Option<f64>, String> {
            if record[i].is_empty() {
                Ok(None)
            } else {
                number(i).map(Some)
            }
        };
        let index = record[0]
            .parse::<usize>()
            .map_err(|e| format!("index: {e}"))?;
        Ok((
            index,
            Self {
                time_to_band_s: optional(1)?,
                late: &record[2] == "1",
                overshoot_mm: optional(3)?,
                rms_error_mm: number(4)?,
                final_abs_error_mm: number(5)?,
                fault: record[6].to_string(),
                fault_time_s: optional(7)?,
            },
        ))
    }

    /// Whether it counts towards the yield: within the band at the end, no fault, an
    /// overshoot of at most `tolerance_mm`.
    pub fn meets(&self, tolerance_mm: f64) -> bool {
        self.time_to_band_s.is_some()
            && self.fault_time_s.is_none()
            && self.overshoot_mm.unwrap_or(0.0) <= tolerance_mm
    }
}

/// One of the worst draws of a group.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Worst {
    /// The run's id.
    pub run: String,
    /// Its index in the run order, when known.
    #[serde(skip)]
    pub index: Option<usize>,
    /// Time to band, s (`null`: never within the band).
    pub time_to_band_s: Option<f64>,
    /// Final |error|, mm.
    pub final_abs_error_mm: f64,
    /// Overshoot, mm.
    pub overshoot_mm: Option<f64>,
    /// The values drawn (and the matrix point).
    #[serde(serialize_with = "point_map")]
    pub point: Vec<(String, toml::Value)>,
}

fn point_map<S: serde::Serializer>(
    point: &[(String, toml::Value)],
    serializer: S,
) -> Result<S::Ok, S::Error> {
    use serde::ser::SerializeMap;
    let mut map = serializer.serialize_map(Some(point.len()))?;
    for (k, v) in point {
        map.serialize_entry(k, v)?;
    }
    map.end()
}

impl Worst {
    /// Larger is worse: never in band first, then the later time to band, then the larger
    /// final error.
    fn badness(&self) -> (f64, f64) {
        (
            self.time_to_band_s.unwrap_or(f64::INFINITY),
            self.final_abs_error_mm,
        )
    }
}

/// The summary of one matrix point of a random case.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GroupStats {
    /// The case's name.
    pub case: String,
    /// The matrix point (no drawn values).
    #[serde(serialize_with = "point_map")]
    pub point: Vec<(String, toml::Value)>,
    /// Runs.
    pub runs: u64,
    /// Runs that meet the yield's criterion.
    pub yielded: u64,
    /// `yielded / runs`.
    pub yield_fraction: f64,
    /// Runs within the band at the end.
    pub in_band: u64,
    /// Runs that latched a fault.
    pub faulted: u64,
    /// Overshoot that still counts as none, mm.
    pub overshoot_tolerance_mm: f64,
    /// Time to band of the runs within the band, s.
    pub time_to_band_s: Quantiles,
    /// Final |error|, mm.
    pub final_abs_error_mm: Quantiles,
    /// RMS error, mm.
    pub rms_error_mm: Quantiles,
    /// Overshoot, mm.
    pub overshoot_mm: Quantiles,
    /// The worst draws, worst first.
    pub worst: Vec<Worst>,
    /// The histograms.
    #[serde(skip)]
    pub histograms: Histograms,
}

/// The histograms of a group.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Histograms {
    /// Time to band, s.
    pub time_to_band_s: LogHistogram,
    /// Final |error|, mm.
    pub final_abs_error_mm: LogHistogram,
    /// RMS error, mm.
    pub rms_error_mm: LogHistogram,
    /// Overshoot, mm.
    pub overshoot_mm: LogHistogram,
}

impl GroupStats {
    /// An empty group.
    pub fn new(case: &str, point: Vec<(String, toml::Value)>, tolerance_mm: f64) -> Self {
        let empty = LogHistogram::default().summary();
        Self {
            case: case.to_string(),
            point,
            runs: 0,
            yielded: 0,
            yield_fraction: 0.0,
            in_band: 0,
            faulted: 0,
            overshoot_tolerance_mm: tolerance_mm,
            time_to_band_s: empty.clone(),
            final_abs_error_mm: empty.clone(),
            rms_error_mm: empty.clone(),
            overshoot_mm: empty,
            worst: Vec::new(),
            histograms: Histograms::default(),
        }
    }

    /// Counts one run.
    pub fn add(
        &mut self,
        index: Option<usize>,
        id: &str,
        point: &[(String, toml::Value)],
        o: &Observation,
    ) {
        self.runs += 1;
        if o.meets(self.overshoot_tolerance_mm) {
            self.yielded += 1;
        }
        if o.fault_time_s.is_some() {
            self.faulted += 1;
        }
        let h = &mut self.histograms;
        if let Some(t) = o.time_to_band_s {
            self.in_band += 1;
            h.time_to_band_s.add(t);
        }
        h.final_abs_error_mm.add(o.final_abs_error_mm);
        h.rms_error_mm.add(o.rms_error_mm);
        if let Some(v) = o.overshoot_mm {
            h.overshoot_mm.add(v);
        }
        let candidate = Worst {
            run: id.to_string(),
            index,
            time_to_band_s: o.time_to_band_s,
            final_abs_error_mm: o.final_abs_error_mm,
            overshoot_mm: o.overshoot_mm,
            point: Vec::new(),
        };
        let worse_than_last = self
            .worst
            .last()
            .is_none_or(|w| candidate.badness() > w.badness());
        if self.worst.len() < WORST || worse_than_last {
            let at = self
                .worst
                .iter()
                .position(|w| candidate.badness() > w.badness())
                .unwrap_or(self.worst.len());
            self.worst.insert(
                at,
                Worst {
                    point: point.to_vec(),
                    ..candidate
                },
            );
            self.worst.truncate(WORST);
        }
    }

    /// Fills the summaries from the histograms.
    pub fn finish(&mut self) {
        let h = &self.histograms;
        self.yield_fraction = if self.runs > 0 {
            self.yielded as f64 / self.runs as f64
        } else {
            0.0
        };
        self.time_to_band_s = h.time_to_band_s.summary();
        self.final_abs_error_mm = h.final_abs_error_mm.summary();
        self.rms_error_mm = h.rms_error_mm.summary();
        self.overshoot_mm = h.overshoot_mm.summary();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_are_within_half_a_percent_of_the_exact_ones() {
        let mut h = LogHistogram::default();
        let mut values: Vec<f64> = (1..=10_000).map(|i| 0.001 * (i as f64).powf(1.7)).collect();
        for v in &values {
            h.add(*v);
        }
        values.sort_by(f64::total_cmp);
        for q in [0.01, 0.1, 0.5, 0.9, 0.99, 1.0] {
            let rank = ((q * values.len() as f64).ceil() as usize).max(1);
            let exact = values[rank - 1];
            let got = h.quantile(q).unwrap();
            assert!(
                (got - exact).abs() <= 0.005 * exact,
                "q {q}: {got} against {exact}"
            );
        }
        assert_eq!(h.max, *values.last().unwrap());
        assert_eq!(h.n, 10_000);
    }

    #[test]
    fn tiny_values_and_empty_histograms() {
        let mut h = LogHistogram::default();
        assert_eq!(h.quantile(0.5), None);
        h.add(0.0);
        h.add(2e-7);
        assert_eq!(h.quantile(1.0), Some(2e-7));
        let total: u64 = h.linear(10).iter().map(|b| b.2).sum();
        assert_eq!(total, 2);
    }

    #[test]
    fn observations_round_trip_exactly() {
        let o = Observation {
            time_to_band_s: Some(0.1 + 0.2),
            late: true,
            overshoot_mm: None,
            rms_error_mm: 1.0 / 3.0,
            final_abs_error_mm: 2f64.sqrt(),
            fault: "none".into(),
            fault_time_s: None,
        };
        let record = csv::StringRecord::from(o.record(7));
        assert_eq!(Observation::parse(&record).unwrap(), (7, o));
    }

    #[test]
    fn the_worst_draws_are_kept_worst_first() {
        let mut g = GroupStats::new("c", Vec::new(), 0.0);
        for i in 0..100 {
            let o = Observation {
                time_to_band_s: if i == 42 { None } else { Some(i as f64 * 0.01) },
                late: false,
                overshoot_mm: Some(0.0),
                rms_error_mm: 0.1,
                final_abs_error_mm: 0.01,
                fault: "none".into(),
                fault_time_s: None,
            };
            g.add(Some(i), &format!("r{i}"), &[], &o);
        }
        let ids: Vec<&str> = g.worst.iter().map(|w| w.run.as_str()).collect();
        assert_eq!(ids[..3], ["r42", "r99", "r98"]);
        assert_eq!(g.worst.len(), WORST);
        assert_eq!(g.yielded, 99);
    }
}
