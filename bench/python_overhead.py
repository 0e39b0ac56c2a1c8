"""What the Python layer costs (run it in a venv with pneubench installed; bench/python.sh
does that):

1. One `simulate` call against the run itself (`Run.run_time_s`, the simulation's own time
   measured inside Rust): the overhead is the config conversion, validation, the trace as
   numpy arrays and the metrics dict. Reported as medians over many calls, for a dict, a TOML
   string and a path.
2. `simulate_many` of N realistic runs (the chapter 5 rig, scheme 3, 2 s steps at 1 kHz, the
   friction varied run by run) against `pneubench campaign` of the same runs (a campaign file
   with the same configs as a matrix), both on all cores, measured one after the other in this
   process. The CLI campaign also writes every trace to runs/*.csv and a report: it is timed
   as a user runs it, and its own printed run time is shown too.

    python bench/python_overhead.py [--runs 10000] [--cli target/release/pneubench]
"""

import argparse
import csv
import os
import pathlib
import statistics
import subprocess
import tempfile
import time

import numpy as np

import pneubench

ROOT = pathlib.Path(__file__).resolve().parents[1]
parser = argparse.ArgumentParser()
parser.add_argument("--runs", type=int, default=10000)
parser.add_argument("--calls", type=int, default=300)
parser.add_argument("--cli", type=pathlib.Path, default=ROOT / "target" / "release" / "pneubench")
args = parser.parse_args()

STEP_TOML = '[plant]\nrig = "thesis_chapter_5"\n[controller]\nscheme = "smc3"\n[run]\nduration_s = 2.0\n'
STEP = {"plant": {"rig": "thesis_chapter_5"}, "controller": {"scheme": "smc3"}, "run": {"duration_s": 2.0}}


def overhead(config, label):
    for _ in range(20):
        pneubench.simulate(config)
    totals, runs = [], []
    for _ in range(args.calls):
        started = time.perf_counter()
        run = pneubench.simulate(config)
        totals.append(time.perf_counter() - started)
        runs.append(run.run_time_s)
    total, inner = statistics.median(totals), statistics.median(runs)
    print(f"simulate({label}): call {total * 1e3:.3f} ms, run itself {inner * 1e3:.3f} ms, "
          f"overhead {(total - inner) * 1e6:.1f} us (medians of {args.calls})")


with tempfile.TemporaryDirectory() as tmp:
    tmp = pathlib.Path(tmp)
    path = tmp / "step.toml"
    path.write_text(STEP_TOML)
    overhead(STEP, "dict")
    overhead(STEP_TOML, "TOML string")
    overhead(path, "path")

    frictions = np.round(np.linspace(0.2, 0.8, args.runs), 9)
    configs = [
        {"plant": {"rig": "thesis_chapter_5", "coulomb_friction_n": float(f)},
         "controller": {"scheme": "smc3"}, "run": {"duration_s": 2.0}}
        for f in frictions
    ]
    campaign = tmp / "friction.toml"
    values = ", ".join(repr(float(f)) for f in frictions)
    campaign.write_text(
        'name = "friction"\ntitle = "Friction sweep"\n[[cases]]\nname = "friction"\nfigures = "none"\n'
        'config = { plant = { rig = "thesis_chapter_5" }, controller = { scheme = "smc3" }, '
        "run = { duration_s = 2.0 } }\n"
        f'[cases.matrix]\n"plant.coulomb_friction_n" = [{values}]\n'
    )
    started = time.perf_counter()
    many = pneubench.simulate_many(configs)
    py_s = time.perf_counter() - started
    started = time.perf_counter()
    done = subprocess.run([str(args.cli), "campaign", str(campaign), "--out", str(tmp / "cli")],
                          capture_output=True, text=True, check=True)
    cli_s = time.perf_counter() - started
    printed = done.stdout.strip().splitlines()[-1]
    with open(tmp / "cli" / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    cli_band = np.array([float(r["time_to_band_s"]) if r["time_to_band_s"] else np.nan for r in rows])
    same = np.array_equal(cli_band, many.metrics["time_to_band_s"], equal_nan=True)
    print(f"simulate_many of {len(many)} runs: {py_s:.2f} s; pneubench campaign of the same runs: "
          f"{cli_s:.2f} s ({printed!r}); ratio {py_s / cli_s:.2f}; same time_to_band_s: {same}")
    print(f"cores: {os.cpu_count()} (a shared machine: run it twice)")
