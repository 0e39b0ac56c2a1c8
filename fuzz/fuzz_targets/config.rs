//! Any bytes as an experiment config (`pneubench simulate CONFIG`): parsing, every key's
//! validation and the resolution into a simulated experiment never panic, and a config that
//! validates builds an experiment whose own config written back parses again.
#![no_main]

use libfuzzer_sys::fuzz_target;
use pneubench_experiment::config::{Config, MAX_CONFIG_BYTES};
use pneubench_sim::Experiment;

fuzz_target!(|data: &[u8]| {
    // The CLI reads at most MAX_CONFIG_BYTES and needs UTF-8 (config::read_bounded).
    if data.len() as u64 > MAX_CONFIG_BYTES {
        return;
    }
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(config) = Config::from_toml_str(text, "<fuzz>") else {
        return;
    };
    if Experiment::from_config(&config, "<fuzz>").is_ok() {
        let again = Config::from_toml_str(&config.to_toml_string(), "<fuzz again>")
            .expect("a valid config written back parses");
        Experiment::from_config(&again, "<fuzz again>").expect("and validates again");
    }
});
