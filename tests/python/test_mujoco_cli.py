"""Command line: option, path and input-file validation, and the open-loop replay."""

import csv
import subprocess
import sys

import numpy as np
import pytest

from fmu_common import fmu_path
from plant_mujoco.cli import main
from plant_mujoco.trajectory import TRAJECTORY_COLUMNS, read_trajectory_csv, write_trajectory_csv


def _write_thrust(path, rows):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t", "u1", "u2", "u3", "u4", "u5", "u6"])
        w.writerows(rows)


def test_open_loop_replays_thrust(tmp_path):
    thrust = tmp_path / "thrust.csv"
    _write_thrust(thrust, [[k * 0.01, 100, 100, 100, 100, 0, 0] for k in range(100)])
    out = tmp_path / "traj.csv"
    assert main(["open-loop", "--thrust", str(thrust), "--out", str(out), "--fidelity", "matched", "--quiet"]) == 0
    traj = read_trajectory_csv(out)
    assert len(traj["t"]) == 101 and traj["t"][-1] == pytest.approx(1.0)
    assert traj["x"][-1] > 0.1 and np.all(np.abs(traj["y"]) < 1e-9)
    assert traj["thrust1"][0] == 100


@pytest.mark.parametrize("args, message", [
    (["--current", "0.2,0.1"], "--current"),
    (["--current", "0,0,4"], "--current"),
    (["--current", "nan,0,0"], "--current"),
    (["--fidelity", "cfd"], "--fidelity"),
    (["--timestep", "1"], "--timestep"),
    (["--hov-velocity", "9,0"], "--hov-velocity"),
])
def test_bad_options_name_the_option(tmp_path, capsys, args, message):
    thrust = tmp_path / "thrust.csv"
    _write_thrust(thrust, [[0, 0, 0, 0, 0, 0, 0], [0.01, 0, 0, 0, 0, 0, 0]])
    with pytest.raises(SystemExit) as e:
        main(["open-loop", "--thrust", str(thrust), "--out", str(tmp_path / "o.csv"), *args])
    assert e.value.code == 2
    assert message in capsys.readouterr().err


def test_a_start_beyond_the_plants_limits_is_one_line_before_the_run(tmp_path, capsys):
    # --state0 takes |value| <= 1e4; the plant stops beyond 20 m/s, and says so at reset.
    thrust = tmp_path / "thrust.csv"
    _write_thrust(thrust, [[0, 0, 0, 0, 0, 0, 0], [0.01, 0, 0, 0, 0, 0, 0]])
    out = tmp_path / "o.csv"
    assert main(["open-loop", "--thrust", str(thrust), "--out", str(out), "--quiet",
                 "--state0", "0,0,0,0,30,0,0,0"]) == 2
    err = capsys.readouterr().err
    assert "state0 speed |(u, v, w)| is 30 m/s" in err and "max_speed = 20 m/s" in err
    assert "diverged" not in err and not out.exists()


def test_bad_thrust_csv_is_reported(tmp_path, capsys):
    thrust = tmp_path / "thrust.csv"
    _write_thrust(thrust, [[0, 0, 0, 0, 0, 0, 0], [0.02, 0, 0, 0, 0, 0, 0], [0.03, 0, 0, 0, 0, 0, 0]])
    assert main(["open-loop", "--thrust", str(thrust), "--out", str(tmp_path / "o.csv")]) == 2
    assert "constant step" in capsys.readouterr().err


def test_trajectory_columns_lead_with_the_spec_state():
    assert TRAJECTORY_COLUMNS[:9] == ("t", "x", "y", "z", "psi", "u", "v", "w", "r")


def _trajectory(path, rows=1):
    write_trajectory_csv(path, [[0.0] * len(TRAJECTORY_COLUMNS)] * rows)
    return path


def _user_error(code, err, *names):
    """A user mistake: exit status 2 and one message naming each of `names`, no traceback."""
    assert code == 2 and "Traceback" not in err, err
    for name in names:
        assert name in err, err


@pytest.mark.parametrize("command", ["open-loop-folder", "open-loop-under-a-file", "render", "dock"])
def test_a_bad_out_is_reported_before_the_run(tmp_path, run_main, monkeypatch, command):
    from plant_mujoco import master

    # The dock run would be lost if --out were checked only when the results are written.
    monkeypatch.setattr(master, "run_dock", lambda *a, **k: pytest.fail("ran before checking --out"))
    thrust = tmp_path / "thrust.csv"
    _write_thrust(thrust, [[0, 0, 0, 0, 0, 0, 0], [0.01, 0, 0, 0, 0, 0, 0]])
    a_file = _trajectory(tmp_path / "traj.csv")
    out, argv = {
        "open-loop-folder": (tmp_path, ["open-loop", "--thrust", str(thrust)]),
        "open-loop-under-a-file": (a_file / "o.csv", ["open-loop", "--thrust", str(thrust)]),
        "render": (a_file, ["render", "--trajectory", str(a_file)]),
        "dock": (a_file / "run", ["dock", "--fmu", str(fmu_path("etqmpc"))]),
    }[command]
    code, err = run_main(main, [*argv, "--out", str(out)])
    _user_error(code, err, "--out", str(out))
    assert len(err.strip().splitlines()) == 1, err


def test_a_bad_out_is_one_line_without_a_traceback_from_the_shell(tmp_path):
    p = subprocess.run([sys.executable, "-m", "plant_mujoco", "render", "--trajectory",
                        str(_trajectory(tmp_path / "traj.csv")), "--out", "/dev/null/x"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "Traceback" not in p.stderr, p.stderr
    assert p.stderr.strip() == "plant_mujoco render: error: --out /dev/null/x: /dev/null is a file, not a folder"


@pytest.mark.parametrize("lines, where", [
    ([], "no data rows"),
    ([["0"] * 24, ["0", "1"]], ":3: needs 24 values (one per header column), got 2"),
    ([["0", "0", "abc"] + ["0"] * 21], ":2: column 3 (y) needs a number, got 'abc'"),
])
def test_a_bad_trajectory_csv_names_the_file_and_line(tmp_path, run_main, lines, where):
    traj = tmp_path / "traj.csv"
    with open(traj, "w", newline="") as f:
        csv.writer(f).writerows([TRAJECTORY_COLUMNS, *lines])
    code, err = run_main(main, ["render", "--trajectory", str(traj), "--out", str(tmp_path / "png")])
    _user_error(code, err, f"{traj}", where)


def test_a_bad_thrust_value_names_the_column(tmp_path, run_main):
    thrust = tmp_path / "thrust.csv"
    _write_thrust(thrust, [[0, 0, 0, "inf", 0, 0, 0], [0.01, 0, 0, 0, 0, 0, 0]])
    code, err = run_main(main, ["open-loop", "--thrust", str(thrust), "--out", str(tmp_path / "o.csv")])
    _user_error(code, err, f"{thrust}:2: column 4 (u3) needs a finite number, got 'inf'")


def test_an_unknown_camera_lists_the_cameras(tmp_path, run_main):
    code, err = run_main(main, ["render", "--trajectory", str(_trajectory(tmp_path / "traj.csv")),
                                "--out", str(tmp_path / "png"), "--camera", "nope"])
    _user_error(code, err, "--camera", "'nope'", "hov/dock_cam", "hov/close_cam")


def test_an_integer_option_states_its_range_exactly(tmp_path, run_main):
    code, err = run_main(main, ["dock", "--fmu", str(fmu_path("etqmpc")), "--out", str(tmp_path),
                                "--link-seed", "-1"])
    _user_error(code, err, "--link-seed", "needs an integer in [0, 2147483647], got '-1'")
