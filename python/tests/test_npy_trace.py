"""`--trace npy`: numpy reads the CLI's `trace.npy` as a structured array whose columns are
the CSV trace's, float for float, bit for bit, and `pneubench.simulate` gives the same
arrays."""

import csv
import struct

import numpy as np

import pneubench

CONFIG = """
[controller]
scheme = "smc2"
[trajectory]
target_mm = 38.1
[plant]
valve = "fopdt"
static_friction_n = 0.9
[run]
control = "sampled"
duration_s = 1.0
"""


def bits(x):
    return struct.pack("<d", float(x))


def test_npy_trace_is_the_csv_trace_bit_for_bit(cli, tmp_path):
    config = tmp_path / "step.toml"
    config.write_text(CONFIG)
    cli("simulate", config, "--out", tmp_path / "csv")
    cli("simulate", config, "--trace", "npy", "--out", tmp_path / "npy")
    a = np.load(tmp_path / "npy" / "trace.npy")
    with open(tmp_path / "csv" / "trace.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert a.shape == (len(rows),)
    assert list(a.dtype.names) == list(rows[0].keys())
    for name in a.dtype.names:
        column = a[name]
        if column.dtype.kind == "f":
            assert [bits(v) for v in column] == [bits(r[name]) for r in rows], name
        else:
            assert [int(v) for v in column] == [int(r[name]) for r in rows], name
    run = pneubench.simulate(str(config))
    for name in ("t_s", "x_m", "p1_pa", "v_est_mps"):
        assert np.array_equal(run.trace[name], a[name]), name
