#!/usr/bin/env bash
# The Python package's tests: a fresh venv under target/, the pinned build and test tools from
# PyPI, `pip install .` (maturin builds the wheel into the workspace's target dir, so it shares
# the compiled crates), then pytest against the built CLI. Runs from any directory.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$root/target}"
venv="$CARGO_TARGET_DIR/python-venv"
rm -rf "$venv"
python3 -m venv "$venv"
export PATH="$venv/bin:$PATH"
python -m pip install -q --disable-pip-version-check maturin==1.16.0 numpy==2.4.6 pytest==9.2.0
# No build isolation: the venv's pinned maturin builds it (no second download).
python -m pip install -q --disable-pip-version-check --no-build-isolation "$root"
cargo build --release -q -p pneubench-cli
# From outside the source tree, so the installed package is the one imported.
cd "$CARGO_TARGET_DIR"
python -m pytest -q -p no:cacheprovider "$root/python/tests"
