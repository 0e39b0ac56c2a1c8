//! The streaming run loop writes the same bytes as the in-memory path, whatever the number of
//! workers (and so whatever order the runs finish in), and keeps traces only where asked.

use pneubench_lab::Campaign;
use pneubench_lab::RunResult;
use pneubench_lab::campaign::ResultsKind;
use pneubench_lab::report::{Kept, ReportInfo, render, render_kept, selection};
use pneubench_lab::results::{ResultsWriter, comparisons_with, to_json};
use pneubench_lab::runner::{RunOptions, TraceOutput};
use std::sync::atomic::AtomicBool;

fn scratch(name: &str) -> std::path::PathBuf {
    let dir =
        std::env::temp_dir().join(format!("pneubench-streaming-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("runs")).unwrap();
    dir
}

fn streamed(campaign: &Campaign, threads: usize, dir: &std::path::Path) -> Kept {
    let chosen = selection(campaign);
    let mut kept = Kept::new(campaign);
    let mut writer = ResultsWriter::create(dir, campaign).unwrap();
    let cancel = AtomicBool::new(false);
    let keep = |i: usize| chosen.traces.contains(&i);
    let runs_dir = dir.join("runs");
    let options = RunOptions {
        traces: Some((&runs_dir, TraceOutput::Csv)),
        keep_trace: &keep,
        cancel: &cancel,
        threads,
        progress: &|| {},
    };
    let mut order = Vec::new();
    campaign
        .run_streaming(&options, |f| {
            order.push(f.index);
            writer.push(&f.spec, &f.outcome.metrics, f.fault.as_ref())?;
            kept.observe(&f.spec, &f.outcome.metrics);
            if !chosen.traces.contains(&f.index) {
                assert!(
                    f.outcome.trace.rows.is_empty(),
                    "run {} kept its trace",
                    f.index
                );
            }
            if let Some(fault) = f.fault {
                kept.faults.push(fault);
            }
            if chosen.metrics.contains(&f.index) {
                kept.runs.insert(
                    f.index,
                    RunResult {
                        spec: f.spec.into_owned(),
                        outcome: f.outcome,
                    },
                );
            }
            Ok(())
        })
        .unwrap();
    assert_eq!(order, (0..campaign.runs.len()).collect::<Vec<_>>());
    writer
        .finish(&comparisons_with(campaign, &|i| kept.metrics(i)))
        .unwrap();
    kept
}

#[test]
fn streamed_results_match_the_in_memory_results_byte_for_byte() {
    let info = ReportInfo {
        command: "x".into(),
        date: "d".into(),
    };
    for name in ["thesis", "faults"] {
        let campaign = Campaign::load(name).unwrap();
        let results = campaign.run(None, &|| {}).unwrap();
        let csv = match campaign.results {
            ResultsKind::Faults => pneubench_lab::faults::to_csv(&results).unwrap(),
            ResultsKind::Metrics => pneubench_lab::results::to_csv(&results).unwrap(),
        };
        let json = to_json(&campaign, &results).unwrap();
        let html = render(&campaign, &results, &info);
        for threads in [3, 8] {
            let dir = scratch(&format!("{name}-{threads}"));
            let kept = streamed(&campaign, threads, &dir);
            assert_eq!(
                std::fs::read(dir.join("results.csv")).unwrap(),
                csv,
                "{name}, {threads} threads"
            );
            assert_eq!(
                std::fs::read_to_string(dir.join("results.json")).unwrap(),
                json,
                "{name}"
            );
            assert_eq!(render_kept(&campaign, &kept, &info), html, "{name}");
            let first = &results[0];
            assert_eq!(
                std::fs::read(dir.join("runs").join(format!("{}.csv", first.spec.id))).unwrap(),
                first.outcome.trace.to_csv_bytes()
            );
            let _ = std::fs::remove_dir_all(&dir);
        }
    }
}

#[test]
fn an_empty_comparison_list_and_a_cancelled_run_are_handled() {
    let text = "name = \"small\"\n[[cases]]\nname = \"a\"\nconfig = { run = { duration_s = 0.2 } }\n\
                [cases.matrix]\n\"controller.scheme\" = [\"smc1\", \"smc2\"]\n";
    let campaign = Campaign::from_toml_str(text, "<small>").unwrap();
    let results = campaign.run(None, &|| {}).unwrap();
    let dir = scratch("small");
    streamed(&campaign, 2, &dir);
    assert_eq!(
        std::fs::read_to_string(dir.join("results.json")).unwrap(),
        to_json(&campaign, &results).unwrap()
    );
    let cancel = AtomicBool::new(true);
    let options = RunOptions {
        traces: None,
        keep_trace: &|_| false,
        cancel: &cancel,
        threads: 2,
        progress: &|| {},
    };
    let error = campaign.run_streaming(&options, |_| Ok(())).unwrap_err();
    assert!(
        error.to_string().contains("interrupted after 0 of 2 runs"),
        "{error}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn swept_keys_are_columns_and_flags_are_numbers() {
    let text = "name = \"sweep\"\n[[cases]]\nname = \"a\"\nconfig = { run = { duration_s = 0.2 } }\n\
                [cases.matrix]\n\"controller.k\" = [50.0, 108.0]\n\"controller.scheme\" = [\"smc1\"]\n\
                [[cases]]\nname = \"b\"\nconfig = { run = { duration_s = 0.2 } }\n\
                [cases.matrix]\n\"lock.present\" = [true, false]\n";
    let campaign = Campaign::from_toml_str(text, "<sweep>").unwrap();
    let results = campaign.run(None, &|| {}).unwrap();
    let bytes = pneubench_lab::results::to_csv(&results).unwrap();
    let mut reader = csv::Reader::from_reader(bytes.as_slice());
    let header: Vec<String> = reader.headers().unwrap().iter().map(String::from).collect();
    let tail: Vec<&str> = header
        .iter()
        .rev()
        .take(4)
        .rev()
        .map(String::as_str)
        .collect();
    assert_eq!(
        tail,
        ["fault", "fault_time_s", "controller.k", "lock.present"]
    );
    let rows: Vec<csv::StringRecord> = reader.records().map(Result::unwrap).collect();
    let column = |name: &str| header.iter().position(|h| h == name).unwrap();
    let cells: Vec<(&str, &str)> = rows
        .iter()
        .map(|r| (&r[column("controller.k")], &r[column("lock.present")]))
        .collect();
    assert_eq!(cells, [("50", ""), ("108", ""), ("", "1"), ("", "0")]);
    assert!(rows.iter().all(|r| &r[column("fault")] == "none"));
}
