"""`bench/perturbed_starts.py` (issue #6): a setting against the default over perturbed
starts, the comparison behind the README's figures for `nmpc.rti`. The draw, the
scenario files it writes and its pairing of the two runs of each start, on short runs
of the real CLI."""

import math
import pathlib
import sys
import tomllib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "bench"))
import perturbed_starts as ps  # noqa: E402

BIN = ROOT / "target" / "release" / "etqmpc"
# 2 s of Case I (200 ticks): long enough that RTI's first solves differ from the
# converged SQP's, short enough for the suite.
SHORT = ["--base", "duration=2.0", "--bin", str(BIN)]


def test_the_draw_is_reproducible_and_within_its_spread():
    a, b = ps.starts([0.0] * 8, 50, 7), ps.starts([0.0] * 8, 50, 7)
    assert a == b and ps.starts([0.0] * 8, 50, 8) != a
    for x0 in a:
        assert all(abs(x0[i]) <= h for i, h in enumerate(ps.SPREAD))
        assert x0[4:] == [0.0] * 4  # velocities as the case's
    # Not collapsed onto a corner or the centre: each coordinate spans most of its range.
    for i, h in enumerate(ps.SPREAD):
        values = [x0[i] for x0 in a]
        assert max(values) - min(values) > 1.5 * h


def test_the_scenario_file_holds_the_start_and_the_fields():
    sets = [ps.setting("duration=2.0"), ps.setting("controller.nmpc.rti=true"),
            ps.setting("controller.nmpc.horizon=20"), ps.setting("controller.trigger.sigma=0.01")]
    doc = tomllib.loads(ps.scenario_toml(2, [0.1, -0.2, 0.05, 0.01, 0, 0, 0, 0], sets))
    assert doc == {"case": 2, "uuv0": [0.1, -0.2, 0.05, 0.01, 0.0, 0.0, 0.0, 0.0], "duration": 2.0,
                   "controller": {"nmpc": {"rti": True, "horizon": 20}, "trigger": {"sigma": 0.01}}}


def test_a_setting_against_itself_is_a_ratio_of_one(capsys):
    # rti = false is the default: both runs of every start are the same run, so every
    # ratio is exactly 1 (pairing runs of different starts, or of another setting, is not).
    rows = ps.main(SHORT + ["--set", "controller.nmpc.rti=false", "--starts", "3"])
    r = rows["etqmpc"]
    for key in ("mse_position_ratio", "mse_velocity_ratio"):
        assert r[key] == {"median": 1.0, "min": 1.0, "max": 1.0}
    assert r["mse_position_ratio_below_1"] == 0
    assert r["solves"]["default"] == r["solves"]["changed"]
    assert "etqmpc:" in capsys.readouterr().out


def test_a_setting_that_changes_the_run_shows_in_the_ratios(tmp_path):
    out = tmp_path / "rti.json"
    rows = ps.main(SHORT + ["--set", "controller.nmpc.rti=true", "--starts", "3", "--json", str(out)])
    r = rows["etqmpc"]["mse_position_ratio"]
    assert all(math.isfinite(v) and v > 0 for v in r.values())
    assert (r["min"], r["max"]) != (1.0, 1.0)
    assert rows["etqmpc"]["solver_failures"] == {"default": 0, "changed": 0}
    assert out.exists() and '"controller.nmpc.rti=true"' in out.read_text()


def test_a_build_against_itself_is_a_ratio_of_one(capsys):
    # `--bin-base` the same build, no `--set`: each start's two runs are one run.
    rows = ps.main(SHORT + ["--bin-base", str(BIN), "--starts", "2"])
    r = rows["etqmpc"]
    assert r["mse_position_ratio"] == {"median": 1.0, "min": 1.0, "max": 1.0}
    assert r["solves"]["default"] == r["solves"]["changed"]
    assert f"build {BIN} against duration=2.0, build {BIN}" in capsys.readouterr().out


@pytest.mark.parametrize("argv, named", [
    ([], "nothing to compare"),
    (["--bin-base", "/nonexistent/etqmpc"], "--bin-base `/nonexistent/etqmpc` is not an executable"),
    (["--set", "controller.nmpc.rti"], "--set wants FIELD.PATH=VALUE"),
    (["--set", "uuv0=[1,2]"], "--set uuv0"),
    (["--set", "controller.nmpc.rti=true", "--starts", "0"], "--starts must be in [1, 1000]"),
    (["--set", "controller.nmpc.rti=true", "--bin", "/nonexistent/etqmpc"], "is not an executable"),
])
def test_bad_arguments_are_named(run_main, argv, named):
    code, err = run_main(ps.main, argv)
    assert code == 2 and named in err, err


def test_a_setting_the_cli_refuses_is_reported():
    with pytest.raises(SystemExit, match="controller.nmpc.horizon"):
        ps.main(SHORT + ["--set", "controller.nmpc.horizon=0", "--starts", "1"])
