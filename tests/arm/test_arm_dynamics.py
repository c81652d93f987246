"""Drive model, effective inertia against the analytic 2R, model-error copies."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import robolab.arm as arm
from robolab import Motor
from robolab.errors import ParameterError

# planar_2r.urdf: link masses, COM distances from the joint, COM inertias about the axis
M1, C1, I1 = 3.1, 0.290323, 0.106256
M2, C2, I2 = 1.9, 0.231579, 0.0426053
L1 = 0.5


def _analytic_D(q2: float) -> np.ndarray:
    """Inertia matrix of a planar 2R arm (rotations about parallel axes)."""
    c = math.cos(q2)
    d11 = I1 + M1 * C1**2 + I2 + M2 * (L1**2 + C2**2 + 2 * L1 * C2 * c)
    d12 = I2 + M2 * (C2**2 + L1 * C2 * c)
    d22 = I2 + M2 * C2**2
    return np.array([[d11, d12], [d12, d22]])


@settings(max_examples=40, deadline=None)
@given(st.floats(-3, 3), st.floats(-2.8, 2.8), st.floats(1, 300), st.floats(1e-6, 1e-3))
def test_effective_inertia_matches_analytic_2r(q1, q2, N, J_m):
    """effective_inertia = D_ii(theta) of the analytic 2R plus N^2 J_m (176.1 at the joint)."""
    robot = arm.load_robot("planar_2r")
    drive = arm.Drive(gear_ratio=N, rotor_inertia=J_m)
    eff = arm.effective_inertia(robot, np.array([q1, q2]), drive)
    np.testing.assert_allclose(eff, np.diag(_analytic_D(q2)) + N**2 * J_m, rtol=1e-5)


def test_crba_of_2r_matches_analytic(planar):
    """pinocchio's D(theta) for planar_2r equals the textbook 2R inertia matrix."""
    for q2 in (-2.0, 0.0, 0.7, 2.5):
        D = pin.crba(planar.model, planar.data, np.array([0.4, q2]))
        D = np.triu(D) + np.triu(D, 1).T
        np.testing.assert_allclose(D, _analytic_D(q2), rtol=1e-5)


def test_low_gear_ratio_lets_the_configuration_matter(planar):
    """The shoulder's effective inertia varies more over configurations at low gear ratio."""
    spread = {}
    for N in (5.0, 50.0, 300.0):
        lo, hi = arm.inertia_range(planar, arm.Drive(gear_ratio=N, rotor_inertia=3e-5))
        spread[N] = hi[0] / lo[0]
        assert hi[1] / lo[1] == pytest.approx(1.0)  # D22 of a 2R does not depend on theta
    assert spread[5.0] > spread[50.0] > spread[300.0] > 1.0
    assert spread[5.0] > 2.4 and spread[300.0] < 1.3


def test_drive_reflected_quantities():
    """N^2 J_m, N^2 B_m, N^2 K_t K_b / R and N K_t / R of a drive."""
    d = arm.Drive(gear_ratio=50, rotor_inertia=2e-5, viscous_friction=1e-4, K_t=0.1, K_b=0.1, R=2)
    assert d.r == 0.02
    assert d.reflected_inertia == pytest.approx(0.05)
    assert d.reflected_friction == pytest.approx(0.25)
    assert d.back_emf_damping == pytest.approx(12.5)
    assert d.torque_per_volt == pytest.approx(2.5)


def test_drive_from_motor():
    """Drive.from_motor converts r = link/motor speed to N = 1/r and keeps the constants."""
    m = Motor(J_m=1e-4, J_l=0.5, r=0.01, B=2e-4, R=1.5, L=1e-3, K_t=0.07, K_b=0.07)
    d = arm.Drive.from_motor(m, effort_limit=30.0)
    assert d.gear_ratio == pytest.approx(100.0)
    assert (d.rotor_inertia, d.viscous_friction, d.K_t, d.K_b, d.R) == (1e-4, 2e-4, 0.07, 0.07, 1.5)
    assert d.effort_limit == 30.0


def test_motor_for_joint_is_the_single_joint_plant(planar):
    """motor_for_joint uses J_l = D_ii(theta): its J is the effective inertia over N^2."""
    d = arm.Drive(gear_ratio=40, rotor_inertia=4e-5)
    theta = np.array([0.1, 1.1])
    eff = arm.effective_inertia(planar, theta, d)
    for j in range(2):
        m = arm.motor_for_joint(planar, j, theta, d)
        assert m.J == pytest.approx(eff[j] / 40**2, rel=1e-12)
        assert m.r == pytest.approx(1 / 40) and m.L == 0.0


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (
            {"gear_ratio": 0.01},
            "gear_ratio must be a finite number in [1, 1e+09] (got 0.01); it is motor speed / "
            "link speed, so r = 0.01 is gear_ratio = 100",
        ),
        ({"gear_ratio": math.nan}, "gear_ratio must be a finite number in [1, 1e+09] (got nan)"),
        (
            {"rotor_inertia": -1.0},
            "rotor_inertia must be a finite number in [0, 1e+09] kg m^2 (got -1)",
        ),
        (
            {"viscous_friction": "a lot"},
            "viscous_friction must be a finite number in [0, 1e+09] N m s/rad (got 'a lot')",
        ),
        ({"effort_limit": 0.0}, "effort_limit must be a finite number in (0, 1e+09] N m (got 0)"),
        ({"R": 0.0}, "R must be a finite number in (0, 1e+09] Ohm (got 0)"),
        ({"voltage_limit": -5}, "voltage_limit must be a finite number in (0, 1e+09] V (got -5)"),
    ],
)
def test_drive_validation_messages(kwargs, message):
    """Bad drive parameters raise ParameterError with the exact message."""
    with pytest.raises(ParameterError) as exc:
        arm.Drive(**kwargs)
    assert str(exc.value) == message
    assert exc.value.field == next(iter(kwargs))


def test_drives_for_fills_effort_from_urdf(panda):
    """drives_for copies the URDF effort limits into drives that leave them None."""
    ds = arm.drives_for(panda)
    assert [d.effort_limit for d in ds] == [87.0] * 4 + [12.0] * 3
    ds = arm.drives_for(panda, arm.Drive(effort_limit=5.0))
    assert {d.effort_limit for d in ds} == {5.0}
    with pytest.raises(ParameterError) as exc:
        arm.drives_for(panda, [arm.Drive()] * 3)
    assert str(exc.value) == (
        "drives must be a Drive or 7 Drives, one per joint of 'panda' (got 3 items)"
    )


def test_model_error_scales_the_controller_copy(panda):
    """ModelError scales masses and inertias of a copy; the original model is untouched."""
    base = [panda.model.inertias[i].mass for i in range(1, panda.model.njoints)]
    err = arm.ModelError(inertia=10.0, payload=50.0)
    copy = err.apply(panda.model)
    masses = [copy.inertias[i].mass for i in range(1, copy.njoints)]
    np.testing.assert_allclose(masses[:-1], np.array(base[:-1]) * 1.1)
    assert masses[-1] == pytest.approx(base[-1] * 1.1 * 1.5)
    assert [panda.model.inertias[i].mass for i in range(1, panda.model.njoints)] == base
    assert arm.ModelError().exact and not err.exact


def test_model_error_validation():
    """A model error of -100 % (a massless model) or worse is refused."""
    with pytest.raises(ParameterError) as exc:
        arm.ModelError(inertia=-100)
    assert str(exc.value) == "inertia must be a finite number in (-100, 1000] % (got -100)"
