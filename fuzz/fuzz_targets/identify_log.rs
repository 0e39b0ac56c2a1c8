//! Any bytes as an identification log set (`pneubench identify fit DIR`): an
//! `experiments.toml`, then the CSV of each log it lists, the parts separated by a line
//! `%%`. Reading and the fits never panic; a fit either fails with an error or gives finite
//! estimates.
#![no_main]

use libfuzzer_sys::fuzz_target;
use pneubench_lab::identify::{fit, log_from_reader, manifest_from_str};

/// Largest input, bytes (keeps the fits of one input short).
const MAX_BYTES: usize = 256 << 10;

fuzz_target!(|data: &[u8]| {
    if data.len() > MAX_BYTES {
        return;
    }
    let mut parts = data.split_inner(b"\n%%\n");
    let Some(manifest) = parts.next() else {
        return;
    };
    let Ok(text) = std::str::from_utf8(manifest) else {
        return;
    };
    let Ok(manifest) = manifest_from_str(text, "experiments.toml") else {
        return;
    };
    let mut logs = Vec::new();
    for spec in &manifest.logs {
        let Some(csv) = parts.next() else {
            return;
        };
        match log_from_reader(spec, csv, &spec.file) {
            Ok(log) => logs.push(log),
            Err(_) => return,
        }
    }
    if let Ok(e) = fit(&manifest, &logs) {
        let values = [
            e.valve_gain.value,
            e.valve_time_constant_s.value,
            e.valve_dead_time_s.value,
            e.viscous_friction_ns_per_m.value,
            e.viscous_friction_backward_ns_per_m.value,
            e.coulomb_friction_n.value,
            e.coulomb_friction_backward_n.value,
            e.static_friction_n.value,
            e.static_friction_backward_n.value,
        ];
        assert!(
            values.iter().all(|v| v.is_finite()),
            "a fit that succeeds gives finite estimates: {values:?}"
        );
    }
});

/// Splitting a byte slice on a separator of several bytes.
trait SplitInner {
    fn split_inner<'a>(&'a self, sep: &'a [u8]) -> Parts<'a>;
}

impl SplitInner for [u8] {
    fn split_inner<'a>(&'a self, sep: &'a [u8]) -> Parts<'a> {
        Parts {
            rest: Some(self),
            sep,
        }
    }
}

struct Parts<'a> {
    rest: Option<&'a [u8]>,
    sep: &'a [u8],
}

impl<'a> Iterator for Parts<'a> {
    type Item = &'a [u8];
    fn next(&mut self) -> Option<&'a [u8]> {
        let rest = self.rest?;
        match rest.windows(self.sep.len()).position(|w| w == self.sep) {
            Some(i) => {
                self.rest = Some(&rest[i + self.sep.len()..]);
                Some(&rest[..i])
            }
            None => {
                self.rest = None;
                Some(rest)
            }
        }
    }
}
