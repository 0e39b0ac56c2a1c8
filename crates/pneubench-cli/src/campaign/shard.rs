//! Shard outputs (`--shard K/N`) and `pneubench campaign merge DIR... --out DIR`.
//!
//! The merge refuses shards that are not one campaign's complete set: a directory without a
//! complete `manifest.json` or whose files differ from it (size or SHA-256), one whose files
//! are not a shard's fixed set (`results.csv`, `results.json`, `observations.csv`,
//! `campaign.toml`, `shard.json`, and with `--trace csv|npy` one `runs/<id>.csv|npy` per
//! run), whose
//! `campaign.toml` is not the text its `shard.json` names, or whose run count is not its
//! share; a shard of another campaign (another digest of the campaign's text), of another N
//! or written with another `--trace`; a shard given twice, or a missing one. Then it writes, through an output transaction, `results.csv` and
//! `results.json` with the unsharded run's bytes, and the report.

use crate::output::{MANIFEST, Transaction, files_under, manifest_name};
use anyhow::Context;
use pneubench_lab::campaign::{MAX_PLAN_RUNS, Plan};
use pneubench_lab::report::{ReportInfo, render_kept, utc_now};
use pneubench_lab::runner::Shard;
use pneubench_lab::shard::{CAMPAIGN_TOML, SHARD_JSON, ShardInfo};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

/// Parses `K/N` (1 <= K <= N).
pub fn parse_shard(text: &str) -> anyhow::Result<Shard> {
    let parsed = text.split_once('/').and_then(|(k, n)| {
        Some((
            k.trim().parse::<usize>().ok()?,
            n.trim().parse::<usize>().ok()?,
        ))
    });
    match parsed {
        Some((k, n)) if n >= 1 && (1..=n).contains(&k) => Ok(Shard { k, n }),
        _ => anyhow::bail!("--shard {text}: expected K/N with 1 <= K <= N, e.g. --shard 2/8"),
    }
}

/// SHA-256 of `bytes`, hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Writes a shard output's `campaign.toml` and `shard.json`.
pub fn write_extras(
    transaction: &Transaction,
    plan: &Plan,
    origin: &str,
    text: &str,
    part: Shard,
    runs: usize,
    trace: &str,
) -> anyhow::Result<()> {
    transaction.write(CAMPAIGN_TOML, text.as_bytes())?;
    let info = ShardInfo {
        pneubench_shard: 1,
        campaign: plan.campaign.name.clone(),
        origin: origin.to_string(),
        campaign_sha256: sha256_hex(text.as_bytes()),
        k: part.k,
        n: part.n,
        runs,
        total_runs: plan.len(),
        trace: Some(trace.to_string()),
    };
    transaction.write(
        SHARD_JSON,
        (serde_json::to_string_pretty(&info)? + "\n").as_bytes(),
    )
}

#[derive(serde::Deserialize)]
struct ManifestFile {
    path: String,
    bytes: u64,
    sha256: String,
}

#[derive(serde::Deserialize)]
struct Manifest {
    complete: bool,
    files: Vec<ManifestFile>,
}

/// Checks that `dir` is a complete output: its manifest says so, every file it lists has
/// its size and digest, and it holds no file the manifest does not list. Returns the listed
/// paths.
pub fn check_complete(dir: &Path) -> anyhow::Result<Vec<String>> {
    let path = dir.join(MANIFEST);
    let text = std::fs::read_to_string(&path).with_context(|| {
        format!(
            "{}: not a complete output (no readable {MANIFEST}; the shard did not finish)",
            dir.display()
        )
    })?;
    let manifest: Manifest = serde_json::from_str(&text)
        .with_context(|| format!("{}: {MANIFEST} is malformed", dir.display()))?;
    anyhow::ensure!(
        manifest.complete,
        "{}: its {MANIFEST} says it is incomplete",
        dir.display()
    );
    // The walk first: it refuses links and FIFOs before any listed file is opened.
    let found = files_under(dir)?;
    for file in &manifest.files {
        let full = dir.join(&file.path);
        let mut reader = std::fs::File::open(&full).with_context(|| {
            format!(
                "{}: {} is in its {MANIFEST} but missing (incomplete shard)",
                dir.display(),
                file.path
            )
        })?;
        let mut hasher = Sha256::new();
        let bytes = std::io::copy(&mut reader, &mut hasher)
            .with_context(|| format!("cannot read {}", full.display()))?;
        let digest: String = hasher
            .finalize()
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect();
        anyhow::ensure!(
            bytes == file.bytes && digest == file.sha256,
            "{}: {} differs from its {MANIFEST} ({bytes} bytes, listed {}; the shard is \
             incomplete or was changed)",
            dir.display(),
            file.path,
            file.bytes
        );
    }
    let listed: Vec<String> = manifest.files.into_iter().map(|f| f.path).collect();
    for found in found.iter().map(|p| manifest_name(p)) {
        anyhow::ensure!(
            found == MANIFEST || listed.contains(&found),
            "{}: {found} is not in its {MANIFEST} (a file added after the output was written)",
            dir.display()
        );
    }
    Ok(listed)
}

/// The files every shard output holds besides its manifest.
const SHARD_FILES: [&str; 5] = [
    "results.csv",
    "results.json",
    pneubench_lab::shard::OBSERVATIONS_CSV,
    CAMPAIGN_TOML,
    SHARD_JSON,
];

/// Checks a shard output's files against its `shard.json`: the fixed set, one trace per run
/// with `--trace csv`, the campaign's text, and its share of the runs.
fn check_shard_files(dir: &Path, listed: &[String], info: &ShardInfo) -> anyhow::Result<()> {
    for name in SHARD_FILES {
        anyhow::ensure!(
            listed.iter().any(|l| l == name),
            "{}: not a shard output: {name} is missing from its {MANIFEST}",
            dir.display()
        );
    }
    let traces = listed.iter().filter(|l| l.starts_with("runs/")).count();
    if let Some(other) = listed
        .iter()
        .find(|l| !SHARD_FILES.contains(&l.as_str()) && !l.starts_with("runs/"))
    {
        anyhow::bail!(
            "{}: {other} is not a file of a shard output (a shard holds {} and runs/)",
            dir.display(),
            SHARD_FILES.join(", ")
        );
    }
    let part = Shard {
        k: info.k,
        n: info.n,
    };
    anyhow::ensure!(
        info.n >= 1 && (1..=info.n).contains(&info.k),
        "merge: {}: shard {}/{} is out of range",
        dir.display(),
        info.k,
        info.n
    );
    let share = part.count(info.total_runs);
    anyhow::ensure!(
        info.runs == share,
        "{}: its {SHARD_JSON} says {} runs, but shard {}/{} of {} runs holds {share}",
        dir.display(),
        info.runs,
        info.k,
        info.n,
        info.total_runs
    );
    match info.trace.as_deref() {
        Some(kind @ ("csv" | "npy")) => {
            let right = listed
                .iter()
                .filter(|l| l.starts_with("runs/") && l.ends_with(&format!(".{kind}")))
                .count();
            anyhow::ensure!(
                traces == info.runs && right == traces,
                "{}: written with --trace {kind}, it holds {traces} traces ({right} of them \
                 .{kind}) for {} runs",
                dir.display(),
                info.runs
            );
        }
        _ => anyhow::ensure!(
            traces == 0,
            "{}: written without traces, it holds {traces} files under runs/",
            dir.display()
        ),
    }
    let text = std::fs::read(dir.join(CAMPAIGN_TOML))
        .with_context(|| format!("cannot read {}", dir.join(CAMPAIGN_TOML).display()))?;
    anyhow::ensure!(
        sha256_hex(&text) == info.campaign_sha256,
        "{}: its {CAMPAIGN_TOML} is not the campaign its {SHARD_JSON} names (digest {}, named \
         {})",
        dir.display(),
        &sha256_hex(&text)[..12],
        &info.campaign_sha256[..12.min(info.campaign_sha256.len())]
    );
    Ok(())
}

/// Reads and checks a shard output's `shard.json`.
pub fn shard_info(dir: &Path) -> anyhow::Result<ShardInfo> {
    let listed = check_complete(dir)?;
    let path = dir.join(SHARD_JSON);
    let text = std::fs::read_to_string(&path).with_context(|| {
        format!(
            "{}: not a shard output (no {SHARD_JSON}; write shards with --shard K/N)",
            dir.display()
        )
    })?;
    let info: ShardInfo =
        serde_json::from_str(&text).with_context(|| format!("{}: malformed", path.display()))?;
    anyhow::ensure!(
        info.pneubench_shard == 1,
        "{}: format version {} (this pneubench reads version 1)",
        path.display(),
        info.pneubench_shard
    );
    anyhow::ensure!(
        matches!(info.trace.as_deref(), None | Some("csv" | "npy" | "none")),
        "{}: unknown trace kind {:?} (csv, npy or none)",
        path.display(),
        info.trace.as_deref().unwrap_or_default()
    );
    check_shard_files(dir, &listed, &info)?;
    Ok(info)
}

/// The shard outputs `dirs` in shard order, checked to be one campaign's complete set.
pub fn order_shards(dirs: &[PathBuf]) -> anyhow::Result<(Vec<PathBuf>, ShardInfo)> {
    anyhow::ensure!(
        !dirs.is_empty(),
        "merge: name the shard outputs: pneubench campaign merge DIR1 DIR2 ... --out DIR"
    );
    let mut infos = Vec::with_capacity(dirs.len());
    for dir in dirs {
        infos.push(shard_info(dir)?);
    }
    let first = infos[0].clone();
    let mut slots: Vec<Option<PathBuf>> = vec![None; first.n];
    for (dir, info) in dirs.iter().zip(&infos) {
        anyhow::ensure!(
            info.campaign_sha256 == first.campaign_sha256,
            "merge: {} is a shard of another campaign (`{}`, digest {}) than {} (`{}`, digest {})",
            dir.display(),
            info.campaign,
            &info.campaign_sha256[..12.min(info.campaign_sha256.len())],
            dirs[0].display(),
            first.campaign,
            &first.campaign_sha256[..12.min(first.campaign_sha256.len())]
        );
        anyhow::ensure!(
            info.n == first.n && info.total_runs == first.total_runs,
            "merge: {} is shard {}/{} but {} is shard {}/{}: all shards must split the campaign \
             the same way",
            dir.display(),
            info.k,
            info.n,
            dirs[0].display(),
            first.k,
            first.n
        );
        anyhow::ensure!(
            info.campaign == first.campaign,
            "merge: {} is a shard of campaign `{}` but {} of `{}`",
            dir.display(),
            info.campaign,
            dirs[0].display(),
            first.campaign
        );
        anyhow::ensure!(
            info.trace == first.trace,
            "merge: {} was written with --trace {} but {} with --trace {}: write every shard \
             with the same --trace",
            dir.display(),
            info.trace.as_deref().unwrap_or("(not recorded)"),
            dirs[0].display(),
            first.trace.as_deref().unwrap_or("(not recorded)")
        );
        let slot = &mut slots[info.k - 1];
        if let Some(other) = slot {
            anyhow::bail!(
                "merge: shard {}/{} is given twice: {} and {}",
                info.k,
                info.n,
                other.display(),
                dir.display()
            );
        }
        *slot = Some(dir.clone());
    }
    let missing: Vec<String> = slots
        .iter()
        .enumerate()
        .filter(|(_, s)| s.is_none())
        .map(|(k, _)| format!("{}/{}", k + 1, first.n))
        .collect();
    anyhow::ensure!(
        missing.is_empty(),
        "merge: missing shard{} {} of campaign `{}`",
        if missing.len() == 1 { "" } else { "s" },
        missing.join(", "),
        first.campaign
    );
    Ok((slots.into_iter().flatten().collect(), first))
}

/// `path` made absolute with its deepest existing ancestor's symbolic links resolved (the rest
/// does not exist yet, so it holds none).
fn resolved(path: &Path) -> PathBuf {
    let absolute = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    let mut base = absolute.as_path();
    let mut rest = Vec::new();
    loop {
        if let Ok(real) = base.canonicalize() {
            return rest.iter().rev().fold(real, |p, c| p.join(c));
        }
        match (base.parent(), base.file_name()) {
            (Some(parent), Some(name)) => {
                rest.push(name.to_os_string());
                base = parent;
            }
            _ => return absolute,
        }
    }
}

/// `pneubench campaign merge DIR... --out DIR`.
pub fn merge(dirs: &[PathBuf], out: &Path) -> anyhow::Result<()> {
    let started = std::time::Instant::now();
    // The merge replaces --out whole: it must not be one of its own shards, hold one, or lie
    // inside one (a shard with an output in it is no longer a shard's fixed set).
    let target = resolved(out);
    for dir in dirs {
        if let Ok(shard) = dir.canonicalize() {
            anyhow::ensure!(
                !shard.starts_with(&target) && !target.starts_with(&shard),
                "merge: --out {} is, holds or lies inside the shard {} it would merge: choose \
                 another --out",
                out.display(),
                dir.display()
            );
        }
    }
    let (ordered, info) = order_shards(dirs)?;
    let text = std::fs::read_to_string(ordered[0].join(CAMPAIGN_TOML))
        .with_context(|| format!("cannot read {}", ordered[0].join(CAMPAIGN_TOML).display()))?;
    let plan = Plan::from_toml_str(&text, &info.origin, MAX_PLAN_RUNS)?;
    anyhow::ensure!(
        plan.campaign.name == info.campaign,
        "merge: the shards name campaign `{}`, their campaign.toml is `{}`",
        info.campaign,
        plan.campaign.name
    );
    anyhow::ensure!(
        plan.len() == info.total_runs,
        "merge: the campaign has {} runs but its shards say {}",
        plan.len(),
        info.total_runs
    );
    let transaction = Transaction::dir(out)?;
    let staging = transaction.path().to_path_buf();
    let kept = pneubench_lab::shard::merge(&plan, &ordered, &staging)?;
    let mut traces = 0;
    for dir in &ordered {
        let runs = dir.join("runs");
        if !runs.is_dir() {
            continue;
        }
        if traces == 0 {
            transaction.create_subdir("runs")?;
        }
        for entry in
            std::fs::read_dir(&runs).with_context(|| format!("cannot list {}", runs.display()))?
        {
            let entry = entry?;
            std::fs::copy(entry.path(), staging.join("runs").join(entry.file_name()))
                .with_context(|| format!("cannot copy {}", entry.path().display()))?;
            traces += 1;
        }
    }
    let report_info = ReportInfo {
        command: format!("pneubench campaign {} --out {}", info.origin, out.display()),
        date: utc_now(),
    };
    transaction.write(
        "report.html",
        render_kept(&plan, &kept, &report_info).as_bytes(),
    )?;
    transaction.commit()?;
    println!(
        "merged {} shards of `{}` ({} runs) in {:.2} s; wrote {}/results.csv, results.json, \
         report.html, {}manifest.json",
        ordered.len(),
        info.campaign,
        plan.len(),
        started.elapsed().as_secs_f64(),
        out.display(),
        if traces > 0 { "runs/, " } else { "" }
    );
    Ok(())
}
