"""Every bad config of the CLI's tests (crates/pneubench-cli/tests/cli.rs,
crates/pneubench-sim/tests/validation.rs) raises pneubench.ConfigError, a ValueError, with
exactly the message the CLI prints after `error: `; wrong Python types are refused clearly."""

import pathlib

import pytest

import pneubench

# (config text, a part the message must hold), as in the Rust tests.
CASES = [
    ("[plant]\nstroke_m = -3\n", "[plant] stroke_m = -3"),
    ('[plant]\nvalve = "fast"\n', "unknown variant `fast`"),
    ("[trajectory]\ntarget_mm = 120\n", "target_mm"),
    ("not toml at all = = =", "TOML parse error"),
    ('[controller]\nscheme = "smc1"\nexponent = nan\n', "[controller] exponent = NaN"),
    ('[controller]\nscheme = "smc2"\nzeta = inf\n', "[controller] zeta = inf"),
    ('[controller]\nscheme = "smc1"\nzeta = -3\n', "[controller] zeta = -3"),
    ('[controller]\nvelocity_estimator = "difference"\nvelocity_filter_cutoff_hz = nan\n',
     "[controller] velocity_filter_cutoff_hz = NaN"),
    ('[trajectory]\nkind = "step"\namplitude_mm = nan\n', "[trajectory] amplitude_mm = NaN"),
    ('[trajectory]\nkind = "step"\nfrequency_hz = -1\n', "[trajectory] frequency_hz = -1"),
    ('[trajectory]\nkind = "step"\noffset_mm = inf\n', "[trajectory] offset_mm = inf"),
    ('[trajectory]\nkind = "sine"\ntarget_mm = nan\n', "[trajectory] target_mm = NaN"),
    ('[trajectory]\nkind = "sine"\nstep_time_s = -1\n', "[trajectory] step_time_s = -1"),
    ("[lock]\npresent = false\nholding_force_n = nan\n", "[lock] holding_force_n = NaN"),
    ("[lock]\npresent = false\nengage_delay_s = -1\n", "[lock] engage_delay_s = -1"),
    ('[[faults]]\nkind = "encoder_lost"\nstart_s = 0.1\nforce_n = nan\n', "[faults] faults[0].force_n = NaN"),
    ('[[faults]]\nkind = "encoder_lost"\nstart_s = 0.1\nsupply_pa = -5\n', "[faults] faults[0].supply_pa = -5"),
    ('[plant]\nvalve = "fopdt"\nvalve_dead_time_s = 1e300\n', "[plant] valve_dead_time_s"),
    ('[plant]\nvalve = "fopdt"\nvalve_dead_time_s = 2.0\n', "at most 1"),
    ('[plant]\nvalve = "ideal"\nvalve_dead_time_s = 1e300\n', "[plant] valve_dead_time_s"),
    ("[plant]\nvalve_dead_time_s = 0.5\n[run]\ncontrol_rate_hz = 100000\nintegrator_substeps = 10000\nduration_s = 0.01\n",
     "integrator steps"),
    ('[trajectory]\nkind = "sine"\nfrequency_hz = 1e6\n', "at most 100 Hz"),
    ('[trajectory]\nkind = "sine"\nfrequency_hz = 11\n[run]\ncontrol_rate_hz = 100\n', "at most 10 Hz"),
    ('[[faults]]\nkind = "encoder_lost"\nstart_s = 0.1\n' * 1001, "at most 1000 [[faults]]"),
    ('[[faults]]\nkind = "encoder_jump"\nstart_s = 0.1\ncounts = 9000000000000000000\n', "faults[0].counts"),
    ("[run]\ncontrol_rate_hz = 1e7\nduration_s = 1e-6\n", "[run] control_rate_hz"),
    ('[controller]\nschem = "smc1"\n', "line 2"),
    # A built-in rig (crates/pneubench-cli/tests/config_files.rs): unknown, of the wrong type,
    # and a bad key, value or type beside one (the messages name the line where toml does).
    ('[plant]\nrig = "nope"\n', "thesis_chapter_5"),
    ("[plant]\nrig = 5\n", "rig"),
    ('[plant]\nrig = "thesis_chapter_5"\nstrok_m = 1\n', "strok_m"),
    ('[plant]\nrig = "thesis_chapter_5"\nstatic_friction_n = "x"\n', "static_friction_n"),
    ('[plant]\nrig = "thesis_chapter_5"\nstroke_m = -3\n', "[plant] stroke_m = -3"),
    ('[plant]\nrig = "thesis_chapter_5"\n[run]\nduration_s = -1\n', "[run] duration_s = -1"),
]


def cli_message(cli, *args):
    result = cli(*args, check=False)
    assert result.returncode == 1, result.stderr
    assert result.stderr.startswith("error: ") and "panicked" not in result.stderr
    assert result.stderr.endswith("\n")
    return result.stderr[len("error: "):-1]


def raised(config, kind=pneubench.ConfigError):
    with pytest.raises(kind) as info:
        pneubench.simulate(config)
    return str(info.value)


@pytest.mark.parametrize("index", range(len(CASES)))
def test_bad_config_gives_the_cli_message(cli, tmp_path, index):
    text, part = CASES[index]
    path = tmp_path / f"bad{index}.toml"
    path.write_text(text)
    expected = cli_message(cli, "simulate", path, "--out", tmp_path / "o")
    assert part in expected and str(path) in expected
    assert raised(path) == expected
    assert raised(str(path)) == expected
    assert issubclass(pneubench.ConfigError, ValueError)
    inline = raised(text)
    assert part in inline and "<inline>" in inline


def test_unreadable_and_huge_files(cli, tmp_path):
    missing = "/no/such/file.toml"
    expected = cli_message(cli, "simulate", missing)
    assert "cannot read config /no/such/file.toml" in expected
    assert raised(missing) == expected
    huge = tmp_path / "huge.toml"
    huge.write_bytes(b"\n" * ((1 << 20) + 1))
    expected = cli_message(cli, "simulate", huge, "--out", tmp_path / "o")
    assert "larger than the limit" in expected
    assert raised(huge) == expected
    if pathlib.Path("/dev/zero").exists():
        assert raised(pathlib.Path("/dev/zero")) == cli_message(cli, "simulate", "/dev/zero", "--out", tmp_path / "o")


def test_layered_error_names_the_file(cli, tmp_path):
    rig = tmp_path / "rig.toml"
    rig.write_text('[plant]\nrig = "thesis_chapter_5"\n')
    bad = tmp_path / "bad.toml"
    bad.write_text("[plant]\nstroke_m = -1\n")
    expected = cli_message(cli, "simulate", rig, bad, "--out", tmp_path / "o")
    assert raised([rig, bad]) == expected
    assert f"{rig} + {bad}" in expected


def test_layered_unknown_rig_names_the_files_and_the_rigs(cli, tmp_path):
    """The case of crates/pneubench-cli/tests/config_files.rs: a rig file, then a file naming
    an unknown rig."""
    rig = tmp_path / "rig.toml"
    rig.write_text('[plant]\nrig = "thesis_chapter_5"\n')
    bad = tmp_path / "bad.toml"
    bad.write_text('[plant]\nrig = "nope"\n')
    expected = cli_message(cli, "simulate", rig, bad, "--out", tmp_path / "o")
    assert "bad.toml" in expected and "thesis_chapter_5" in expected
    assert raised([rig, bad]) == expected
    assert raised((str(rig), str(bad))) == expected


def test_campaign_errors_give_the_cli_message(cli, tmp_path):
    expected = cli_message(cli, "campaign", "nonesuch", "--out", tmp_path / "c")
    assert "built-in: thesis" in expected
    with pytest.raises(pneubench.ConfigError) as info:
        pneubench.campaign("nonesuch")
    assert str(info.value) == expected
    bad = tmp_path / "bad_campaign.toml"
    bad.write_text('name = "x"\n')
    expected = cli_message(cli, "campaign", bad, "--out", tmp_path / "c")
    with pytest.raises(pneubench.ConfigError) as info:
        pneubench.campaign(bad)
    assert str(info.value) == expected


def test_dict_errors_name_the_key():
    message = raised({"plant": {"stroke_m": -3}})
    assert "<dict>" in message and "[plant] stroke_m = -3" in message
    message = raised({"plant": {"strok_m": 1}})
    assert "strok_m" in message
    message = raised({"plant": {"stroke_m": object()}})
    assert "plant.stroke_m" in message
    message = raised({"run": {"seed": 2**70}})
    assert "run.seed" in message
    with pytest.raises(TypeError):
        pneubench.simulate(42)
    with pytest.raises(OverflowError):
        pneubench.simulate({}, seed=-1)


def test_other_failures_are_runtime_errors(tmp_path):
    assert issubclass(pneubench.RunError, RuntimeError)
    assert issubclass(pneubench.InternalError, RuntimeError)
    with pytest.raises(pneubench.RunError) as info:
        pneubench.identify_fit(tmp_path / "nothing_here")
    assert "nothing_here" in str(info.value)


def test_identify_fit_matches_the_cli(cli, tmp_path):
    import json

    rig = tmp_path / "rig.toml"
    rig.write_text('[plant]\nrig = "thesis_chapter_5"\n')
    cli("identify", "run", rig, "--out", tmp_path / "logs")
    printed = json.loads(cli("identify", "fit", tmp_path / "logs", "--format", "json").stdout)
    assert pneubench.identify_fit(tmp_path / "logs") == printed
    assert abs(printed["valve_time_constant_s"]["value"] - 0.02) < 1e-3
