"""Fluid fidelity: MuJoCo's ellipsoid model against SPEC §2 steady speeds (15 %)."""

import pytest

from plant_mujoco import Plant, PlantConfig
from plant_mujoco.calibration import (
    CALIBRATION_FORCES, AXES, axis_drag_coefficients, fin_drag_coefficients, fit_fluidcoef, measure_steady_speeds,
    spec_speed,
)


@pytest.fixture(scope="module")
def speeds():
    return measure_steady_speeds(Plant(PlantConfig()), settle_time=8.0)


@pytest.mark.parametrize("axis", list(AXES))
@pytest.mark.parametrize("force", CALIBRATION_FORCES)
def test_steady_speed_within_15_percent(speeds, axis, force):
    # The brief's tolerance: the fluid plant differs from the controller's model on
    # purpose, but not by more than 15 % in steady speed. The worst cells sit at
    # 14-14.7 % (a quadratic-only drag cannot follow SPEC's linear term at 100 N, and
    # the tail fins' heave drag pulls the fit; README), so a hull made wider than tall
    # (e.g. 0.8 x 0.3 x 0.25 m: 28 % off in sway), fluid forces off (density 0: speeds
    # grow without bound), the fins' drag left out of the fit (heave ~17 % slow)
    # or a heave drag change of 1 % fails.
    ref = spec_speed(axis, force)
    assert speeds[(axis, force)] == pytest.approx(ref, rel=0.15)


def test_model_uses_the_fitted_coefficients():
    plant = Plant(PlantConfig())
    hull = tuple(plant.physics.named.model.geom_size["uuv/hull"])
    fit = fit_fluidcoef(hull, 1025.0, extra_drag=fin_drag_coefficients(plant.physics.model))
    used = plant.physics.named.model.geom_fluid["uuv/hull"][1:4]
    # 1e-4: the XML holds the fit rounded to 4 decimals.
    assert used == pytest.approx([fit.blunt, fit.slender, fit.angular], abs=1e-4)


def test_analytic_drag_matches_simulation(speeds):
    # The fit uses MuJoCo's documented drag formula; the simulated speed must agree
    # with sqrt(F / k) to 2 % (what is left is transient after 8 s and Kutta/Magnus = 0
    # on an axis), otherwise the fit is fitting the wrong formula.
    plant = Plant(PlantConfig())
    hull = tuple(plant.physics.named.model.geom_size["uuv/hull"])
    c = plant.physics.named.model.geom_fluid["uuv/hull"][1:3]
    k = axis_drag_coefficients(hull, c[0], c[1], 1025.0) + fin_drag_coefficients(plant.physics.model)
    for (axis, force), v in speeds.items():
        assert v == pytest.approx((force / k[AXES[axis]]) ** 0.5, rel=0.02)
