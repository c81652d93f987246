"""Motor and Plant: the corrected 176.1-176.8 and their validation."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from strategies import decade

from robolab import Motor, ParameterError, Plant, RobolabError

CTMS = dict(J_m=3.2284e-6, J_l=0.0, r=1.0, B=3.5077e-6, R=4.0, L=2.75e-6, K_t=0.0274, K_b=0.0274)


motors = st.builds(
    Motor,
    J_m=decade(1e-7, 1e-1),
    J_l=decade(1e-6, 10.0),
    r=st.floats(0.005, 1.0),
    B=decade(1e-8, 1e-1),
    R=decade(0.1, 50.0),
    L=decade(1e-6, 1e-1),
    K_t=decade(1e-3, 1.0),
    K_b=decade(1e-3, 1.0),
)


def test_effective_inertia_uses_r_as_link_over_motor_speed():
    """J = J_m + r^2 J_l (176.1) with r = link/motor speed, i.e. J_m + J_l/N^2."""
    m = Motor(J_m=1e-4, J_l=0.5, r=1 / 50, B=0, R=1, L=0, K_t=0.1, K_b=0.1)
    assert m.J == pytest.approx(1e-4 + 0.5 / 50**2, rel=1e-15)


def test_ctms_poles_match_the_published_values():
    """The CTMS motor has full-model poles at about -59.2 and -1.45e6 (issue 2)."""
    m = Motor(**CTMS)
    assert m.mechanical_pole.real == pytest.approx(-59.226, rel=1e-4)
    assert m.electrical_pole.real == pytest.approx(-1.4545e6, rel=1e-4)
    assert m.reduced_model_valid
    assert m.dominant_pole_ratio == pytest.approx(24558.2, rel=1e-4)


@settings(max_examples=60, deadline=None)
@given(motors)
def test_time_constant_and_gain_match_the_reduced_transfer_function(m: Motor):
    """T_m and K_m (corrected 176.5/176.6) equal python-control's L -> 0 limit of 176.3."""
    ref = control.tf([m.K_t], [m.J * m.R, m.R * m.B + m.K_t * m.K_b])
    assert m.K_m == pytest.approx(float(ref.dcgain()), rel=1e-12)
    assert -1.0 / m.T_m == pytest.approx(float(ref.poles()[0].real), rel=1e-12)
    red = m.velocity_tf(full=False)
    assert float(red.dcgain()) == pytest.approx(m.K_m, rel=1e-12)


@settings(max_examples=60, deadline=None)
@given(motors)
def test_full_velocity_model_matches_the_physics(m: Motor):
    """velocity_tf(full=True) is the state-space model of L di/dt, J dw/dt (errata physics)."""
    A = [[-m.R / m.L, -m.K_b / m.L], [m.K_t / m.J, -m.B / m.J]]
    ss = control.ss(A, [[1 / m.L], [0]], [[0, 1]], [[0]])
    ref = sorted(np.linalg.eigvals(np.array(A)), key=lambda p: abs(p.real))
    got = m.poles
    for a, b in zip(got, ref, strict=True):
        assert abs(a - b) <= 1e-9 * abs(b)
    assert float(m.velocity_tf().dcgain()) == pytest.approx(float(ss.dcgain()), rel=1e-9)


def test_electrical_pole_approximation_of_errata_176_7():
    """The fast pole is -R/L + K_t K_b/(J R) + O(L) (errata row 176.7)."""
    m = Motor(**CTMS)
    approx = -m.R / m.L + m.K_t * m.K_b / (m.J * m.R)
    assert m.electrical_pole.real == pytest.approx(approx, rel=1e-4)


def test_zero_inductance_gives_the_reduced_model_only():
    """With L = 0 there is one pole at -1/T_m, and the electrical pole is at -inf."""
    m = Motor(**{**CTMS, "L": 0.0})
    assert m.poles == pytest.approx((complex(-1 / m.T_m),))
    assert math.isinf(m.electrical_pole.real)
    assert m.dominant_pole_ratio == math.inf
    assert m.velocity_tf(full=True).poles() == pytest.approx(m.velocity_tf(full=False).poles())


def test_plant_is_km_over_s_tm_s_plus_1():
    """Plant.tf() is K_m / (s (T_m s + 1)) (176.8) and Motor.plant() carries K_m, T_m."""
    m = Motor(**CTMS)
    p = m.plant()
    assert (p.K_m, p.T_m) == (m.K_m, m.T_m)
    g = p.tf()
    s = 2.0j
    assert complex(g(s)) == pytest.approx(p.K_m / (s * (p.T_m * s + 1)), rel=1e-12)
    assert p.poles == (0.0, -1 / p.T_m)


def test_full_position_plant_has_the_integrator_and_both_motor_poles():
    """Motor.tf(full=True) has poles 0, mechanical and electrical."""
    m = Motor(**CTMS)
    poles = sorted(m.tf().poles(), key=lambda p: abs(p))
    assert abs(poles[0]) < 1e-9
    assert poles[1].real == pytest.approx(m.mechanical_pole.real, rel=1e-9)
    assert poles[2].real == pytest.approx(m.electrical_pole.real, rel=1e-9)


def test_strongly_coupled_motor_has_ratio_one_and_fails_the_rule():
    """A large inductance gives complex electrical-mechanical poles: ratio 1, 3x rule fails."""
    m = Motor(J_m=1e-2, J_l=0, r=1, B=0, R=1, L=1.0, K_t=1.0, K_b=1.0)
    assert m.poles[0].imag != 0
    assert m.dominant_pole_ratio == 1.0
    assert not m.reduced_model_valid


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("J_m", 0.0, "J_m must be a finite number in (0, 1e+09] kg m^2 (got 0)"),
        ("J_m", -1.0, "J_m must be a finite number in (0, 1e+09] kg m^2 (got -1)"),
        ("J_l", -1e-3, "J_l must be a finite number in [0, 1e+09] kg m^2 (got -0.001)"),
        ("r", 0.0, "r must be a finite number in (0, 1] (got 0)"),
        (
            "r",
            50.0,
            "r must be a finite number in (0, 1] (got 50); r is link speed / motor speed, "
            "so a 50:1 reduction gear is r = 0.02",
        ),
        ("B", math.nan, "B must be a finite number in [0, 1e+09] N m s/rad (got nan)"),
        ("R", math.inf, "R must be a finite number in (0, 1e+09] Ohm (got inf)"),
        ("L", -1.0, "L must be a finite number in [0, 1e+09] H (got -1)"),
        ("K_t", 1e12, "K_t must be a finite number in (0, 1e+09] N m/A (got 1e+12)"),
        ("K_b", "abc", "K_b must be a finite number in (0, 1e+09] V s/rad (got 'abc')"),
        ("K_b", None, "K_b must be a finite number in (0, 1e+09] V s/rad (got None)"),
    ],
)
def test_bad_motor_values_raise_with_the_field_and_range(field, value, message):
    """Every bad Motor value raises ParameterError whose message names the field and range."""
    with pytest.raises(ParameterError) as info:
        Motor(**{**CTMS, field: value})
    assert str(info.value) == message
    assert info.value.field == field
    assert isinstance(info.value, RobolabError) and isinstance(info.value, ValueError)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"K_m": 0, "T_m": 1}, "K_m must be a finite number in (0, 1e+09] rad/(V s) (got 0)"),
        ({"K_m": 1, "T_m": -2}, "T_m must be a finite number in (0, 1e+09] s (got -2)"),
        ({"K_m": 1, "T_m": math.nan}, "T_m must be a finite number in (0, 1e+09] s (got nan)"),
    ],
)
def test_bad_plant_values_raise(kwargs, message):
    """Plant validates K_m and T_m with the exact message."""
    with pytest.raises(ParameterError, match=None) as info:
        Plant(**kwargs)
    assert str(info.value) == message


def test_motor_is_frozen():
    """Motor is immutable: a session cannot change a motor another thread is analysing."""
    m = Motor(**CTMS)
    with pytest.raises(AttributeError):
        m.R = 5.0  # type: ignore[misc]


def test_extreme_motor_poles_need_no_overflowing_companion_matrix():
    """Admissible extreme constants give the poles without numpy warnings (stable formula)."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        m = Motor(J_m=1e-300, J_l=0, r=1, B=0, R=1e-10, L=1e-300, K_t=1e9, K_b=1e9)
        slow, fast = m.poles
        _ = m.dominant_pole_ratio
    assert slow.real < 0 and fast.real < 0
    assert slow.real == pytest.approx(-(m.R * m.B + m.K_t * m.K_b) / (m.J * m.R), rel=1e-9)
