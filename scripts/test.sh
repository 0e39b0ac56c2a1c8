#!/usr/bin/env bash
# The test command of the README: formatting, lints, every test, and the no_std build of the
# core. Runs from any directory.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo fmt --all -- --check
cargo clippy --workspace --all-targets --release -- -D warnings
cargo test --workspace --release
# pneubench-core must build with no std and no alloc (see ci/nostd-check).
cargo build --release --manifest-path ci/nostd-check/Cargo.toml
echo "all checks passed"
