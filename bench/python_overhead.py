"""What the Python layer costs (run it in a venv with pneubench installed: scripts/python-test.sh
makes one under target/python-venv):

1. One `simulate` call against the run alone, interleaved: in one process, each round runs the
   prepared experiment alone (`_native._run_prepared`: the run as `simulate` runs it, its
   outcome dropped, no conversion on either side) and then the full `simulate` call, for a
   dict, a TOML string and a path in turn. A load on the machine slows both alike, so the
   overhead (median call minus median run alone, wall and thread CPU time) and the ratio
   call / run alone are what the figures are; the load average is printed with them. The
   instruction counts of the same calls, independent of the load: bench/python_callgrind.py.
2. `simulate_many` of N realistic runs (the chapter 5 rig, scheme 3, 2 s steps at 1 kHz, the
   friction varied run by run) against `pneubench campaign` of the same runs (a campaign file
   with the same configs as a matrix), both on all cores, alternated `--repeat` times in this
   process. The CLI campaign also writes every trace to runs/*.csv and a report: it is timed
   as a user runs it, and its own printed run time is shown too.

    python bench/python_overhead.py [--runs 10000] [--calls 300] [--repeat 2] [--cli target/release/pneubench]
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
parser.add_argument("--repeat", type=int, default=2)
parser.add_argument("--cli", type=pathlib.Path, default=ROOT / "target" / "release" / "pneubench")
args = parser.parse_args()

STEP_TOML = '[plant]\nrig = "thesis_chapter_5"\n[controller]\nscheme = "smc3"\n[run]\nduration_s = 2.0\n'
STEP = {"plant": {"rig": "thesis_chapter_5"}, "controller": {"scheme": "smc3"}, "run": {"duration_s": 2.0}}


def interleaved(kinds):
    """Rounds of (run alone, simulate call) for each kind in turn; medians per kind."""
    for _ in range(20):
        for config in kinds.values():
            pneubench._native._run_prepared(pneubench._native._prepare(config))
            pneubench.simulate(config)
    samples = {label: ([], [], [], [], []) for label in kinds}
    for _ in range(args.calls):
        for label, config in kinds.items():
            alone_wall, alone_cpu, call_wall, call_cpu, inner = samples[label]
            # The run alone is that of the same config, prepared afresh as simulate prepares
            # it (the experiment's memory is where that call's would be), untimed.
            prepared = pneubench._native._prepare(config)
            wall, cpu = time.perf_counter(), time.thread_time()
            pneubench._native._run_prepared(prepared)
            alone_cpu.append(time.thread_time() - cpu)
            alone_wall.append(time.perf_counter() - wall)
            wall, cpu = time.perf_counter(), time.thread_time()
            run = pneubench.simulate(config)
            call_cpu.append(time.thread_time() - cpu)
            call_wall.append(time.perf_counter() - wall)
            inner.append(run.run_time_s)
            del run, prepared
    load = os.getloadavg()
    print(f"simulate against the run alone, interleaved, medians of {args.calls} rounds "
          f"(load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores):")
    for label, (alone_wall, alone_cpu, call_wall, call_cpu, inner) in samples.items():
        med = statistics.median
        aw, cw, ac, cc = med(alone_wall), med(call_wall), med(alone_cpu), med(call_cpu)
        print(f"  {label:11}: wall: run alone {aw * 1e3:.3f} ms, call {cw * 1e3:.3f} ms, ratio "
              f"{cw / aw:.4f}, overhead {(cw - aw) * 1e6:5.1f} us; thread CPU: run alone "
              f"{ac * 1e3:.3f} ms, call {cc * 1e3:.3f} ms, ratio {cc / ac:.4f}, overhead "
              f"{(cc - ac) * 1e6:5.1f} us; the call's own run_time_s {med(inner) * 1e3:.3f} ms")


def back_to_back(kinds):
    """Calls of each kind in turn, nothing between them (as a loop over simulate makes them):
    the call minus its own run_time_s, medians."""
    samples = {label: ([], []) for label in kinds}
    for _ in range(args.calls):
        for label, config in kinds.items():
            wall, cpu = time.perf_counter(), time.thread_time()
            run = pneubench.simulate(config)
            cpu = time.thread_time() - cpu
            wall = time.perf_counter() - wall
            samples[label][0].append(wall - run.run_time_s)
            samples[label][1].append(cpu - run.run_time_s)
            del run
    load = os.getloadavg()
    print(f"simulate back to back, the call minus its own run_time_s, medians of {args.calls} "
          f"(load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}):")
    for label, (walls, cpus) in samples.items():
        print(f"  {label:11}: wall {statistics.median(walls) * 1e6:5.1f} us, thread CPU "
              f"{statistics.median(cpus) * 1e6:5.1f} us")


with tempfile.TemporaryDirectory() as tmp:
    tmp = pathlib.Path(tmp)
    path = tmp / "step.toml"
    path.write_text(STEP_TOML)
    interleaved({"dict": STEP, "TOML string": STEP_TOML, "path": path})
    back_to_back({"dict": STEP, "TOML string": STEP_TOML, "path": path})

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
    load = os.getloadavg()
    for attempt in range(args.repeat):
        started = time.perf_counter()
        many = pneubench.simulate_many(configs)
        py_s = time.perf_counter() - started
        started = time.perf_counter()
        out = tmp / f"cli{attempt}"
        done = subprocess.run([str(args.cli), "campaign", str(campaign), "--out", str(out)],
                              capture_output=True, text=True, check=True)
        cli_s = time.perf_counter() - started
        printed = done.stdout.strip().splitlines()[-1]
        with open(out / "results.csv", newline="") as f:
            rows = list(csv.DictReader(f))
        cli_band = np.array([float(r["time_to_band_s"]) if r["time_to_band_s"] else np.nan
                             for r in rows])
        same = np.array_equal(cli_band, many.metrics["time_to_band_s"], equal_nan=True)
        print(f"simulate_many of {len(many)} runs: {py_s:.2f} s; pneubench campaign of the same "
              f"runs: {cli_s:.2f} s ({printed!r}); ratio {py_s / cli_s:.2f}; same "
              f"time_to_band_s: {same}")
    print(f"load average before these {args.repeat} pairs: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} "
          f"on {os.cpu_count()} cores")
