//! Any bytes as a campaign file (`pneubench campaign FILE`): parsing, matrix expansion (with
//! its run limit) and the validation of every run's config never panic, never allocate past
//! the limit and end in bounded time.
#![no_main]

use libfuzzer_sys::fuzz_target;
use pneubench_lab::Campaign;
use pneubench_lab::campaign::{MAX_CAMPAIGN_BYTES, MAX_RUNS};

fuzz_target!(|data: &[u8]| {
    // The CLI reads at most MAX_CAMPAIGN_BYTES and needs UTF-8.
    if data.len() as u64 > MAX_CAMPAIGN_BYTES {
        return;
    }
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(campaign) = Campaign::from_toml_str(text, "<fuzz>") {
        assert!(!campaign.runs.is_empty() && campaign.runs.len() <= MAX_RUNS);
    }
});
