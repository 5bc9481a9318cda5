"""Closed loop: the controller FMU (etqmpc.fmu) docks the UUV in the MuJoCo plant
(plant_mujoco.master, `plant_mujoco dock`), and cross-tool checks of the `matched` plant
against the FMU plant (uuv_plant.fmu) in closed loop; README's MuJoCo table shows these runs."""

import json
import math
import re

import numpy as np
import pytest

import fmpy_closed_loop
from fmu_common import FMU_DIR, fmu_path
from plant_mujoco.cli import main
from plant_mujoco.master import DockRunConfig, run_dock, summarize
from readme import rounds_to, section, table_row


@pytest.fixture(scope="module")
def fluid_case1():
    return summarize(run_dock(DockRunConfig(fmu=fmu_path("etqmpc"), case=1, fidelity="fluid")))


@pytest.fixture(scope="module")
def fluid_case2(tmp_path_factory):
    # Through the command line, with renders: what `make demo` runs.
    out = tmp_path_factory.mktemp("mujoco_case2")
    assert main(["dock", "--fmu", str(fmu_path("etqmpc")), "--case", "2", "--fidelity", "fluid",
                 "--out", str(out), "--quiet"]) == 0
    return out


#: A sea current the controller does not know (NED, m/s): `plant_mujoco dock --current`.
SEA_CURRENT = (0.2, 0.1, 0.0)


@pytest.fixture(scope="module")
def fluid_case1_current():
    return summarize(run_dock(DockRunConfig(fmu=fmu_path("etqmpc"), case=1, fidelity="fluid",
                                            current_ned=SEA_CURRENT)))


def _can_render():
    """Whether MuJoCo renders in this process at all (a one-geom scene through the same
    path as the plant's renders, dm_control's Physics.render on MUJOCO_GL): where it
    does, a run that returns a render note has a bug of its own (the run catches every
    exception of its renderer to keep its results)."""
    try:
        from dm_control import mujoco as dm_mujoco

        physics = dm_mujoco.Physics.from_xml_string(
            '<mujoco><worldbody><geom size="0.1"/></worldbody></mujoco>')
        return physics.render(height=32, width=32).shape == (32, 32, 3)
    except Exception:  # noqa: BLE001 - any GL backend failure means: cannot render here
        return False


def _check_docking(s):
    print({k: s[k] for k in ("docked", "capture_time_s", "final_position_error", "final_velocity_error",
                             "max_abs_thrust", "max_roll_deg", "max_pitch_deg", "solves", "wall_time_s")})
    # The bounds. A sign or frame error in the master (state, dock pose, thrust
    # order) sends the UUV metres off; a plant that capsizes shows up in roll/pitch.
    assert s["completed"] and s["steps"] == 2000
    assert s["docked"], s["dock_reason"]
    assert s["final_position_error"] < 0.05
    assert s["max_abs_thrust"] <= 500.0
    assert s["max_roll_deg"] < 10.0 and s["max_pitch_deg"] < 10.0
    assert s["solver_failures"] == 0 and s["rejected_samples"] == 0
    # The plant's samples are all new and plausible, docking contact included.
    assert s["frozen_samples"] == 0 and s["gated_samples"] == 0




def test_fluid_case1_docks(fluid_case1):
    _check_docking(fluid_case1)


def test_fluid_case1_docks_in_a_sea_current(fluid_case1_current):
    # The NMPC's model has no current; the trigger and the re-solves absorb it.
    _check_docking(fluid_case1_current)


def test_fluid_case2_writes_outputs(fluid_case2):
    s = json.loads((fluid_case2 / "summary.json").read_text())
    assert s["completed"] and s["steps"] == 2000 and s["max_abs_thrust"] <= 500.0
    header = (fluid_case2 / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header[:9] == ["t", "x", "y", "z", "psi", "u", "v", "w", "r"] and "ref_x" in header
    if _can_render():
        assert s["render_note"] is None, s["render_note"]
        assert s["renders"] == ["start.png", "middle.png", "capture.png"]
        for name in s["renders"]:
            assert (fluid_case2 / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    else:
        assert s["renders"] == [] and "MUJOCO_GL" in s["render_note"]


def test_fluid_case2_docks(fluid_case2):
    _check_docking(json.loads((fluid_case2 / "summary.json").read_text()))


@pytest.fixture(scope="module")
def matched_and_fmu_plant():
    mj = run_dock(DockRunConfig(fmu=fmu_path("etqmpc"), case=1, fidelity="matched"))
    fmu_path("uuv_plant")
    ref = fmpy_closed_loop.run(FMU_DIR, case=1)
    return mj, ref


@pytest.fixture(scope="module")
def matched_case2():
    return summarize(run_dock(DockRunConfig(fmu=fmu_path("etqmpc"), case=2, fidelity="matched")))


def test_matched_plant_docks_in_case_two(matched_case2):
    # The same bounds as the fluid runs (the matched plant has no roll or pitch). The
    # plant's current is checked against Rust's in open loop (test_mujoco_matched_rust.py);
    # here the controller docks against it.
    _check_docking(matched_case2)


def _rms_position_difference(mj, ref):
    pos_mj = np.stack([mj.column(c)[:-1] for c in ("x", "y", "z")], axis=1)
    assert pos_mj.shape == ref.x[:, :3].shape == (2000, 3)
    return float(np.sqrt(np.mean(np.sum((pos_mj - ref.x[:, :3]) ** 2, axis=1))))


def test_matched_plant_closes_the_loop_like_the_fmu_plant(matched_and_fmu_plant):
    mj, ref = matched_and_fmu_plant
    rms = _rms_position_difference(mj, ref)
    print(f"matched MuJoCo vs uuv_plant.fmu, both driven by etqmpc.fmu: RMS position difference {100 * rms:.2f} cm")
    # 5 cm (the issue's bound). The bang-bang NMPC amplifies the plants' step-size
    # differences, so the two runs are not equal; a wrong added mass, damping sign or
    # thruster mapping in either plant gives tens of centimetres.
    assert rms < 0.05
    s = summarize(mj)
    assert s["docked"] and s["final_position_error"] < 0.05


def test_same_inputs_give_identical_csvs(tmp_path):
    # 3 s of the fluid Case II run: triggers, saturated thrust and the disturbance.
    outs = [tmp_path / "a", tmp_path / "b"]
    for out in outs:
        assert main(["dock", "--fmu", str(fmu_path("etqmpc")), "--case", "2", "--duration", "3",
                     "--out", str(out), "--no-render", "--quiet"]) == 0
    a, b = ((o / "trajectory.csv").read_bytes() for o in outs)
    assert len(a.splitlines()) == 302  # header, 300 ticks, the final state
    assert a == b


@pytest.mark.parametrize("args, option", [
    (["--case", "3"], "--case"),
    (["--fidelity", "cfd"], "--fidelity"),
    (["--current", "0,0,4"], "--current"),
    (["--current", "0.2,0.1"], "--current"),
    (["--timestep", "0.003"], "--timestep"),
    (["--timestep", "0.02"], "--timestep"),
    (["--duration", "0"], "--duration"),
    (["--duration", "nan"], "--duration"),
    (["--controller", "pid"], "--controller"),
])
def test_bad_dock_options_name_the_option(tmp_path, capsys, args, option):
    with pytest.raises(SystemExit) as e:
        main(["dock", "--fmu", str(fmu_path("etqmpc")), "--out", str(tmp_path), *args])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert option in err, err


@pytest.mark.parametrize("fmu, message", [("missing.fmu", "no such FMU"), ("uuv_plant", "missing uuv.x")])
def test_bad_fmu_is_reported(tmp_path, capsys, fmu, message):
    path = fmu_path(fmu) if fmu == "uuv_plant" else tmp_path / fmu
    with pytest.raises(SystemExit) as e:
        main(["dock", "--fmu", str(path), "--out", str(tmp_path)])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "--fmu" in err and message in err, err


def test_plant_failure_stops_the_run_with_a_partial_record(tmp_path, capsys, monkeypatch):
    from plant_mujoco import plant as plant_module

    real_step = plant_module.Plant.step

    def failing_step(self, thrust, dt):
        if self.time >= 0.5 - 1e-9:
            raise plant_module.PlantError(f"non-finite state at t = {self.time:.4f} s")
        return real_step(self, thrust, dt)

    monkeypatch.setattr(plant_module.Plant, "step", failing_step)
    assert main(["dock", "--fmu", str(fmu_path("etqmpc")), "--out", str(tmp_path), "--quiet"]) == 1
    assert "non-finite state at t = 0.5000 s" in capsys.readouterr().err
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["completed"] is False and "non-finite" in s["error"] and s["steps"] == 51


def test_fmu_error_names_the_call_and_the_reason():
    from plant_mujoco.controller_fmu import ControllerFmu, FmuError

    with ControllerFmu(fmu_path("etqmpc")) as ctrl:
        ctrl.initialize(np.zeros(8), np.array([8.0, 4.0, 3.0, math.pi / 3, 0.5, 0.0]))
        with pytest.raises(FmuError, match=r"fmi2DoStep returned fmi2Error at t = 0.0000 s: .+"):
            ctrl.step(0.0, 0.015, np.zeros(8), np.array([8.0, 4.0, 3.0, math.pi / 3, 0.5, 0.0]))


def _readme_row(first_cell, pattern):
    cell = table_row(section("MuJoCo plant and the FMU in closed loop"), first_cell)[0]
    m = re.search(pattern, cell)
    assert m, f"README's MuJoCo table, {first_cell}: {cell!r} does not read as {pattern!r}"
    return m.groups()


def _assert_readme_shows(row, s, solves, figures):
    """The run `s` docked, with the printed solves, and each (printed, measured) figure is the
    measured one rounded as printed (the runs are deterministic)."""
    assert s["docked"] and int(solves) == s["solves"], (row, solves, s["solves"])
    for printed, value in figures:
        assert rounds_to(printed, value), (row, printed, value)


FLUID_ROW = (r"docked, captured at ([0-9.]+) s, final error ([0-9.]+) cm / ([0-9.]+) cm/s, (\d+) solves, "
             r"max roll ([0-9.]+) deg, pitch ([0-9.]+) deg")


FLUID_ROWS = {
    "case1": "`fluid` + `etqmpc.fmu`, Case I",
    "case2": "`fluid` + `etqmpc.fmu`, Case II",
    "case1_current": "`fluid` + `etqmpc.fmu`, Case I in a sea current of (0.2, 0.1, 0) m/s NED, "
                     "which the controller does not know",
}


@pytest.mark.parametrize("case", list(FLUID_ROWS))
def test_readme_shows_these_fluid_runs(case, fluid_case1, fluid_case2, fluid_case1_current):
    # The runs are deterministic, so README's figures must be these, rounded as printed.
    if case == "case2":
        s = json.loads((fluid_case2 / "summary.json").read_text())
    else:
        s = fluid_case1 if case == "case1" else fluid_case1_current
    capture, pos, vel, solves, roll, pitch = _readme_row(FLUID_ROWS[case], FLUID_ROW)
    _assert_readme_shows(case, s, solves, (
        (capture, s["capture_time_s"]), (pos, 100 * s["final_position_error"]),
        (vel, 100 * s["final_velocity_error"]), (roll, s["max_roll_deg"]), (pitch, s["max_pitch_deg"])))


def test_readme_shows_this_matched_run(matched_and_fmu_plant):
    mj, ref = matched_and_fmu_plant
    s = summarize(mj)
    rms, capture, pos, solves = _readme_row(
        "`matched` + `etqmpc.fmu` vs `uuv_plant.fmu` + `etqmpc.fmu`, Case I",
        r"RMS position difference ([0-9.]+) cm; docked, capture ([0-9.]+) s, final error ([0-9.]+) cm, "
        r"(\d+) solves")
    _assert_readme_shows("matched Case I", s, solves, (
        (rms, 100 * _rms_position_difference(mj, ref)), (capture, s["capture_time_s"]),
        (pos, 100 * s["final_position_error"])))


def test_readme_shows_the_matched_case_two_run(matched_case2):
    s = matched_case2
    capture, pos, solves = _readme_row("`matched` + `etqmpc.fmu`, Case II",
                                       r"docked, capture ([0-9.]+) s, final error ([0-9.]+) cm, (\d+) solves")
    _assert_readme_shows("matched Case II", s, solves,
                         ((capture, s["capture_time_s"]), (pos, 100 * s["final_position_error"])))
