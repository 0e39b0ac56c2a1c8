//! The examples and the README's quick start stay true: every file of `examples/` has a header
//! that names the command to run it and is in `examples/README.md`'s index; every example
//! config parses and runs, every example campaign loads and (when small) runs; the commands of
//! every header run as written; the board example runs over TCP as its header says; every
//! file the README's shell blocks name exists (or is one the commands before it write); and
//! the quick start runs, as written, from a directory holding only `examples/` and the binary.

mod common;
use common::scratch;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

/// The repository's root.
fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .unwrap()
}

/// The example files (`examples/*.toml`), sorted.
fn examples() -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(root().join("examples"))
        .unwrap()
        .map(|entry| entry.unwrap().path())
        .filter(|path| path.extension().is_some_and(|ext| ext == "toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 10, "examples/ lost files: {files:?}");
    files
}

fn name(path: &Path) -> String {
    path.file_name().unwrap().to_str().unwrap().to_string()
}

/// A campaign file has a top-level `cases` list; anything else is an experiment config.
fn is_campaign(text: &str) -> bool {
    let table: toml::Table = toml::from_str(text).unwrap();
    table.contains_key("cases")
}

/// A stage campaign (`pneubench stage`) has `[stage]` and `[[cases]]`.
fn is_stage_campaign(text: &str) -> bool {
    let table: toml::Table = toml::from_str(text).unwrap();
    table.contains_key("stage") && table.contains_key("cases")
}

/// A stage config (`pneubench igtl`) has `[igtl]` or `[[axes]]`.
fn is_stage(text: &str) -> bool {
    let table: toml::Table = toml::from_str(text).unwrap();
    table.contains_key("igtl") || table.contains_key("axes")
}

/// A stage config runs: `pneubench igtl --listen 127.0.0.1:0 FILE` listens, and a peer that
/// connects gets the stage's state STATUS.
fn stage_runs(path: &Path) {
    use std::io::{BufRead, Read};
    let mut child = Command::new(env!("CARGO_BIN_EXE_pneubench"))
        .args(["igtl", "--listen", "127.0.0.1:0", path.to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut first = String::new();
    std::io::BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    let address = first
        .trim()
        .strip_prefix("listening on tcp://")
        .map(str::to_string);
    let mut got = Vec::new();
    if let Some(address) = &address {
        let mut peer = std::net::TcpStream::connect(address).unwrap();
        peer.set_read_timeout(Some(std::time::Duration::from_secs(5)))
            .unwrap();
        let mut buf = [0u8; 4096];
        while !got.windows(10).any(|w| w == b"StageState") {
            match peer.read(&mut buf) {
                Ok(0) | Err(_) => break,
                Ok(n) => got.extend_from_slice(&buf[..n]),
            }
        }
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(address.is_some(), "{}: printed {first:?}", path.display());
    assert!(
        got.windows(10).any(|w| w == b"StageState"),
        "{}: no state STATUS",
        path.display()
    );
}

/// A directory that looks like the repository's root to the commands: `examples/` linked in.
fn sandbox(label: &str) -> PathBuf {
    let dir = scratch(&format!("examples-{label}"));
    std::os::unix::fs::symlink(root().join("examples"), dir.join("examples")).unwrap();
    dir
}

/// The commands of a header comment: its lines `#   target/release/pneubench ...`, without
/// a trailing `# comment`.
fn header_commands(text: &str) -> Vec<String> {
    text.lines()
        .take_while(|line| line.starts_with('#'))
        .filter_map(|line| {
            let line = line.trim_start_matches('#').trim();
            let command = line.strip_prefix("target/release/pneubench ")?;
            let command = command.split(" #").next().unwrap().trim();
            Some(command.to_string())
        })
        .collect()
}

/// Runs `pneubench` with one command line of a header (words split at spaces, single quotes
/// removed, `> FILE` sending stdout to FILE) in `dir`.
fn run_line(dir: &Path, line: &str) -> Output {
    let (line, redirect) = match line.split_once(" > ") {
        Some((command, file)) => (command, Some(file.trim())),
        None => (line, None),
    };
    let words: Vec<String> = line
        .split_whitespace()
        .map(|word| word.trim_matches('\'').to_string())
        .collect();
    let output = Command::new(env!("CARGO_BIN_EXE_pneubench"))
        .args(&words)
        .current_dir(dir)
        .output()
        .expect("pneubench runs");
    if let (Some(file), true) = (redirect, output.status.success()) {
        std::fs::write(dir.join(file), &output.stdout).unwrap();
    }
    output
}

fn check(output: &Output, what: &str) -> String {
    assert!(
        output.status.success(),
        "{what}: {}{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8_lossy(&output.stdout).into_owned()
}

#[test]
fn every_example_has_a_header_that_runs_it_and_is_in_the_index() {
    let index = std::fs::read_to_string(root().join("examples/README.md")).unwrap();
    for path in examples() {
        let file = name(&path);
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.starts_with('#'), "{file}: no header comment");
        let header: String = text.lines().take_while(|l| l.starts_with('#')).collect();
        assert!(
            header.contains("Look at"),
            "{file}: the header says not what to look at"
        );
        let own = format!("examples/{file}");
        assert!(
            header_commands(&text).iter().any(|c| c.contains(&own)),
            "{file}: no `target/release/pneubench ... {own}` command in the header"
        );
        assert!(
            index.contains(&format!("`{file}`")),
            "{file} is not in examples/README.md"
        );
    }
}

#[test]
fn every_example_parses_and_runs() {
    let out = scratch("examples-each");
    for path in examples() {
        let file = name(&path);
        let text = std::fs::read_to_string(&path).unwrap();
        let target = out.join(file.trim_end_matches(".toml"));
        let target = target.to_str().unwrap();
        let path = path.to_str().unwrap();
        if is_stage_campaign(&text) {
            let output = run_line(&out, &format!("stage {path} --out {target}"));
            check(&output, &file);
            let results = std::fs::read_to_string(Path::new(target).join("results.csv")).unwrap();
            assert!(results.lines().count() > 1, "{file}: {results}");
        } else if is_stage(&text) {
            pneubench_bridge::BridgeConfig::from_path(Path::new(path))
                .unwrap_or_else(|e| panic!("{file} does not load: {e}"));
            stage_runs(Path::new(path));
        } else if is_campaign(&text) {
            let campaign = pneubench_lab::Campaign::load(path)
                .unwrap_or_else(|e| panic!("{file} does not load: {e}"));
            assert!(!campaign.runs.is_empty(), "{file}: no runs");
            if campaign.runs.len() > 100 {
                continue;
            }
            let output = run_line(
                &out,
                &format!("campaign {path} --out {target} --trace none"),
            );
            check(&output, &file);
            let results = std::fs::read_to_string(Path::new(target).join("results.csv")).unwrap();
            assert_eq!(results.lines().count(), campaign.runs.len() + 1, "{file}");
        } else {
            let output = run_line(
                &out,
                &format!("simulate {path} --out {target} --trace none --format json"),
            );
            let metrics: serde_json::Value = serde_json::from_str(&check(&output, &file))
                .unwrap_or_else(|e| panic!("{file}: --format json printed no JSON: {e}"));
            assert!(metrics.get("time_to_band_s").is_some(), "{file}: {metrics}");
        }
    }
}

/// Commands left to other tests: those that need a board running (the board test below runs
/// the TCP ones), servers that run until stopped (`igtl`: a stage example is started and
/// answered above, and driven by pyigtl in tests/igtl.rs), and the whole thesis campaign (3 s
/// and 120 MB of traces; pneubench-lab's tests run it).
fn runs_alone(command: &str) -> bool {
    !(command.starts_with("board ")
        || command.starts_with("host ")
        || command.starts_with("igtl ")
        || command.starts_with("campaign thesis --out"))
}

#[test]
fn the_commands_of_every_header_run_as_written() {
    let dir = sandbox("headers");
    let mut pending: Vec<(String, String)> = Vec::new();
    for path in examples() {
        let text = std::fs::read_to_string(&path).unwrap();
        for command in header_commands(&text).into_iter().filter(|c| runs_alone(c)) {
            pending.push((name(&path), command));
        }
    }
    assert!(pending.len() >= 15, "{pending:?}");
    // A header may use what another's commands write (examples/step.toml layers over the rig
    // and gains of examples/identify_rig.toml): what fails is tried again once the rest ran.
    let mut failed = Vec::new();
    for (file, command) in &pending {
        if !run_line(&dir, command).status.success() {
            failed.push((file, command));
        }
    }
    for (file, command) in failed {
        check(&run_line(&dir, command), &format!("{file}: {command}"));
    }
    // What the headers say to look at.
    let metrics = |run: &str| -> serde_json::Value {
        let text = std::fs::read_to_string(dir.join("out").join(run).join("metrics.json"));
        serde_json::from_str(&text.unwrap()).unwrap()
    };
    assert_eq!(metrics("fault")["fault"], "supply_loss");
    let thesis = metrics("thesis_step")["time_to_band_s"].as_f64().unwrap();
    assert!((thesis - 0.37).abs() < 0.02, "thesis 0.37 s, ours {thesis}");
    let model = |run: &str| {
        std::fs::read_to_string(dir.join("out").join(run).join("config.toml"))
            .unwrap()
            .lines()
            .find(|line| line.starts_with("model_mass_kg"))
            .unwrap()
            .to_string()
    };
    assert!(
        model("payload_known").contains("0.768"),
        "{}",
        model("payload_known")
    );
    assert!(
        model("payload_unknown").contains("0.268"),
        "{}",
        model("payload_unknown")
    );
    let tuned = std::fs::read_to_string(dir.join("out/gains.toml")).unwrap();
    assert!(
        tuned.contains("[controller]") && tuned.contains("lambda"),
        "{tuned}"
    );
}

#[test]
fn the_board_example_runs_over_tcp_as_its_header_says() {
    let dir = sandbox("board");
    let text = std::fs::read_to_string(root().join("examples/board_step.toml")).unwrap();
    let commands = header_commands(&text);
    let board = commands
        .iter()
        .find(|c| c.starts_with("board --listen 127.0.0.1:0"))
        .expect("the header starts a board on a free port");
    let mut child = Command::new(env!("CARGO_BIN_EXE_pneubench"))
        .args(board.split_whitespace())
        .current_dir(&dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut first = String::new();
    std::io::BufRead::read_line(
        &mut std::io::BufReader::new(child.stdout.take().unwrap()),
        &mut first,
    )
    .unwrap();
    let address = first.trim().strip_prefix("listening on tcp://").unwrap();
    let port = address.rsplit(':').next().unwrap().to_string();
    let tcp: Vec<&String> = commands
        .iter()
        .filter(|c| c.starts_with("host --connect tcp://"))
        .collect();
    assert!(tcp.len() >= 2, "{commands:?}");
    let mut outputs = Vec::new();
    for command in tcp {
        outputs.push(run_line(&dir, &command.replace("PORT", &port)));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    for output in &outputs {
        check(output, "board_step.toml over TCP");
    }
    let run = String::from_utf8_lossy(&outputs[0].stdout);
    assert!(run.contains("(0 lost"), "{run}");
    assert!(dir.join("out/board/trace.csv").exists());
}

/// The words of a README shell line that are files (end in `.toml`, `.csv`, `.json`, `.html`),
/// comments left out.
fn named_files(line: &str) -> Vec<String> {
    let line = line.split('#').next().unwrap();
    line.split(|c: char| c.is_whitespace() || "[]()'\"`=>".contains(c))
        .filter(|word| {
            [".toml", ".csv", ".json", ".html"]
                .iter()
                .any(|ext| word.ends_with(ext))
        })
        .map(str::to_string)
        .collect()
}

/// The README's shell blocks, each a list of lines.
fn shell_blocks(readme: &str) -> Vec<Vec<String>> {
    let mut blocks = Vec::new();
    let mut current: Option<Vec<String>> = None;
    for line in readme.lines() {
        match (&mut current, line.trim_start()) {
            (None, "```sh") => current = Some(Vec::new()),
            (Some(_), fence) if fence.starts_with("```") => blocks.push(current.take().unwrap()),
            (Some(block), _) => block.push(line.to_string()),
            (None, _) => {}
        }
    }
    blocks
}

#[test]
fn every_file_the_readme_commands_name_exists() {
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    let mut named = 0;
    for block in shell_blocks(&readme) {
        for line in block {
            for file in named_files(&line) {
                named += 1;
                // `out/...` is what the commands before write; upper-case names (CONFIG.toml,
                // FILE.toml) are placeholders.
                let stem = file.rsplit('/').next().unwrap().split('.').next().unwrap();
                let placeholder = stem.chars().all(|c| c.is_ascii_uppercase() || c == '_');
                assert!(
                    file.starts_with("out/") || placeholder || root().join(&file).exists(),
                    "README names {file}, which is not in the repository: {line}"
                );
            }
        }
    }
    assert!(named >= 10, "{named}");
}

/// The README's quick start: the first shell block after `## Quick start`.
fn quick_start() -> String {
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    let (_, section) = readme
        .split_once("\n## Quick start\n")
        .expect("README.md has a Quick start section");
    let block = shell_blocks(section).into_iter().next().unwrap();
    block.join("\n")
}

#[test]
fn the_quick_start_names_only_files_that_exist_and_runs_as_written() {
    let script = quick_start();
    let mut named = Vec::new();
    for line in script.lines() {
        for file in named_files(line) {
            if !file.starts_with("out/") {
                assert!(root().join(&file).exists(), "the quick start names {file}");
                named.push(file);
            }
        }
    }
    assert!(named.len() >= 6, "{named:?}");
    assert!(script.contains("target/release/pneubench"));
    // Run it in a directory with only examples/ and target/release/pneubench, on a free port
    // instead of 1965 (so that a board elsewhere on this machine cannot interfere); the trap
    // stops the background board if a line fails.
    let dir = sandbox("quick-start");
    std::fs::create_dir_all(dir.join("target/release")).unwrap();
    std::os::unix::fs::symlink(
        env!("CARGO_BIN_EXE_pneubench"),
        dir.join("target/release/pneubench"),
    )
    .unwrap();
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let script = format!(
        "set -e\ntrap 'kill $(jobs -p) 2>/dev/null || true' EXIT\n{}\n",
        script.replace("127.0.0.1:1965", &format!("127.0.0.1:{port}"))
    );
    std::fs::write(dir.join("quick_start.sh"), script).unwrap();
    let log = std::fs::File::create(dir.join("quick_start.log")).unwrap();
    let status = Command::new("bash")
        .arg("quick_start.sh")
        .current_dir(&dir)
        .stdout(log.try_clone().unwrap())
        .stderr(log)
        .status()
        .unwrap();
    let log = std::fs::read_to_string(dir.join("quick_start.log")).unwrap();
    assert!(status.success(), "the quick start failed:\n{log}");
    for file in [
        "out/step/trace.csv",
        "out/step/config.toml",
        "out/thesis_step/metrics.json",
        "out/payload_unknown/metrics.json",
        "out/dead_time/report.html",
        "out/board/trace.csv",
        "out/my_thesis.toml",
    ] {
        assert!(
            dir.join(file).exists(),
            "the quick start wrote no {file}:\n{log}"
        );
    }
    assert!(log.contains("FAULT supply_loss at"), "{log}");
    assert!(log.contains("(0 lost"), "{log}");
    let dumped = std::fs::read_to_string(dir.join("out/my_thesis.toml")).unwrap();
    assert_eq!(dumped, pneubench_lab::campaign::builtin("thesis").unwrap());
}

#[test]
fn campaign_dump_without_a_file_writes_name_toml() {
    let dir = scratch("examples-dump");
    let output = run_line(&dir, "campaign faults --dump");
    check(&output, "campaign faults --dump");
    let text = std::fs::read_to_string(dir.join("faults.toml")).unwrap();
    assert_eq!(text, pneubench_lab::campaign::builtin("faults").unwrap());
    // A second time it refuses, and says why.
    let output = run_line(&dir, "campaign faults --dump");
    assert!(!output.status.success());
    assert!(String::from_utf8_lossy(&output.stderr).contains("not overwritten"));
}

#[test]
fn the_help_names_the_builtin_campaigns_and_what_each_json_holds() {
    let help = |args: &str| check(&run_line(&root(), args), args);
    let campaign = help("campaign --help");
    for name in ["thesis", "faults", "tune_chapter_5"] {
        assert!(campaign.contains(&format!("`{name}`")), "{campaign}");
    }
    let tune = help("tune --help");
    assert!(tune.contains("faulted_candidates"), "{tune}");
    let fit = help("identify fit --help");
    assert!(fit.contains("ci95_low"), "{fit}");
    for text in [&tune, &fit] {
        assert!(!text.contains("metrics object"), "{text}");
    }
}
