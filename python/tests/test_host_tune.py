"""tune() gives what `pneubench tune` gives; connect() drives an emulated board (a `pneubench
board` process, as the CLI's own tests start one) as `pneubench host run` does, the trace
coming back in numpy chunks while it streams."""

import json
import os
import pathlib
import subprocess
import time

import numpy as np
import pytest

import pneubench
from test_parity import cells_equal, read_csv_columns

RIG = "[run]\nduration_s = 2.0\n"

# A small case set: two steps of 1.5 s, so a few candidates run in a second.
CASES = """
name = "py_tune"
[[cases]]
name = "steps"
config = { run = { duration_s = 1.5 } }
[cases.matrix]
"trajectory.target_mm" = [10.0, 38.1]
"""


def test_tune_matches_the_cli(cli, tmp_path):
    rig = tmp_path / "rig.toml"
    rig.write_text(RIG)
    cases = tmp_path / "cases.toml"
    cases.write_text(CASES)
    out = tmp_path / "gains.toml"
    budget = ("--particles", "4", "--iterations", "2", "--seed", "3")
    printed = cli("tune", rig, "--scheme", "smc3", "--cases", cases, *budget, "--out", out,
                  "--format", "json").stdout
    expected = json.loads(printed)
    for given in (rig, str(rig), RIG, {"run": {"duration_s": 2.0}}):
        tuned = pneubench.tune(given, "smc3", cases=cases, particles=4, iterations=2, seed=3)
        assert tuned.result == expected
        assert tuned.controller_toml == out.read_text()
        assert tuned.scheme == "smc3"
        assert set(tuned.gains) >= {"lambda", "k", "boundary", "zeta"}
        assert tuned.gains["k"] == expected["tuned"]["k"]
        assert "Table 4.1" in tuned.table or "4.1" in tuned.table
    # The CLI's --held-out and --bound, as held_out= and bounds=.
    bounded = tmp_path / "bounded.toml"
    printed = cli("tune", rig, "--scheme", "smc3", "--cases", cases, *budget, "--held-out", "none",
                  "--bound", "k=5:200", "--out", bounded, "--format", "json").stdout
    tuned = pneubench.tune(rig, "smc3", cases=cases, particles=4, iterations=2, seed=3,
                           held_out="none", bounds={"k": (5, 200)})
    assert tuned.result == json.loads(printed)
    assert tuned.result["held_out_cases"] == []
    assert tuned.controller_toml == bounded.read_text()
    written = tmp_path / "py_gains.toml"
    pneubench.tune(rig, "smc3", cases=cases, particles=4, iterations=2, seed=3, out=written)
    assert written.read_text() == out.read_text()
    assert not list(tmp_path.glob("*.partial"))


def test_tune_refuses_what_the_cli_refuses(cli, tmp_path):
    with pytest.raises(ValueError, match="expected one of smc1, smc2, smc3, psmc, dsmc"):
        pneubench.tune(RIG, "pid")
    with pytest.raises(ValueError, match="particles 1: expected 2 to 10000"):
        pneubench.tune(RIG, "smc1", particles=1)
    bad = tmp_path / "bad.toml"
    bad.write_text("[plant]\nstroke_m = -3\n")
    message = cli("tune", bad, "--scheme", "smc1", "--out", tmp_path / "g.toml",
                  check=False).stderr.strip()
    assert message.startswith("error: ")
    with pytest.raises(pneubench.ConfigError) as caught:
        pneubench.tune(bad, "smc1")
    assert str(caught.value) == message[len("error: "):]


@pytest.fixture()
def board(cli):
    """A real-time emulated board on a free port; its URL."""
    root = pathlib.Path(__file__).resolve().parents[2]
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", root / "target"))
    path = os.environ.get("PNEUBENCH_CLI", str(target / "release" / "pneubench"))
    process = subprocess.Popen([path, "board", "--listen", "127.0.0.1:0", "--pace", "realtime"],
                               stdout=subprocess.PIPE, text=True)
    try:
        line = process.stdout.readline().strip()
        assert line.startswith("listening on "), line
        yield line[len("listening on "):]
    finally:
        process.kill()
        process.wait()


STEP = '[controller]\nscheme = "smc2"\n[trajectory]\ntarget_mm = 20.0\n[run]\ncontrol = "sampled"\nduration_s = 0.8\n'


def test_a_board_run_streams_in_chunks_and_equals_host_run(cli, tmp_path, board):
    config = tmp_path / "step.toml"
    config.write_text(STEP)
    out = tmp_path / "host"
    cli("host", "--connect", board, "run", config, "--out", out)
    header, columns = read_csv_columns(out / "trace.csv")
    metrics = json.loads((out / "metrics.json").read_text())

    b = pneubench.connect(board)
    assert "pnb.bench" in " ".join(b.ping())
    assert b.status()["state"] == "idle"
    chunks = []
    arrived = []
    for chunk in b.stream(config, chunk_rows=200):
        assert list(chunk) == header
        assert len(chunk["t_s"]) <= 200
        chunks.append(chunk)
        arrived.append(time.monotonic())
    run = b.last_run
    assert run is not None and run.lost == 0 and run.fault is None
    assert len(chunks) >= 3, "the trace came back in chunks while it streamed"
    assert arrived[-1] - arrived[0] > 0.3, "chunks came during the run, not at its end"
    streamed = {c: np.concatenate([chunk[c] for chunk in chunks]) for c in header}
    for column in header:
        assert np.array_equal(streamed[column], run.trace[column]), column
        assert cells_equal(columns[column], run.trace[column]), column
    assert run.metrics == metrics
    assert run.model["mass_kg"] > 0

    # A second run of the same config on the same board (reset first) is the same run.
    again = b.run(STEP)
    assert all(np.array_equal(again.trace[c], run.trace[c]) for c in header)
    assert again.metrics == metrics
    b.abort()
    assert b.status()["fault"] == "aborted"
    assert b.clear() == "aborted"
    assert b.status()["fault"] == "none"


def test_connect_errors_are_exceptions(board):
    with pytest.raises(pneubench.RunError):
        pneubench.connect("tcp://127.0.0.1:1", timeout_ms=100)
    with pytest.raises(pneubench.RunError, match="url|URL|tcp"):
        pneubench.connect("carrier-pigeon://x")
    b = pneubench.connect(board)
    with pytest.raises(pneubench.ConfigError):
        b.run("[plant]\nstroke_m = -3\n")
    with pytest.raises(ValueError):
        b.run(STEP, decimation=0)
    assert b.status()["state"] == "idle"


def test_ctrl_c_stops_a_tuning(tmp_path):
    """A real SIGINT to a Python process inside a long tune(): KeyboardInterrupt, promptly."""
    import signal
    import sys

    script = tmp_path / "long_tune.py"
    script.write_text(
        "import pneubench, sys\n"
        "print('tuning', flush=True)\n"
        "try:\n"
        "    pneubench.tune('[run]\\nduration_s = 2.0\\n', 'smc2', particles=200, iterations=200)\n"
        "except KeyboardInterrupt:\n"
        "    print('interrupted', flush=True)\n"
        "    sys.exit(3)\n"
    )
    process = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    assert process.stdout.readline().strip() == "tuning"
    time.sleep(1.0)
    sent = time.monotonic()
    process.send_signal(signal.SIGINT)
    out, _ = process.communicate(timeout=60)
    assert process.returncode == 3, out
    assert "interrupted" in out
    assert time.monotonic() - sent < 20, "the search went on after Ctrl-C"


LONG = '[controller]\nscheme = "smc2"\n[trajectory]\ntarget_mm = 20.0\n[run]\ncontrol = "sampled"\nduration_s = 20.0\n'


def assert_stopped(b):
    """The board is idle (its axis stopped, the valves vented) and streams no more samples."""
    first = b.status()
    assert first["state"] == "idle", first
    time.sleep(0.2)
    later = b.status()
    assert later["state"] == "idle", later
    assert later["samples_sent"] == first["samples_sent"], "the board still streams"


@pytest.mark.parametrize("how", ["close", "with", "gc", "exception", "break"])
def test_leaving_a_stream_early_stops_the_board(board, how):
    """A stream left before its end (close(), the with block, garbage collection, an exception
    or a break out of the loop) sends stop: the 20 s run ends at once."""
    import gc

    b = pneubench.connect(board)
    started = time.monotonic()
    if how == "close":
        stream = b.stream(LONG, chunk_rows=50)
        next(stream)
        stream.close()
        assert stream.stopped and "stopped" in stream.stopped
    elif how == "with":
        with b.stream(LONG, chunk_rows=50) as stream:
            next(stream)
        assert stream.stopped and "stopped" in stream.stopped
    elif how == "gc":
        stream = b.stream(LONG, chunk_rows=50)
        next(stream)
        del stream
        gc.collect()
    elif how == "exception":
        with pytest.raises(ZeroDivisionError):
            for chunk in b.stream(LONG, chunk_rows=50):
                1 / 0
    else:
        for chunk in b.stream(LONG, chunk_rows=50):
            break
    assert b.last_run is None
    assert b.status()["state"] == "idle"
    assert time.monotonic() - started < 10, "the board ran on"
    assert_stopped(b)
    # The same board runs again afterwards.
    again = b.run(STEP)
    assert again.lost == 0 and again.fault is None


@pytest.mark.parametrize("where", ["waiting", "body"])
def test_ctrl_c_during_a_stream_stops_the_board(board, tmp_path, where):
    """A real SIGINT to a Python process streaming a 20 s run, while it waits for rows in
    next() or while its loop body runs: KeyboardInterrupt, and the board is stopped (idle, its
    tick no longer moving), long before the run would have ended."""
    import signal
    import sys

    body = "time.sleep(0.05)" if where == "body" else "pass"
    script = tmp_path / "stream.py"
    script.write_text(
        "import json, sys, time, pneubench\n"
        f"b = pneubench.connect({board!r})\n"
        "first = True\n"
        "try:\n"
        f"    for chunk in b.stream({LONG!r}, chunk_rows={5 if where == 'body' else 100000}):\n"
        "        if first:\n"
        "            print('streaming', flush=True)\n"
        "            first = False\n"
        f"        {body}\n"
        "except KeyboardInterrupt:\n"
        "    print(json.dumps(b.status()), flush=True)\n"
        "    sys.exit(3)\n"
    )
    process = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    try:
        assert process.stdout.readline().strip() == "streaming"
        time.sleep(0.5)
        sent = time.monotonic()
        process.send_signal(signal.SIGINT)
        out, _ = process.communicate(timeout=30)
    finally:
        process.kill()
    assert process.returncode == 3, out
    status = json.loads(out.strip().splitlines()[-1])
    assert status["state"] == "idle", status
    assert time.monotonic() - sent < 10, "the run went on after Ctrl-C"
    # A fresh connection (the script's has closed) finds the board stopped.
    assert_stopped(pneubench.connect(board))


def test_tune_takes_the_predictor_and_discrete_laws_as_the_cli_does(cli, tmp_path):
    rig = tmp_path / "rig.toml"
    rig.write_text(RIG)
    cases = tmp_path / "cases.toml"
    cases.write_text(CASES)
    budget = ("--particles", "3", "--iterations", "1", "--seed", "5", "--held-out", "none")
    for scheme in ("psmc", "dsmc"):
        printed = cli("tune", rig, "--scheme", scheme, "--cases", cases, *budget,
                      "--out", tmp_path / f"{scheme}.toml", "--format", "json").stdout
        tuned = pneubench.tune(rig, scheme, cases=cases, particles=3, iterations=1, seed=5,
                               held_out="none")
        assert tuned.result == json.loads(printed)
        assert tuned.scheme == scheme
        assert tuned.controller_toml == (tmp_path / f"{scheme}.toml").read_text()
