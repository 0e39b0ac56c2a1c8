//! Shards of a campaign and their merge.
//!
//! Shard `K/N` runs the runs whose index `i` has `i % N == K - 1` (see
//! [`crate::runner::Shard`]) and writes, beside the usual `results.csv` and `results.json` of
//! its runs, `observations.csv` (what the report's summaries take from every run, exactly),
//! `campaign.toml` (the campaign's text) and `shard.json` ([`ShardInfo`]). The merge reads the
//! shards' files row by row, round robin (run `i` is row `i / N` of shard `i % N + 1`), and
//! writes `results.csv` and `results.json` with the same bytes as the unsharded run: the same
//! header, the rows and run entries copied as they are, and a tail computed from the same
//! numbers (the runs the report shows are simulated again: same config, same seed, same
//! result, bit for bit). Memory is independent of the number of runs.

use crate::campaign::{CampaignError, Plan};
use crate::report::Kept;
use crate::results::ResultsWriter;
use crate::stats::{OBSERVATION_COLUMNS, Observation};
use serde::{Deserialize, Serialize};
use std::io::BufRead;
use std::path::{Path, PathBuf};

/// `shard.json`: which campaign and which part of it a shard output holds.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ShardInfo {
    /// Format version (1).
    pub pneubench_shard: u32,
    /// The campaign's name.
    pub campaign: String,
    /// How it was named on the command line (a built-in name or a path).
    pub origin: String,
    /// SHA-256 of the campaign's text (`campaign.toml`), hex.
    pub campaign_sha256: String,
    /// This shard, 1 to `n`.
    pub k: usize,
    /// Shards in all.
    pub n: usize,
    /// Runs in this shard.
    pub runs: usize,
    /// Runs in the campaign.
    pub total_runs: usize,
    /// The `--trace` it was written with (`csv` or `none`; absent in shards written before
    /// it was recorded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trace: Option<String>,
}

/// The file names of a shard output besides the results.
pub const SHARD_JSON: &str = "shard.json";
/// The campaign's text in a shard output.
pub const CAMPAIGN_TOML: &str = "campaign.toml";
/// The observations of a shard output.
pub const OBSERVATIONS_CSV: &str = "observations.csv";

fn error(path: &Path, cause: impl std::fmt::Display) -> CampaignError {
    CampaignError::ReadOutput {
        path: path.display().to_string(),
        cause: cause.to_string(),
    }
}

/// Reads the run entries of a `results.json` that [`ResultsWriter`] wrote, one at a time.
pub struct JsonRuns {
    lines: std::io::Lines<std::io::BufReader<std::fs::File>>,
    path: PathBuf,
    done: bool,
}

impl JsonRuns {
    /// Opens `path` and reads up to its first run.
    pub fn open(path: &Path) -> Result<Self, CampaignError> {
        let file = std::fs::File::open(path).map_err(|e| error(path, e))?;
        let mut lines = std::io::BufReader::new(file).lines();
        loop {
            let line = lines
                .next()
                .ok_or_else(|| error(path, "no \"runs\" list"))?
                .map_err(|e| error(path, e))?;
            if line == "  \"runs\": [" {
                return Ok(Self {
                    lines,
                    path: path.to_path_buf(),
                    done: false,
                });
            }
            if line == "  \"runs\": []," {
                return Ok(Self {
                    lines,
                    path: path.to_path_buf(),
                    done: true,
                });
            }
        }
    }

    /// The next run entry's text (indented as in the file, without its separator).
    pub fn next_run(&mut self) -> Result<Option<String>, CampaignError> {
        if self.done {
            return Ok(None);
        }
        let mut text = String::new();
        for line in self.lines.by_ref() {
            let line = line.map_err(|e| error(&self.path, e))?;
            if text.is_empty() {
                if line == "  ]," {
                    self.done = true;
                    return Ok(None);
                }
                if line != "    {" {
                    return Err(error(&self.path, format!("unexpected line {line:?}")));
                }
            } else {
                text.push('\n');
            }
            if line == "    }," || line == "    }" {
                text.push_str("    }");
                return Ok(Some(text));
            }
            text.push_str(&line);
        }
        Err(error(&self.path, "ends inside the runs list"))
    }
}

/// One shard's readers.
struct Reader {
    csv: csv::Reader<std::fs::File>,
    json: JsonRuns,
    observations: csv::Reader<std::fs::File>,
    dir: PathBuf,
}

/// Merges complete shard outputs (`dirs`, in shard order 1 to N, already checked to be one
/// campaign) into `out`: `results.csv` and `results.json`. Returns what the report needs,
/// with the runs it shows simulated again; `keep_trace` says which keep their traces.
pub fn merge(plan: &Plan, dirs: &[PathBuf], out: &Path) -> Result<Kept, CampaignError> {
    let n = dirs.len();
    let mut readers = Vec::with_capacity(n);
    let mut header: Option<csv::ByteRecord> = None;
    for dir in dirs {
        let csv_path = dir.join("results.csv");
        let mut csv = csv::Reader::from_path(&csv_path).map_err(|e| error(&csv_path, e))?;
        let own = csv.byte_headers().map_err(|e| error(&csv_path, e))?.clone();
        if header.as_ref().is_some_and(|h| *h != own) {
            return Err(error(
                &csv_path,
                "its header differs from the first shard's",
            ));
        }
        header = Some(own);
        let obs_path = dir.join(OBSERVATIONS_CSV);
        readers.push(Reader {
            csv,
            json: JsonRuns::open(&dir.join("results.json"))?,
            observations: csv::Reader::from_path(&obs_path).map_err(|e| error(&obs_path, e))?,
            dir: dir.clone(),
        });
    }
    let mut writer = ResultsWriter::create(out, plan)?;
    let mut kept = Kept::new(plan);
    let chosen = crate::report::selection(plan);
    let mut row = csv::ByteRecord::new();
    let mut record = csv::StringRecord::new();
    for index in 0..plan.len() {
        let reader = &mut readers[index % n];
        let dir = reader.dir.display().to_string();
        let short = |what: &str| CampaignError::ReadOutput {
            path: dir.clone(),
            cause: format!("{what} ends before run {index}"),
        };
        if !reader
            .csv
            .read_byte_record(&mut row)
            .map_err(|e| error(&reader.dir, e))?
        {
            return Err(short("results.csv"));
        }
        let json = reader
            .json
            .next_run()?
            .ok_or_else(|| short("results.json"))?;
        if !reader
            .observations
            .read_record(&mut record)
            .map_err(|e| error(&reader.dir, e))?
        {
            return Err(short(OBSERVATIONS_CSV));
        }
        let (at, observation) = Observation::parse(&record)
            .map_err(|e| error(&reader.dir.join(OBSERVATIONS_CSV), e))?;
        if at != index {
            return Err(error(
                &reader.dir.join(OBSERVATIONS_CSV),
                format!("holds run {at} where run {index} belongs"),
            ));
        }
        writer.push_raw(&row, &json)?;
        let (case, point, _, id) = plan.point(index);
        kept.observe_run(Some(index), case, &id, &point, &observation);
    }
    for reader in &mut readers {
        if reader
            .csv
            .read_byte_record(&mut row)
            .map_err(|e| error(&reader.dir, e))?
            || reader.json.next_run()?.is_some()
        {
            return Err(error(&reader.dir, "holds more runs than its share"));
        }
    }
    rerun_shown(plan, &chosen, &mut kept)?;
    writer.finish_with(
        &crate::results::comparisons_with(plan, &|i| kept.metrics(i)),
        kept.random_summary().as_ref(),
    )?;
    Ok(kept)
}

/// Simulates the runs the report shows again (in parallel): their metrics, the traces it
/// draws, and a faults campaign's first outcomes.
fn rerun_shown(
    plan: &Plan,
    chosen: &crate::report::Selection,
    kept: &mut Kept,
) -> Result<(), CampaignError> {
    use rayon::prelude::*;
    let faults = plan.campaign.results == crate::campaign::ResultsKind::Faults;
    let indices: Vec<usize> = chosen.metrics.iter().copied().collect();
    let done: Vec<Result<(usize, crate::RunResult, Option<_>), CampaignError>> = indices
        .par_iter()
        .map(|&index| {
            let spec = plan.build(index)?;
            let mut outcome = spec.experiment.simulate();
            let fault = faults.then(|| crate::faults::outcome_of(&spec, &outcome.trace.rows));
            if !chosen.traces.contains(&index) {
                outcome.trace = pneubench_sim::Trace::default();
            }
            Ok((index, crate::RunResult { spec, outcome }, fault))
        })
        .collect();
    for item in done {
        let (index, result, fault) = item?;
        if let Some(fault) = fault
            && kept.faults.len() < crate::report::MAX_TABLE_RUNS
        {
            kept.faults.push(fault);
        }
        kept.runs.insert(index, result);
    }
    Ok(())
}

/// A shard's `observations.csv`, written as runs finish.
pub struct ObservationWriter {
    csv: csv::Writer<std::io::BufWriter<std::fs::File>>,
    path: PathBuf,
}

impl ObservationWriter {
    /// Creates `dir/observations.csv` with its header.
    pub fn create(dir: &Path) -> Result<Self, CampaignError> {
        let path = dir.join(OBSERVATIONS_CSV);
        let fail = |e: &dyn std::fmt::Display| CampaignError::Write {
            path: path.display().to_string(),
            cause: e.to_string(),
        };
        let file = std::fs::File::create(&path).map_err(|e| fail(&e))?;
        let mut csv = csv::Writer::from_writer(std::io::BufWriter::new(file));
        csv.write_record(OBSERVATION_COLUMNS)
            .map_err(|e| fail(&e))?;
        Ok(Self { csv, path })
    }

    /// Appends run `index`.
    pub fn push(&mut self, index: usize, o: &Observation) -> Result<(), CampaignError> {
        self.csv
            .write_record(o.record(index))
            .map_err(|e| CampaignError::Write {
                path: self.path.display().to_string(),
                cause: e.to_string(),
            })
    }

    /// Flushes and closes it.
    pub fn finish(mut self) -> Result<(), CampaignError> {
        self.csv.flush().map_err(|e| CampaignError::Write {
            path: self.path.display().to_string(),
            cause: e.to_string(),
        })
    }
}
