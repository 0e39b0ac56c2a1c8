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
# Every doc comment renders and every doc link resolves (TOML section names are `[code]`).
RUSTDOCFLAGS="-D warnings" cargo doc --release --no-deps --workspace
# Layering: the host, which drives a real board, links neither the plant model nor the
# simulator (its normal dependencies: core, protocol, link, experiment).
host_tree=$(cargo tree -p pneubench-host -e normal --prefix none)
if grep -E '^pneubench-(sim|plant) ' <<<"$host_tree"; then
  echo "pneubench-host depends on the simulator or the plant model (see its crate docs)" >&2
  exit 1
fi
# pneubench-core must build with no std and no alloc (see ci/nostd-check).
cargo build --release --manifest-path ci/nostd-check/Cargo.toml
# The Python package (pip install ., pytest in a fresh venv; see scripts/python-test.sh).
scripts/python-test.sh
echo "all checks passed"
