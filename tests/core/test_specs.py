"""Spec: corrected 176.15/176.16, their inverse, and the ideal target response."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robolab import ParameterError, Spec
from robolab.core.specs import ideal_settling_time, ideal_step


def test_worked_example_zeta_and_wn():
    """M_p = 5 %, t_s = 1 s gives zeta_d = 0.690107 and w_nd = 5.796205 (errata example)."""
    s = Spec(0.05, 1.0)
    assert round(s.zeta, 6) == 0.690107
    assert round(s.wn, 6) == 5.796205
    assert s.sigma == pytest.approx(4.0, rel=1e-14)
    assert round(s.wd, 6) == 4.194758


@settings(max_examples=200, deadline=None)
@given(st.floats(1e-6, 0.99), st.floats(1e-3, 1e3))
def test_zeta_inverts_the_overshoot_formula(m, ts):
    """exp(-zeta pi / sqrt(1 - zeta^2)) (176.13) gives back M; 4/(zeta w_n) gives back t_s."""
    s = Spec(m, ts)
    assert math.exp(-s.zeta * math.pi / math.sqrt(1 - s.zeta**2)) == pytest.approx(m, rel=1e-9)
    assert 4 / (s.zeta * s.wn) == pytest.approx(ts, rel=1e-12)
    back = Spec.from_zeta_wn(s.zeta, s.wn)
    assert back.overshoot == pytest.approx(m, rel=1e-9)
    assert back.settling_time == pytest.approx(ts, rel=1e-12)


def test_printed_176_15_is_wrong():
    """The printed ln(M)/sqrt(pi^2 + ln(2M)) is negative for M = 5 %: the corrected form is not."""
    m = 0.05
    printed = math.log(m) / math.sqrt(math.pi**2 + math.log(2 * m))
    assert printed < 0 < Spec(m, 1.0).zeta


def test_target_poles_solve_the_characteristic_equation():
    """Spec.poles are the roots of s^2 + 2 zeta w_n s + w_n^2 (176.17)."""
    s = Spec(0.1, 2.0)
    roots = np.roots(s.characteristic)
    assert sorted(roots, key=lambda z: z.imag) == pytest.approx(
        sorted(s.poles, key=lambda z: z.imag), rel=1e-12
    )


def test_ideal_step_matches_python_control():
    """176.39 equals python-control's step response of w_n^2/(s^2 + 2 zeta w_n s + w_n^2)."""
    zeta, wn = 0.4, 3.0
    t = np.linspace(0, 5, 400)
    _, y = control.step_response(control.tf([wn**2], [1, 2 * zeta * wn, wn**2]), T=t)
    assert np.max(np.abs(ideal_step(zeta, wn, t) - y)) < 1e-9


def test_four_over_zeta_wn_is_not_conservative():
    """At zeta = 0.69 the true 2 % settling is w_n t_s = 5.995 > 4/zeta = 5.797 (errata 176.14)."""
    assert ideal_settling_time(0.69, 1.0) == pytest.approx(5.995, abs=5e-4)
    assert 4 / 0.69 == pytest.approx(5.797, abs=5e-4)
    assert Spec(0.05, 1.0).true_settling_time == pytest.approx(1.034, abs=5e-4)


def test_ideal_settling_time_matches_step_info_on_a_fine_grid():
    """ideal_settling_time agrees with control.step_info (2 % of final value)."""
    zeta, wn = 0.3, 2.0
    sys = control.tf([wn**2], [1, 2 * zeta * wn, wn**2])
    info = control.step_info(sys, T=np.linspace(0, 20, 200001))
    assert ideal_settling_time(zeta, wn) == pytest.approx(info["SettlingTime"], abs=2e-4)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ((0.0, 1.0), "overshoot must be a finite number in (0, 1) (got 0)"),
        ((1.0, 1.0), "overshoot must be a finite number in (0, 1) (got 1)"),
        ((5.0, 1.0), "overshoot must be a finite number in (0, 1) (got 5)"),
        ((math.nan, 1.0), "overshoot must be a finite number in (0, 1) (got nan)"),
        ((0.05, 0.0), "settling_time must be a finite number in (0, 1e+06] s (got 0)"),
        ((0.05, -1.0), "settling_time must be a finite number in (0, 1e+06] s (got -1)"),
        ((0.05, math.inf), "settling_time must be a finite number in (0, 1e+06] s (got inf)"),
    ],
)
def test_bad_spec_raises_with_field_and_range(args, message):
    """Spec rejects overshoot outside (0, 1) and non-positive settling times by name."""
    with pytest.raises(ParameterError) as info:
        Spec(*args)
    assert str(info.value) == message


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ((1.0, 2.0), "zeta must be a finite number in (0, 1) (got 1)"),
        ((0.5, 0.0), "wn must be a finite number in (0, 1e+09] rad/s (got 0)"),
    ],
)
def test_bad_zeta_wn_raise(args, message):
    """Spec.from_zeta_wn names zeta or wn in its message."""
    with pytest.raises(ParameterError) as info:
        Spec.from_zeta_wn(*args)
    assert str(info.value) == message
