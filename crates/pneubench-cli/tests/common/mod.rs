//! Helpers shared by the CLI's end-to-end tests.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::{Command, Output};

/// Runs `pneubench` with `args` and waits for it.
pub fn pneubench(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pneubench"))
        .args(args)
        .output()
        .expect("pneubench runs")
}

/// A fresh, empty directory for one test.
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pneubench-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}
