//! Campaign sizes: the run count is checked for overflow and against the limit before any run
//! is built, and expansion is linear in the runs (measured by run count, not by time).

use pneubench_lab::Campaign;
use pneubench_lab::campaign::MAX_RUNS;

/// A matrix of `a` x `b` runs on a short, cheap case.
fn matrix(a: usize, b: usize) -> String {
    let list = |n: usize, scale: f64| {
        (0..n)
            .map(|i| format!("{}", 1.0 + i as f64 * scale))
            .collect::<Vec<_>>()
            .join(", ")
    };
    format!(
        "name = \"big\"\n[[cases]]\nname = \"c\"\nconfig = {{ run = {{ duration_s = 0.01 }} }}\n\
         [cases.matrix]\n\"trajectory.target_mm\" = [{}]\n\"plant.added_mass_kg\" = [{}]\n",
        list(a, 0.1),
        list(b, 0.0005)
    )
}

#[test]
fn a_million_runs_are_refused_with_the_limit() {
    let message = Campaign::from_toml_str(&matrix(1000, 1000), "big.toml")
        .unwrap_err()
        .to_string();
    assert!(
        message.contains("big.toml") && message.contains(&format!("more than {MAX_RUNS} runs")),
        "{message}"
    );
    // Over several cases together (60 000 + 41 000).
    let over = matrix(1000, 60)
        + &matrix(1000, 41)
            .replace("name = \"big\"\n", "")
            .replace("name = \"c\"", "name = \"d\"");
    let message = Campaign::from_toml_str(&over, "over.toml")
        .unwrap_err()
        .to_string();
    assert!(message.contains("the cases together"), "{message}");
}

#[test]
fn a_matrix_whose_size_overflows_is_refused() {
    let mut text = String::from("name = \"huge\"\n[[cases]]\nname = \"c\"\n[cases.matrix]\n");
    for axis in 0..20 {
        let values: Vec<String> = (0..10).map(|v| v.to_string()).collect();
        text.push_str(&format!("\"x.k{axis}\" = [{}]\n", values.join(", ")));
    }
    let message = Campaign::from_toml_str(&text, "huge.toml")
        .unwrap_err()
        .to_string();
    assert!(
        message.contains(&format!("more than {MAX_RUNS} runs")),
        "{message}"
    );
}

#[test]
fn a_hundred_thousand_runs_are_expanded() {
    let campaign = Campaign::from_toml_str(&matrix(100, 1000), "big.toml").unwrap();
    assert_eq!(campaign.runs.len(), 100_000);
    assert_eq!(campaign.runs[0].id, "c__1_1");
    let last = &campaign.runs[99_999];
    assert_eq!(last.config.trajectory.target_mm, 1.0 + 99.0 * 0.1);
    assert_eq!(last.config.plant.added_mass_kg, 1.0 + 999.0 * 0.0005);
    let ids: std::collections::HashSet<&str> =
        campaign.runs.iter().map(|r| r.id.as_str()).collect();
    assert_eq!(ids.len(), 100_000);
}

#[test]
fn huge_campaign_files_are_refused_after_the_limit() {
    let limit = pneubench_lab::campaign::MAX_CAMPAIGN_BYTES;
    let dir =
        std::env::temp_dir().join(format!("pneubench-campaign-limits-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("newlines.toml");
    std::fs::write(&path, vec![b'\n'; limit as usize + 1]).unwrap();
    let mut paths = vec![path.display().to_string()];
    if std::path::Path::new("/dev/zero").exists() {
        paths.push("/dev/zero".into());
    }
    for path in paths {
        let message = Campaign::load(&path).unwrap_err().to_string();
        assert!(
            message.contains(&path) && message.contains("larger than the limit"),
            "{message}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}
