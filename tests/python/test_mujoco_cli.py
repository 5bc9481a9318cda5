"""Command line: option validation and the open-loop replay."""

import csv

import numpy as np
import pytest

from plant_mujoco.cli import main
from plant_mujoco.trajectory import TRAJECTORY_COLUMNS, read_trajectory_csv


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


def test_bad_thrust_csv_is_reported(tmp_path, capsys):
    thrust = tmp_path / "thrust.csv"
    _write_thrust(thrust, [[0, 0, 0, 0, 0, 0, 0], [0.02, 0, 0, 0, 0, 0, 0], [0.03, 0, 0, 0, 0, 0, 0]])
    assert main(["open-loop", "--thrust", str(thrust), "--out", str(tmp_path / "o.csv")]) == 2
    assert "constant step" in capsys.readouterr().err


def test_trajectory_columns_lead_with_the_spec_state():
    assert TRAJECTORY_COLUMNS[:9] == ("t", "x", "y", "z", "psi", "u", "v", "w", "r")
