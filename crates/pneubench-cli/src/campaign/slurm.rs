//! `pneubench campaign FILE --slurm [--shards N] [--submit] [--resume] --out DIR`.
//!
//! Writes into `DIR.slurm/` a job array of shards (`array.sbatch`: task K runs
//! `pneubench campaign FILE --shard K/N --out DIR.slurm/shard-K`), a merge job
//! (`merge.sbatch`: `pneubench campaign merge DIR.slurm/shard-1 ... --out DIR`) and
//! `submit.sh`, which submits the array and the merge with `--dependency=afterok:ARRAY`.
//! Without `--submit` it prints the command; with `--submit` it runs `sbatch` (which reads
//! `SLURM_CONF` from the environment as always), records the job ids in `DIR.slurm/slurm.json`
//! and returns. `--resume` lists every shard as complete or failed (with its log's last
//! line), cancels a merge job left waiting on a failed array, and writes (and submits) an
//! array of the failed shards only, and the merge.

use super::{Args, TraceArg};
use anyhow::Context;
use pneubench_lab::campaign::{MAX_PLAN_RUNS, Plan};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Runs per shard when `--shards` is not given.
const RUNS_PER_SHARD: usize = 1000;
/// Most shards when `--shards` is not given.
const MAX_DEFAULT_SHARDS: usize = 100;

/// `DIR.slurm/slurm.json`.
#[derive(Debug, Serialize, Deserialize)]
struct State {
    campaign_sha256: String,
    shards: usize,
    out: PathBuf,
    array_job: Option<String>,
    merge_job: Option<String>,
}

fn quote(text: &str) -> String {
    format!("'{}'", text.replace('\'', "'\\''"))
}

fn absolute(path: &Path) -> anyhow::Result<PathBuf> {
    std::path::absolute(path).with_context(|| format!("cannot resolve {}", path.display()))
}

/// Whether shard `k` of `n` in `work` is complete and of this campaign.
fn shard_done(work: &Path, k: usize, n: usize, digest: &str) -> Result<(), String> {
    let dir = work.join(format!("shard-{k}"));
    match super::shard::shard_info(&dir) {
        Ok(info) if info.campaign_sha256 == digest && info.k == k && info.n == n => Ok(()),
        Ok(_) => Err("holds a shard of another campaign or split".into()),
        Err(e) => Err(format!("{e:#}")),
    }
}

fn last_line(path: &Path) -> String {
    std::fs::read_to_string(path)
        .ok()
        .and_then(|t| {
            t.lines()
                .rev()
                .find(|l| !l.trim().is_empty())
                .map(str::to_string)
        })
        .unwrap_or_else(|| "(no log)".into())
}

fn sbatch(script: &Path, dependency: Option<&str>) -> anyhow::Result<String> {
    let mut command = Command::new("sbatch");
    command.arg("--parsable");
    if let Some(job) = dependency {
        command.arg(format!("--dependency=afterok:{job}"));
    }
    let output = command
        .arg(script)
        .output()
        .context("cannot run sbatch (is Slurm installed and on PATH?)")?;
    anyhow::ensure!(
        output.status.success(),
        "sbatch {} failed: {}",
        script.display(),
        String::from_utf8_lossy(&output.stderr).trim()
    );
    let text = String::from_utf8_lossy(&output.stdout);
    let id = text.trim().split(';').next().unwrap_or("").to_string();
    anyhow::ensure!(!id.is_empty(), "sbatch printed no job id");
    Ok(id)
}

/// Jobs of `ids` still in the queue: (job id, state, reason).
fn queued(ids: &[&str]) -> anyhow::Result<Vec<(String, String, String)>> {
    let output = Command::new("squeue")
        .args(["-h", "-o", "%i|%T|%r", "-j", &ids.join(",")])
        .output()
        .context("cannot run squeue")?;
    Ok(String::from_utf8_lossy(&output.stdout)
        .lines()
        .filter_map(|l| {
            let mut parts = l.split('|');
            Some((
                parts.next()?.trim().to_string(),
                parts.next()?.trim().to_string(),
                parts.next()?.trim().to_string(),
            ))
        })
        .collect())
}

/// Writes the scripts; returns the path of the array and merge scripts.
fn write_scripts(
    args: &Args,
    work: &Path,
    out: &Path,
    campaign: &str,
    todo: &[usize],
    n: usize,
) -> anyhow::Result<(PathBuf, PathBuf)> {
    let exe = std::env::current_exe().context("cannot find the pneubench executable")?;
    let exe = quote(&exe.display().to_string());
    let logs = work.join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("cannot create {}", logs.display()))?;
    let list: Vec<String> = todo.iter().map(usize::to_string).collect();
    let (cpus, threads) = match args.threads {
        Some(t) => (format!("#SBATCH --cpus-per-task={t}\n"), t.to_string()),
        None => (String::new(), "${SLURM_CPUS_PER_TASK:-1}".to_string()),
    };
    let trace = match args.trace {
        TraceArg::None => "none",
        TraceArg::Csv => "csv",
        TraceArg::Npy => "npy",
    };
    let array = format!(
        "#!/bin/sh\n#SBATCH --job-name=pneubench-shards\n#SBATCH --array={}\n#SBATCH --output={}\n{cpus}\
         # Shard K of {n} of the campaign; `pneubench campaign merge` joins them.\n\
         exec {exe} campaign {} --shard \"$SLURM_ARRAY_TASK_ID/{n}\" --trace {trace} --threads {threads} \
         --out {}\"$SLURM_ARRAY_TASK_ID\"\n",
        list.join(","),
        logs.join("shard-%a.out").display(),
        quote(campaign),
        quote(&work.join("shard-").display().to_string()),
    );
    let shards: Vec<String> = (1..=n)
        .map(|k| quote(&work.join(format!("shard-{k}")).display().to_string()))
        .collect();
    let merge = format!(
        "#!/bin/sh\n#SBATCH --job-name=pneubench-merge\n#SBATCH --output={}\n\
         exec {exe} campaign merge {} --out {}\n",
        logs.join("merge.out").display(),
        shards.join(" "),
        quote(&out.display().to_string())
    );
    let array_path = work.join("array.sbatch");
    let merge_path = work.join("merge.sbatch");
    let submit = format!(
        "#!/bin/sh\nset -e\njob=$(sbatch --parsable {})\njob=${{job%%;*}}\n\
         sbatch --parsable --dependency=afterok:$job {}\n",
        quote(&array_path.display().to_string()),
        quote(&merge_path.display().to_string())
    );
    for (path, text) in [
        (&array_path, array),
        (&merge_path, merge),
        (&work.join("submit.sh"), submit),
    ] {
        crate::output::write_atomically(path, text.as_bytes())?;
    }
    Ok((array_path, merge_path))
}

/// Runs `--slurm`.
pub fn run(args: &Args, out: &Path) -> anyhow::Result<()> {
    let text = pneubench_lab::campaign::campaign_text(&args.campaign)?;
    let plan = Plan::from_toml_str(&text, &args.campaign, MAX_PLAN_RUNS)?;
    plan.check()?;
    let digest = super::shard::sha256_hex(text.as_bytes());
    let out = absolute(out)?;
    let work = PathBuf::from(format!("{}.slurm", out.display()));
    let campaign = if pneubench_lab::campaign::builtin(&args.campaign).is_some() {
        args.campaign.clone()
    } else {
        absolute(Path::new(&args.campaign))?.display().to_string()
    };
    let state_path = work.join("slurm.json");
    let previous: Option<State> = match std::fs::read_to_string(&state_path) {
        Err(_) => None,
        Ok(text) => Some(serde_json::from_str(&text).with_context(|| {
            format!(
                "{}: not a submission record pneubench wrote; remove {} to start afresh",
                state_path.display(),
                work.display()
            )
        })?),
    };
    let (n, todo) = if args.resume {
        let Some(state) = &previous else {
            anyhow::bail!(
                "--resume: {} holds no earlier submission ({} is missing)",
                work.display(),
                state_path.display()
            );
        };
        anyhow::ensure!(
            state.campaign_sha256 == digest,
            "--resume: the campaign changed since it was submitted (its digest differs); \
             submit it afresh with another --out"
        );
        anyhow::ensure!(
            args.shards.is_none_or(|s| s == state.shards),
            "--resume: it was submitted with --shards {}",
            state.shards
        );
        if args.submit {
            cancel_stale(state)?;
        }
        let n = state.shards;
        anyhow::ensure!(
            (1..=plan.len()).contains(&n),
            "--resume: {} says {n} shards, but the campaign has {} runs (1 to {} shards): the \
             file was changed; remove {} to start afresh",
            state_path.display(),
            plan.len(),
            plan.len(),
            work.display()
        );
        let mut failed = Vec::new();
        for k in 1..=n {
            match shard_done(&work, k, n, &digest) {
                Ok(()) => println!("shard {k}/{n}: complete"),
                Err(why) => {
                    println!(
                        "shard {k}/{n}: failed ({why}); log {}: {}",
                        work.join(format!("logs/shard-{k}.out")).display(),
                        last_line(&work.join(format!("logs/shard-{k}.out")))
                    );
                    failed.push(k);
                }
            }
        }
        if failed.is_empty() && out.join(crate::output::MANIFEST).exists() {
            println!(
                "every shard is complete and {} holds the merge: nothing to do",
                out.display()
            );
            return Ok(());
        }
        (n, failed)
    } else {
        anyhow::ensure!(
            previous.is_none(),
            "--slurm: {} holds an earlier submission; rerun its failed shards with --resume, \
             or remove it",
            work.display()
        );
        let n = args.shards.unwrap_or_else(|| {
            plan.len()
                .div_ceil(RUNS_PER_SHARD)
                .clamp(1, MAX_DEFAULT_SHARDS)
        });
        anyhow::ensure!(
            (1..=plan.len()).contains(&n),
            "--shards {n}: must be from 1 to the number of runs ({})",
            plan.len()
        );
        (n, (1..=n).collect())
    };
    std::fs::create_dir_all(&work).with_context(|| format!("cannot create {}", work.display()))?;
    let (array, merge) = write_scripts(args, &work, &out, &campaign, &todo, n)?;
    let mut state = State {
        campaign_sha256: digest,
        shards: n,
        out: out.clone(),
        array_job: None,
        merge_job: None,
    };
    if !args.submit {
        if let Some(previous) = previous {
            state.array_job = previous.array_job;
            state.merge_job = previous.merge_job;
        }
        save(&state_path, &state)?;
        println!(
            "wrote {} (shards {} of {n}, {} runs in all) and {}; submit them with\n  sh {}",
            array.display(),
            list(&todo),
            plan.len(),
            merge.display(),
            work.join("submit.sh").display()
        );
        return Ok(());
    }
    let array_job = if todo.is_empty() {
        None
    } else {
        Some(sbatch(&array, None)?)
    };
    let merge_job = sbatch(&merge, array_job.as_deref())?;
    state.array_job = array_job.clone();
    state.merge_job = Some(merge_job.clone());
    save(&state_path, &state)?;
    println!(
        "submitted {}merge job {merge_job}; when they finish, {} holds the merged results \
         (check or rerun failed shards with: pneubench campaign {} --slurm --resume --submit --out {})",
        array_job.map_or(String::new(), |j| format!(
            "array job {j} (shards {} of {n}) and ",
            list(&todo)
        )),
        out.display(),
        args.campaign,
        out.display()
    );
    Ok(())
}

fn list(todo: &[usize]) -> String {
    todo.iter()
        .map(usize::to_string)
        .collect::<Vec<_>>()
        .join(",")
}

fn save(path: &Path, state: &State) -> anyhow::Result<()> {
    crate::output::write_atomically(
        path,
        (serde_json::to_string_pretty(state)? + "\n").as_bytes(),
    )
}

/// Refuses while shards still run; cancels a merge job left waiting on a failed array.
fn cancel_stale(state: &State) -> anyhow::Result<()> {
    let ids: Vec<&str> = state
        .array_job
        .iter()
        .chain(&state.merge_job)
        .map(String::as_str)
        .collect();
    if ids.is_empty() {
        return Ok(());
    }
    let jobs = queued(&ids)?;
    let merge = state.merge_job.as_deref();
    if let Some((id, job_state, _)) = jobs.iter().find(|(id, ..)| Some(id.as_str()) != merge) {
        anyhow::bail!("--resume: job {id} is still {job_state}; wait for the shards to finish");
    }
    for (id, job_state, reason) in jobs {
        if job_state == "RUNNING" {
            anyhow::bail!("--resume: the merge job {id} is running; wait for it");
        }
        let _ = Command::new("scancel").arg(&id).status();
        println!("cancelled merge job {id} ({job_state}, {reason})");
    }
    Ok(())
}
