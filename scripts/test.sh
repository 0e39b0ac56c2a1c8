#!/usr/bin/env bash
# The test command of the README: formatting, lints, every test, and the no_std build of the
# core. Runs from any directory.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo fmt --all -- --check
cargo clippy --workspace --all-targets --release -- -D warnings
# The servo board's firmware for its microcontroller (own workspace and target, see
# docs/FIRMWARE.md); built before the tests, which run it in QEMU (tests/pil.rs).
(cd firmware/mcu && cargo fmt -- --check && cargo clippy --release -- -D warnings && cargo build --release)
cargo test --workspace --release
# pneubench-core must build with no std and no alloc (see ci/nostd-check).
cargo build --release --manifest-path ci/nostd-check/Cargo.toml
# The Python package (pip install ., pytest in a fresh venv; see scripts/python-test.sh).
scripts/python-test.sh
echo "all checks passed"
