"""Determinism, and bad inputs or bad physics stop the run with a clear error."""

import re
from pathlib import Path

import numpy as np
import pytest

from plant_mujoco import Plant, PlantConfig, PlantError, SceneConfig
from plant_mujoco.master import DockRunConfig, LinkConfig


def _run(fidelity, seconds=2.0, seed=3):
    rng = np.random.default_rng(seed)
    thrust = rng.uniform(-300, 300, size=(round(seconds / 0.01), 6))
    plant = Plant(PlantConfig(scene=SceneConfig(fidelity=fidelity, current_ned=(0.2, 0.1, 0.0))))
    plant.reset()
    out = [np.concatenate([[s.t], s.x, [s.roll, s.pitch]]) for s in (plant.step(u, 0.01) for u in thrust)]
    return np.array(out)


@pytest.mark.parametrize("fidelity", ["fluid", "matched"])
def test_two_runs_are_identical(fidelity):
    a, b = _run(fidelity), _run(fidelity)
    assert np.array_equal(a, b)
    assert np.all(np.isfinite(a))


@pytest.fixture()
def plant():
    p = Plant(PlantConfig())
    p.reset()
    return p


@pytest.mark.parametrize("state0, named", [
    ([0, 0, 0, 0, 20.5, 0, 0, 0], "max_speed = 20 m/s"),
    ([0, 0, 0, 0, 12, 12, 12, 0], "max_speed = 20 m/s"),  # |(u, v, w)| = 20.8
    ([0, 0, 0, 0, 0, 0, 0, -21], "max_rate = 20 rad/s"),
    ([8e3, 7e3, 0, 0, 0, 0, 0, 0], "max_distance = 10000 m"),
])
def test_a_start_beyond_the_divergence_limits_is_refused_at_reset(plant, state0, named):
    # The run would stop at its first step with "diverged"; the reset names the limit.
    with pytest.raises(PlantError, match=re.escape(named)):
        plant.reset(state0)


def test_a_start_within_the_limits_runs(plant):
    # Just inside each limit: reset and one step pass (the check is no tighter than the run's).
    s = plant.reset([0, 0, 0, 0, 19.9, 0, 0, 19.9])
    assert s.x[4] == pytest.approx(19.9) and s.x[7] == pytest.approx(19.9)
    plant.step(np.zeros(6), 0.01)


def test_nan_thrust_raises_a_clear_error(plant):
    with pytest.raises(PlantError, match=r"thrust\[3\] is nan"):
        plant.step([0, 0, np.nan, 0, 0, 0], 0.01)


def test_wrong_thrust_length_raises(plant):
    with pytest.raises(PlantError, match="6 entries"):
        plant.step([0, 0, 0], 0.01)


def test_dt_must_be_a_multiple_of_the_timestep(plant):
    with pytest.raises(PlantError, match="integer multiple"):
        plant.step(np.zeros(6), 0.003)


def test_divergence_stops_the_run(plant):
    plant.set_disturbance(force_ned=(1e6, 0, 0))
    with pytest.raises(PlantError, match="diverged"):
        for _ in range(100):
            plant.step(np.zeros(6), 0.01)


def test_mujoco_warning_becomes_plant_error(plant):
    # A state MuJoCo cannot integrate (|qvel| beyond its 1e10 limit) trips
    # dm_control's check_invalid_state, reported with the time.
    plant.set_state(np.array([0, 0, 0, 0, 1e11, 0, 0, 0]), 0.0)
    with pytest.raises(PlantError, match="invalid state.*BADQACC"):
        plant.step(np.zeros(6), 0.01)


@pytest.mark.parametrize("bad, field", [
    (dict(fidelity="cfd"), "fidelity"),
    (dict(current_ned=(0, 0, 4.0)), "current_ned"),
    (dict(timestep=0.5), "timestep"),
])
def test_bad_scene_config_names_the_field(bad, field):
    with pytest.raises(ValueError, match=field):
        Plant(PlantConfig(scene=SceneConfig(**bad)))


@pytest.mark.parametrize("make, message", [
    (lambda: SceneConfig(timestep="0.002"), "timestep must be a real number, got '0.002'"),
    (lambda: SceneConfig(fluid_added_mass="no"), "fluid_added_mass must be True or False, got 'no'"),
    (lambda: SceneConfig(current_ned=("a", 0, 0)), "current_ned must be a sequence of real numbers"),
    (lambda: PlantConfig(max_speed="x"), "max_speed must be a real number, got 'x'"),
    (lambda: PlantConfig(added_mass_iterations=True), "added_mass_iterations must be an integer, got True"),
    (lambda: LinkConfig(seed=True), "link seed must be an integer, got True"),
    (lambda: DockRunConfig(fmu=Path("x.fmu"), case=True), "case must be an integer, got True"),
    (lambda: DockRunConfig(fmu=Path("x.fmu"), duration=True), "duration must be a real number, got True"),
])
def test_a_field_of_the_wrong_type_is_named(make, message):
    # Before the range checks: numpy's TypeError for a string names no field, and True
    # passes as 1 where an int or a float is expected.
    with pytest.raises(ValueError, match=re.escape(message)):
        make().validate()


def test_numpy_numbers_are_numbers():
    DockRunConfig(fmu=Path("x.fmu"), case=np.int64(2), duration=np.float64(5), current_ned=np.zeros(3)).validate()
