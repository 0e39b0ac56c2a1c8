"""Shared fixtures: the built CLI (`target/release/pneubench`, or $PNEUBENCH_CLI) and a runner
for it."""

import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def cli():
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    path = pathlib.Path(os.environ.get("PNEUBENCH_CLI", target / "release" / "pneubench"))
    if not path.exists():
        pytest.fail(f"the pneubench CLI is not built at {path} (cargo build --release -p pneubench-cli)")

    def run(*args, check=True):
        result = subprocess.run([str(path), *map(str, args)], capture_output=True, text=True, timeout=600)
        if check and result.returncode != 0:
            raise AssertionError(f"pneubench {' '.join(map(str, args))} failed: {result.stderr}")
        return result

    return run
