"""simulate and campaign from Python give, bit for bit, what the CLI writes: trace.csv,
metrics.json, config.toml, results.csv, results.json and runs/*.csv."""

import csv
import json
import tomllib

import numpy as np
import pytest

import pneubench

CONFIGS = {
    "default_step": "[run]\nduration_s = 0.6\n",
    "thesis_smc3_noisy": (
        '[plant]\nrig = "thesis_chapter_5"\n[controller]\nscheme = "smc3"\n'
        "[run]\nduration_s = 1.0\nseed = 11\n"
    ),
    "sine_smc2": (
        '[controller]\nscheme = "smc2"\n[trajectory]\nkind = "sine"\n'
        '[plant]\nvalve = "fopdt"\npressure_sensor_noise_pa = 300\n[run]\nduration_s = 0.8\n'
    ),
    "continuous": '[run]\ncontrol = "continuous"\nduration_s = 0.4\n',
}


def read_csv_columns(path):
    """A CSV file as columns, every cell parsed exactly (float(repr) round trip)."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    return header, {name: [row[i] for row in body] for i, name in enumerate(header)}


def cells_equal(cells, array):
    """True when the CSV cells equal the array, bit for bit for floats."""
    array = np.asarray(array)
    assert len(cells) == len(array)
    if array.dtype == np.bool_:
        return [c in ("true", "1") for c in cells] == array.tolist()
    if array.dtype.kind in "iu":
        return [int(c) for c in cells] == array.tolist()
    expected = np.array([float(c) if c != "" else np.nan for c in cells], dtype=np.float64)
    same = expected.view(np.uint64) == array.astype(np.float64).view(np.uint64)
    return bool(np.all(same | (np.isnan(expected) & np.isnan(array))))


def run_cli(cli, tmp_path, name, text, *extra):
    config = tmp_path / f"{name}.toml"
    config.write_text(text)
    out = tmp_path / f"cli_{name}"
    cli("simulate", config, *extra, "--out", out)
    return config, out


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_simulate_matches_the_cli_bit_for_bit(cli, tmp_path, name):
    text = CONFIGS[name]
    config, out = run_cli(cli, tmp_path, name, text)
    header, columns = read_csv_columns(out / "trace.csv")
    metrics = json.loads((out / "metrics.json").read_text())
    for given in (config, str(config), text, tomllib.loads(text)):
        run = pneubench.simulate(given)
        assert list(run.trace) == header
        for column in header:
            assert cells_equal(columns[column], run.trace[column]), column
        assert run.metrics == metrics
        assert run.config == (out / "config.toml").read_text()
        assert run.trace["t_s"].dtype == np.float64


def test_seed_argument_equals_the_seed_key(cli, tmp_path):
    base = '[plant]\nrig = "thesis_chapter_5"\n[run]\nduration_s = 0.5\n'
    config = tmp_path / "base.toml"
    config.write_text(base)
    seeded, out = run_cli(cli, tmp_path, "seeded", base.replace("[run]\n", "[run]\nseed = 7\n"))
    header, columns = read_csv_columns(out / "trace.csv")
    run = pneubench.simulate(config, seed=7)
    assert all(cells_equal(columns[c], run.trace[c]) for c in header)
    assert run.metrics == json.loads((out / "metrics.json").read_text())
    other = pneubench.simulate(config, seed=8)
    assert not np.array_equal(other.trace["p1_sensor_pa"], run.trace["p1_sensor_pa"])


def test_layered_files_as_a_list(cli, tmp_path):
    rig = tmp_path / "rig.toml"
    rig.write_text('[plant]\nrig = "thesis_chapter_5"\nadded_mass_kg = 0.5\n')
    gains = tmp_path / "gains.toml"
    gains.write_text('[controller]\nscheme = "smc1"\nk = 30\n[run]\nduration_s = 0.4\n')
    out = tmp_path / "layered"
    cli("simulate", rig, gains, "--out", out)
    run = pneubench.simulate([rig, gains])
    assert run.metrics == json.loads((out / "metrics.json").read_text())
    assert run.config == (out / "config.toml").read_text()


CAMPAIGN = """
name = "py"
title = "Python parity campaign"
[[cases]]
name = "steps"
title = "Two steps"
figures = "full"
config = { run = { duration_s = 0.5 } }
[cases.matrix]
"trajectory.target_mm" = [6.35, 38.1]
"controller.scheme" = ["smc1", "smc2", "smc3"]
[[cases]]
name = "sine"
config = { trajectory = { kind = "sine" }, run = { duration_s = 0.6 } }
[[tables]]
id = "T1"
title = "Table T1"
case = "steps"
where = { "trajectory.target_mm" = 38.1 }
time_to_band_s = { smc1 = 0.5, smc2 = 0.4, smc3 = 0.5 }
"""


def test_campaign_matches_the_cli(cli, tmp_path):
    file = tmp_path / "py.toml"
    file.write_text(CAMPAIGN)
    cli("campaign", file, "--out", tmp_path / "cli")
    results = pneubench.campaign(file, out=tmp_path / "py")
    header, columns = read_csv_columns(tmp_path / "cli" / "results.csv")
    assert list(results) == header
    for column in header:
        values = results[column]
        if isinstance(values, list):
            assert values == columns[column], column
        else:
            assert cells_equal(columns[column], values), column
    for name in ["results.csv", "results.json"]:
        assert (tmp_path / "py" / name).read_bytes() == (tmp_path / "cli" / name).read_bytes(), name
    runs = sorted(p.name for p in (tmp_path / "cli" / "runs").iterdir())
    assert runs == sorted(p.name for p in (tmp_path / "py" / "runs").iterdir())
    assert len(runs) == 7
    for name in runs:
        assert (tmp_path / "py" / "runs" / name).read_bytes() == (tmp_path / "cli" / "runs" / name).read_bytes()
    assert "<svg" in (tmp_path / "py" / "report.html").read_text()
    again = pneubench.campaign(file, threads=1)
    assert all(np.array_equal(again[k], results[k], equal_nan=True) if not isinstance(again[k], list)
               else again[k] == results[k] for k in results)


@pytest.mark.parametrize(
    "plant",
    [
        'rig = "thesis_chapter_4"',
        'valve = "fopdt"\nvalve_time_constant_s = 0.02',
    ],
)
def test_solve_is_the_runs_position_and_velocity(plant):
    """solve gives the t_s, x_m and v_mps columns of simulate's trace, bit for bit."""
    config = (
        f"[plant]\n{plant}\n[controller]\nscheme = \"smc2\"\n"
        '[run]\ncontrol = "continuous"\nduration_s = 0.5\n'
    )
    states = pneubench.solve(config)
    trace = pneubench.simulate(config).trace
    assert sorted(states) == ["t_s", "v_mps", "x_m"]
    for name in states:
        assert states[name].dtype == np.float64
        assert np.array_equal(states[name].view(np.uint64), trace[name].view(np.uint64)), name
    assert states["x_m"][-1] > 0.01


def test_solve_refuses_what_its_path_does_not_integrate():
    """Sampled mode and the fixed step have no state grid: RunError says where to go."""
    for config in (
        "[run]\nduration_s = 0.1\n",
        '[run]\ncontrol = "continuous"\ncontinuous_integrator = "fixed_step"\nduration_s = 0.1\n',
    ):
        with pytest.raises(pneubench.RunError, match="continuous mode on its Rosenbrock path"):
            pneubench.solve(config)
    with pytest.raises(pneubench.ConfigError):
        pneubench.solve("[run]\nduration_s = -1\n")


def test_simulate_warns_where_continuous_mode_takes_the_fixed_step():
    """As the CLI on stderr: a RuntimeWarning naming the cause, and none on the Rosenbrock path."""
    short = (
        '[plant]\nrig = "thesis_chapter_5"\nvalve_dead_time_s = 0.000005\n'
        '[run]\ncontrol = "continuous"\nduration_s = 0.1\n'
    )
    cause = r"a fopdt dead time below a hundredth of the control period with the fixed step"
    with pytest.warns(RuntimeWarning, match=cause):
        run = pneubench.simulate(short)
    assert run.metrics["plant_integrator"] == "fixed_step_continuous"
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pneubench.simulate('[run]\ncontrol = "continuous"\nduration_s = 0.1\n')
        for plant in ('rig = "thesis_chapter_5_vent_dead_time"', 'chamber_model = "orifice"'):
            pneubench.simulate(f'[plant]\n{plant}\n[run]\ncontrol = "continuous"\nduration_s = 0.1\n')
        pneubench.simulate(
            '[plant]\nrig = "thesis_chapter_5_vent_dead_time"\n[run]\nduration_s = 0.1\n'
        )
