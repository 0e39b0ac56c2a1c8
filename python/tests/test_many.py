"""simulate_many equals a loop of simulate, whatever the number of threads; traces only on
request; Ctrl-C stops a long call with KeyboardInterrupt."""

import signal
import subprocess
import sys
import time

import numpy as np

import pneubench


def configs():
    return [
        {
            "plant": {"rig": "thesis_chapter_5", "coulomb_friction_n": friction, "static_friction_n": 2.5},
            "controller": {"scheme": scheme},
            "run": {"duration_s": 0.4, "seed": seed},
        }
        for friction, scheme, seed in [
            (0.4, "smc1", 1), (0.8, "smc2", 2), (1.2, "smc3", 3),
            (1.6, "smc1", 4), (2.0, "smc2", 5), (0.0, "smc3", 6), (0.8, "smc3", 7),
        ]
    ]


def test_simulate_many_equals_a_loop_of_simulate():
    singles = [pneubench.simulate(c) for c in configs()]
    for threads in (None, 1, 2):
        many = pneubench.simulate_many(configs(), threads=threads, traces=True)
        assert len(many) == len(singles)
        for key, column in many.metrics.items():
            for i, run in enumerate(singles):
                value = run.metrics[key]
                got = column[i]
                if value is None:
                    assert np.isnan(got), key
                elif isinstance(value, str):
                    assert got == value, key
                else:
                    assert np.array_equal(np.asarray(got, dtype=float), np.asarray(value, dtype=float)), key
        assert set(many.metrics) == set(singles[0].metrics)
        for trace, run in zip(many.traces, singles):
            assert list(trace) == list(run.trace)
            for column in trace:
                assert np.array_equal(trace[column], run.trace[column]), column
    assert pneubench.simulate_many(configs()).traces is None
    assert len(pneubench.simulate_many([])) == 0


def test_simulate_many_names_a_bad_config():
    bad = configs()
    bad[3]["plant"]["stroke_m"] = -3
    try:
        pneubench.simulate_many(bad)
    except pneubench.ConfigError as error:
        assert "configs[3]" in str(error) and "[plant] stroke_m = -3" in str(error)
    else:
        raise AssertionError("accepted a bad config")


SCRIPT = """
import sys, pneubench
configs = [{"run": {"duration_s": 2.0, "seed": i}} for i in range(20000)]
try:
    print("started", flush=True)
    pneubench.simulate_many(configs, threads=1)
except KeyboardInterrupt:
    print("interrupted", flush=True)
    sys.exit(3)
print("finished", flush=True)
"""


def test_ctrl_c_interrupts_simulate_many():
    child = subprocess.Popen([sys.executable, "-c", SCRIPT], stdout=subprocess.PIPE, text=True)
    assert child.stdout.readline().strip() == "started"
    time.sleep(1.0)
    child.send_signal(signal.SIGINT)
    output, _ = child.communicate(timeout=120)
    assert child.returncode == 3, output
    assert "interrupted" in output and "finished" not in output


def test_the_example_runs(tmp_path):
    """examples/python/thesis_step.py runs (with plots where matplotlib is installed)."""
    import pathlib

    script = pathlib.Path(__file__).resolve().parents[2] / "examples" / "python" / "thesis_step.py"
    result = subprocess.run(
        [sys.executable, str(script), "--out", str(tmp_path), "--runs", "20"],
        capture_output=True, text=True, timeout=300,
    )
    assert result.returncode == 0, result.stderr
    assert "time to band" in result.stdout and "20 runs" in result.stdout
