//! `--shard K/N` and `campaign merge`: the merged results.csv and results.json are the
//! unsharded run's bytes (a random case crossed with a matrix, and a case with a reference
//! table), and every set of shards that is not one campaign's complete set is refused.

mod common;
use common::{pneubench, scratch};
use std::path::{Path, PathBuf};

const CAMPAIGN: &str = r#"
name = "sharded"
seed = 3
[defaults]
run = { duration_s = 0.4 }
trajectory = { target_mm = 6.35 }
[[cases]]
name = "plain"
[cases.matrix]
"controller.scheme" = ["smc1", "smc2", "smc3"]
[[cases]]
name = "drawn"
[cases.matrix]
"controller.scheme" = ["smc2", "smc3"]
[cases.random]
draws = 11
"plant.static_friction_n" = { dist = "uniform", low = 0.9, high = 1.26 }
"plant.added_mass_kg" = { dist = "truncated_normal", mean = 0.2, std = 0.2, low = 0.0, high = 0.5 }
[[tables]]
id = "t"
title = "a reference"
case = "plain"
time_to_band_s = { smc1 = 0.3, smc2 = 0.3, smc3 = 0.3 }
"#;

fn ok(args: &[&str]) -> String {
    let output = pneubench(args);
    assert!(
        output.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8_lossy(&output.stdout).into_owned()
}

fn refused(args: &[&str], expected: &str) {
    let output = pneubench(args);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success(), "{args:?} was accepted");
    assert!(stderr.contains(expected), "{args:?}: {stderr}");
}

fn s(path: &Path) -> &str {
    path.to_str().unwrap()
}

fn shards(dir: &Path, file: &Path, n: usize, trace: &str) -> Vec<PathBuf> {
    (1..=n)
        .map(|k| {
            let out = dir.join(format!("shard-{k}"));
            ok(&[
                "campaign",
                s(file),
                "--shard",
                &format!("{k}/{n}"),
                "--trace",
                trace,
                "--out",
                s(&out),
            ]);
            out
        })
        .collect()
}

/// Rewrites `name` in the output `dir` and its manifest entry, as a tool that knows the
/// manifest format could: the manifest check alone cannot see the change.
fn reseal(dir: &Path, name: &str, bytes: &[u8]) {
    use sha2::{Digest, Sha256};
    std::fs::write(dir.join(name), bytes).unwrap();
    let path = dir.join("manifest.json");
    let mut manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let digest: String = Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    for file in manifest["files"].as_array_mut().unwrap() {
        if file["path"] == name {
            file["bytes"] = serde_json::json!(bytes.len());
            file["sha256"] = serde_json::json!(digest);
        }
    }
    std::fs::write(&path, serde_json::to_string_pretty(&manifest).unwrap()).unwrap();
}

fn strip_meta(html: &str) -> String {
    let start = html.find("<p class=\"meta\">").unwrap();
    let end = start + html[start..].find("</p>").unwrap();
    format!("{}{}", &html[..start], &html[end..])
}

#[test]
fn merged_shards_are_the_unsharded_run_byte_for_byte() {
    let dir = scratch("shards-identity");
    let file = dir.join("c.toml");
    std::fs::write(&file, CAMPAIGN).unwrap();
    let single = dir.join("single");
    ok(&["campaign", s(&file), "--out", s(&single)]);
    for n in [1, 4, 7] {
        let parts = shards(&dir.join(format!("n{n}")), &file, n, "csv");
        let merged = dir.join(format!("merged-{n}"));
        let mut args = vec!["campaign", "merge"];
        // In any order.
        let reversed: Vec<&str> = parts.iter().rev().map(|p| s(p)).collect();
        args.extend(reversed);
        args.extend(["--out", s(&merged)]);
        ok(&args);
        for name in ["results.csv", "results.json"] {
            let a = std::fs::read(single.join(name)).unwrap();
            let b = std::fs::read(merged.join(name)).unwrap();
            assert!(a == b, "{n} shards: {name} differs");
        }
        let report =
            |d: &Path| strip_meta(&std::fs::read_to_string(d.join("report.html")).unwrap());
        assert_eq!(
            report(&single),
            report(&merged),
            "{n} shards: the report differs"
        );
        let traces = std::fs::read_dir(merged.join("runs")).unwrap().count();
        assert_eq!(traces, 3 + 22);
        assert!(merged.join("manifest.json").exists());
    }
    let json = std::fs::read_to_string(single.join("results.json")).unwrap();
    assert!(json.contains("\"random\": ["), "no random summary");
    assert!(json.contains("\"comparisons\": [\n"), "no comparisons");
}

#[test]
fn merge_refuses_what_is_not_one_complete_campaign() {
    let dir = scratch("shards-refusals");
    let file = dir.join("c.toml");
    std::fs::write(&file, CAMPAIGN).unwrap();
    let parts = shards(&dir.join("a"), &file, 3, "none");
    let out = dir.join("merged");
    let out = s(&out);
    let p: Vec<&str> = parts.iter().map(|p| s(p)).collect();
    refused(
        &["campaign", "merge", p[0], p[2], "--out", out],
        "missing shard 2/3",
    );
    refused(
        &["campaign", "merge", p[0], p[1], p[1], p[2], "--out", out],
        "shard 2/3 is given twice",
    );
    let other_file = dir.join("other.toml");
    std::fs::write(&other_file, CAMPAIGN.replace("seed = 3", "seed = 4")).unwrap();
    let other = shards(&dir.join("b"), &other_file, 3, "none");
    refused(
        &["campaign", "merge", p[0], s(&other[1]), p[2], "--out", out],
        "is a shard of another campaign",
    );
    let split = shards(&dir.join("c"), &file, 2, "none");
    refused(
        &["campaign", "merge", p[0], s(&split[1]), p[2], "--out", out],
        "all shards must split the campaign the same way",
    );
    // Incomplete: a file cut short, and a shard that never committed.
    let cut = parts[1].join("results.csv");
    let text = std::fs::read(&cut).unwrap();
    std::fs::write(&cut, &text[..text.len() / 2]).unwrap();
    refused(
        &["campaign", "merge", p[0], p[1], p[2], "--out", out],
        "results.csv differs from its manifest.json",
    );
    std::fs::write(&cut, &text).unwrap();
    // A symbolic link to the very same bytes, and a FIFO (which would block a reader): a shard
    // holds plain files only.
    let copy = dir.join("results-copy.csv");
    std::fs::write(&copy, &text).unwrap();
    std::fs::remove_file(&cut).unwrap();
    std::os::unix::fs::symlink(&copy, &cut).unwrap();
    refused(
        &["campaign", "merge", p[0], p[1], p[2], "--out", out],
        "results.csv is not a plain file",
    );
    std::fs::remove_file(&cut).unwrap();
    std::fs::write(&cut, &text).unwrap();
    let fifo = parts[1].join("runs");
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap();
    assert!(made.success());
    refused(
        &["campaign", "merge", p[0], p[1], p[2], "--out", out],
        "runs is not a plain file",
    );
    std::fs::remove_file(&fifo).unwrap();
    let manifest = std::fs::read(parts[2].join("manifest.json")).unwrap();
    std::fs::remove_file(parts[2].join("manifest.json")).unwrap();
    refused(
        &["campaign", "merge", p[0], p[1], p[2], "--out", out],
        "not a complete output",
    );
    std::fs::write(parts[2].join("manifest.json"), manifest).unwrap();
    // A file added after the shard was written.
    std::fs::write(parts[2].join("notes.txt"), "by hand").unwrap();
    refused(
        &["campaign", "merge", p[0], p[1], p[2], "--out", out],
        "notes.txt is not in its manifest.json",
    );
    std::fs::remove_file(parts[2].join("notes.txt")).unwrap();
    // A campaign text that is not the one shard.json names (manifest rewritten to match).
    let toml = std::fs::read_to_string(parts[1].join("campaign.toml")).unwrap();
    reseal(
        &parts[1],
        "campaign.toml",
        (toml.clone() + "# edited\n").as_bytes(),
    );
    refused(
        &["campaign", "merge", p[0], p[1], p[2], "--out", out],
        "campaign.toml is not the campaign its shard.json names",
    );
    reseal(&parts[1], "campaign.toml", toml.as_bytes());
    // A run count that is not the shard's share.
    let json = std::fs::read_to_string(parts[1].join("shard.json")).unwrap();
    let mut info: serde_json::Value = serde_json::from_str(&json).unwrap();
    let runs = info["runs"].as_u64().unwrap();
    info["runs"] = serde_json::json!(runs - 1);
    reseal(&parts[1], "shard.json", info.to_string().as_bytes());
    refused(
        &["campaign", "merge", p[0], p[1], p[2], "--out", out],
        &format!("says {} runs, but shard 2/3", runs - 1),
    );
    reseal(&parts[1], "shard.json", json.as_bytes());
    // Shards written with another --trace.
    let traced = shards(&dir.join("d"), &file, 3, "csv");
    refused(
        &["campaign", "merge", p[0], s(&traced[1]), p[2], "--out", out],
        "write every shard with the same --trace",
    );
    // A trace removed, its manifest entry too.
    let trace_dir = traced[0].join("runs");
    let first = std::fs::read_dir(&trace_dir)
        .unwrap()
        .next()
        .unwrap()
        .unwrap();
    std::fs::remove_file(first.path()).unwrap();
    let path = traced[0].join("manifest.json");
    let mut manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let gone = format!("runs/{}", first.file_name().to_string_lossy());
    manifest["files"]
        .as_array_mut()
        .unwrap()
        .retain(|f| f["path"] != gone.as_str());
    std::fs::write(&path, manifest.to_string()).unwrap();
    let t: Vec<&str> = traced.iter().map(|p| s(p)).collect();
    refused(
        &["campaign", "merge", t[0], t[1], t[2], "--out", out],
        "written with --trace csv, it holds",
    );
    // An --out inside a shard would add files to it.
    let inside = parts[0].join("sub");
    refused(
        &["campaign", "merge", p[0], p[1], p[2], "--out", s(&inside)],
        "lies inside the shard",
    );
    assert!(!inside.exists());
    // A shard.json of another format version, or naming another campaign.
    for (from, to, expected) in [
        (
            "\"pneubench_shard\": 1",
            "\"pneubench_shard\": 2",
            "format version 2",
        ),
        (
            "\"campaign\": \"sharded\"",
            "\"campaign\": \"other\"",
            "of campaign `other`",
        ),
    ] {
        assert!(json.contains(from), "{json}");
        reseal(&parts[1], "shard.json", json.replace(from, to).as_bytes());
        refused(
            &["campaign", "merge", p[0], p[1], p[2], "--out", out],
            expected,
        );
    }
    reseal(&parts[1], "shard.json", json.as_bytes());
    // The restored shards merge.
    ok(&["campaign", "merge", p[0], p[1], p[2], "--out", out]);
    std::fs::remove_dir_all(out).unwrap();
    let plain = dir.join("plain");
    ok(&["campaign", s(&file), "--trace", "none", "--out", s(&plain)]);
    refused(
        &["campaign", "merge", s(&plain), "--out", out],
        "not a shard output",
    );
    assert!(!Path::new(out).exists(), "a refused merge wrote its output");
    refused(
        &["campaign", s(&file), "--shard", "4/3", "--out", out],
        "expected K/N with 1 <= K <= N",
    );
}

#[test]
fn slurm_scripts_are_an_array_of_shards_and_a_dependent_merge() {
    let dir = scratch("shards-slurm");
    let file = dir.join("c.toml");
    std::fs::write(&file, CAMPAIGN).unwrap();
    let out = dir.join("out");
    refused(
        &[
            "campaign",
            s(&file),
            "--slurm",
            "--resume",
            "--out",
            s(&out),
        ],
        "holds no earlier submission",
    );
    let printed = ok(&[
        "campaign",
        s(&file),
        "--slurm",
        "--shards",
        "4",
        "--trace",
        "none",
        "--out",
        s(&out),
    ]);
    let work = dir.join("out.slurm");
    assert!(printed.contains("submit.sh"), "{printed}");
    let array = std::fs::read_to_string(work.join("array.sbatch")).unwrap();
    assert!(array.contains("#SBATCH --array=1,2,3,4\n"), "{array}");
    assert!(
        array.contains("--shard \"$SLURM_ARRAY_TASK_ID/4\""),
        "{array}"
    );
    let merge = std::fs::read_to_string(work.join("merge.sbatch")).unwrap();
    assert!(merge.contains(" campaign merge "), "{merge}");
    for k in 1..=4 {
        assert!(merge.contains(&format!("shard-{k}'")), "{merge}");
    }
    let submit = std::fs::read_to_string(work.join("submit.sh")).unwrap();
    assert!(submit.contains("--dependency=afterok:$job"), "{submit}");
    refused(
        &["campaign", s(&file), "--slurm", "--out", s(&out)],
        "holds an earlier submission",
    );
    // Run two of the shards as the array would: --resume lists the other two as failed
    // and writes an array of those alone.
    for k in [1, 3] {
        ok(&[
            "campaign",
            s(&file),
            "--shard",
            &format!("{k}/4"),
            "--trace",
            "none",
            "--out",
            s(&work.join(format!("shard-{k}"))),
        ]);
    }
    let report = ok(&[
        "campaign",
        s(&file),
        "--slurm",
        "--resume",
        "--trace",
        "none",
        "--out",
        s(&out),
    ]);
    assert!(report.contains("shard 1/4: complete"), "{report}");
    assert!(report.contains("shard 2/4: failed"), "{report}");
    assert!(report.contains("shard 3/4: complete"), "{report}");
    let array = std::fs::read_to_string(work.join("array.sbatch")).unwrap();
    assert!(array.contains("#SBATCH --array=2,4\n"), "{array}");
    std::fs::write(&file, CAMPAIGN.replace("seed = 3", "seed = 5")).unwrap();
    refused(
        &[
            "campaign",
            s(&file),
            "--slurm",
            "--resume",
            "--out",
            s(&out),
        ],
        "the campaign changed since it was submitted",
    );
}
