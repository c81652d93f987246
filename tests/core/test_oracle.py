"""analyze() against python-control and scipy as oracles, on random plants, specs, gains
and motors (hypothesis)."""

from __future__ import annotations

import math
import warnings

import control
import numpy as np
import pytest
import scipy.linalg
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import linear_sum_assignment
from strategies import decade, manual_gains, plants

from robolab import DesignError, Gains, Motor, Spec, design
from robolab.core.analysis import analyze
from robolab.core.response import expm, loop_polys, plant_model

SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


specs = st.builds(Spec, overshoot=st.floats(0.005, 0.4), settling_time=decade(1e-2, 10.0))
motors = st.builds(
    Motor,
    J_m=decade(1e-6, 1e-2),
    J_l=decade(1e-6, 1e-1),
    r=st.floats(0.01, 1.0),
    B=decade(1e-6, 1e-2),
    R=decade(0.1, 10.0),
    L=decade(1e-5, 1e-1),
    K_t=decade(1e-2, 1.0),
    K_b=decade(1e-2, 1.0),
)


@st.composite
def designed(draw, system_st):
    """(system, gains): a design for a random spec, controller and extra pole."""
    system = draw(system_st)
    spec = draw(specs)
    controller = draw(st.sampled_from(["P", "PD", "PID"]))
    extra = {"extra_pole": spec.sigma * draw(st.floats(1.0, 10.0))} if controller == "PID" else {}
    try:
        g = design(system, spec, controller, **extra)
    except DesignError:  # gains beyond the 1e12 limit: not a loop to compare
        assume(False)
    assume(g.feasible)
    return system, g


def loops(system_st):
    """(system, gains) from a design or from manual gains."""
    return st.one_of(designed(system_st), st.tuples(system_st, manual_gains()))


def ctl_plant(system, full: bool = True):
    return system.tf(full) if isinstance(system, Motor) else system.tf()


def assert_same_roots(ours, ref, rel: float) -> None:
    """Pair the roots optimally; each must agree to rel of its own size (or of the set)."""
    ours, ref = np.asarray(ours, complex), np.asarray(ref, complex)
    assert ours.size == ref.size
    cost = np.abs(ours[:, None] - ref[None, :])
    i, j = linear_sum_assignment(cost)
    scale = np.maximum(np.abs(ref[j]), 1e-300)
    assert np.all(cost[i, j] <= rel * scale), (ours, ref)


def well_separated(poles, rel: float = 1e-4) -> bool:
    p = np.asarray(poles, complex)
    return all(
        abs(p[i] - p[j]) > rel * max(abs(p[i]), abs(p[j])) for i in range(p.size) for j in range(i)
    )


# -- poles -----------------------------------------------------------------------------------


@SETTINGS
@given(loops(plants))
def test_poles_equal_control_feedback_plant(loop):
    """Closed-loop poles of a Plant loop equal control.feedback(K G, 1).poles() to 1e-9."""
    plant, g = loop
    a = analyze(plant, g)
    ref = control.feedback(g.tf() * plant.tf(), 1).poles()
    assume(well_separated(ref))  # a double pole is only defined to ~sqrt(eps)
    assert_same_roots(a.poles, ref, 1e-9)


@SETTINGS
@given(loops(motors), st.booleans())
def test_poles_equal_control_feedback_motor(loop, full):
    """... and of a Motor loop, full model with L or reduced."""
    motor, g = loop
    a = analyze(motor, g, full=full)
    ref = control.feedback(g.tf() * motor.tf(full), 1).poles()
    assume(well_separated(ref))
    assert_same_roots(a.poles, ref, 1e-9)
    assert a.full is (full and motor.L > 0)


# -- time responses --------------------------------------------------------------------------


def stiffness(poles) -> float:
    mags = np.abs(np.asarray(poles, complex))
    return float(mags.max() / max(mags.min(), 1e-300))


def _check_step(system, g: Gains, full: bool) -> None:
    a = analyze(system, g, full=full)
    # python-control's own step response drifts by ~eps x stiffness (2e-6 at a pole ratio
    # of 8e9, see test_stiff_step_response_is_exact), so it is an oracle up to 1e6
    assume(stiffness(a.poles) <= 1e6)
    closed = control.feedback(g.tf() * ctl_plant(system, full), 1)
    ref = control.step_response(closed, T=a.t).outputs
    scale = max(1.0, float(np.abs(ref).max()))
    assert np.abs(a.y - ref).max() <= 1e-6 * scale


@SETTINGS
@given(loops(plants))
def test_step_response_equals_control_plant(loop):
    """The unit-step response equals control.step_response on the same grid to 1e-6."""
    _check_step(*loop, full=False)


@SETTINGS
@given(designed(motors), st.booleans())
def test_step_response_equals_control_motor(loop, full):
    """... for designed Motor loops, full and reduced model."""
    _check_step(*loop, full=full)


def exact_step(system, gains: Gains, t: np.ndarray, full: bool = True) -> np.ndarray:
    """Unit-step response from mpmath partial fractions at 50 digits (distinct poles)."""
    import mpmath

    mpmath.mp.dps = 50
    num, _, char, _ = loop_polys(plant_model(system, full), gains)
    # Coefficients in ascending powers (mpmath 1.4 deprecates the descending order).
    n_ = [mpmath.mpf(c) for c in reversed(num)]
    p_ = [mpmath.mpf(c) for c in reversed(char)]
    rts = mpmath.polyroots(p_, maxsteps=500, extraprec=500, asc=True)
    dp = [c * i for i, c in enumerate(p_)][1:]
    res = [mpmath.polyval(n_, r, asc=True) / (r * mpmath.polyval(dp, r, asc=True)) for r in rts]
    final = mpmath.polyval(n_, 0, asc=True) / mpmath.polyval(p_, 0, asc=True)
    return np.array(
        [
            float(
                mpmath.re(
                    final
                    + sum(c * mpmath.exp(r * mpmath.mpf(x)) for c, r in zip(res, rts, strict=True))
                )
            )
            for x in t
        ]
    )


def test_stiff_step_response_is_exact():
    """Poles 8e-5 and 6.5e5 1/s apart: the step response equals the exact one to 1e-12."""
    motor = Motor(J_m=1e-6, J_l=1e-5, r=0.125, B=1e-3, R=1.0, L=1e-5, K_t=1.0, K_b=0.75)
    g = Gains(Kp=6.0725815157960066e-05)
    a = analyze(motor, g)
    assert stiffness(a.poles) > 1e9
    idx = np.arange(0, a.t.size, 25)
    assert np.abs(a.y[idx] - exact_step(motor, g, a.t[idx])).max() <= 1e-12


@settings(max_examples=20, deadline=None)
@given(designed(motors))
def test_motor_step_response_equals_exact(loop):
    """Designed Motor loops of any stiffness equal the 50-digit partial fractions to 1e-9."""
    motor, g = loop
    a = analyze(motor, g)
    assume(well_separated(a.poles, 1e-3))
    idx = np.arange(0, a.t.size, 50)
    ref = exact_step(motor, g, a.t[idx])
    assert np.abs(a.y[idx] - ref).max() <= 1e-9 * max(1.0, float(np.abs(ref).max()))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(loops(plants))
def test_voltage_equals_control(loop):
    """Voltage: impulse = K_D, regular part = step response of K/(1 + K G) - K_D s (176.11)."""
    plant, g = loop
    a = analyze(plant, g)
    assert a.voltage.impulse == g.Kd
    # K/(1 + K G) = N_K D_G / P; minus K_D s it is (N_K D_G - K_D s P) / P, built from exact
    # polynomial products (python-control's tf subtraction of the two is badly conditioned)
    _, _, char, _ = loop_polys(plant_model(plant), g)
    nv = np.polysub(
        np.polymul(np.trim_zeros(g.num, "f"), plant.den), g.Kd * np.polymul([1, 0], char)
    )
    tv = control.tf(list(np.trim_zeros(nv, "f")) or [0.0], list(char))
    ref = control.step_response(tv, T=a.voltage.t).outputs
    scale = max(1.0, float(np.abs(ref).max()))
    assert np.abs(a.voltage.e - ref).max() <= 1e-6 * scale
    # the reference grid must resolve the fastest mode too (stiff loops peak early)
    t_end = float(a.voltage.t[-1])
    t_fast = min(t_end, 20.0 / float(np.abs(np.asarray(a.poles)).max()))
    peak = max(
        np.abs(control.step_response(tv, T=np.linspace(0.0, t1, n)).outputs).max()
        for t1, n in ((t_end, 50_001), (t_fast, 20_001))
    )
    assert a.voltage.peak == pytest.approx(peak, rel=1e-5)


@SETTINGS
@given(loops(plants))
def test_disturbance_equals_control(loop):
    """Disturbance: the angle equals the step response of G_d D_K / (D_K D_G + N_K N_G)."""
    plant, g = loop
    a = analyze(plant, g)
    _, _, char, dnum = loop_polys(plant_model(plant), g)
    ref = control.step_response(control.tf(list(dnum), list(char)), T=a.disturbance.t).outputs
    scale = max(1e-12, float(np.abs(ref).max()))
    assert np.abs(a.disturbance.y - ref).max() <= 1e-6 * scale


# -- metrics ---------------------------------------------------------------------------------


def band_is_tangent(y: np.ndarray, final: float) -> bool:
    """A local extremum of |y/final - 1| within 1e-4 of the 2 % band makes the settling
    time jump between neighbouring inputs: not a fair comparison."""
    dev = np.abs(y / final - 1.0)
    mid = dev[1:-1]
    peaks = mid[(mid >= dev[:-2]) & (mid >= dev[2:])]
    return bool(np.any(np.abs(peaks - 0.02) < 1e-4))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(designed(plants))
def test_metrics_equal_step_info_on_a_fine_grid(loop):
    """Overshoot and settling time equal control.step_info on a 100001-point grid to 1e-3."""
    plant, g = loop
    a = analyze(plant, g)
    assume(a.stable and not math.isnan(a.metrics.settling_time))
    closed = control.feedback(g.tf() * plant.tf(), 1)
    fine = np.linspace(0.0, a.t[-1], 100_001)
    y = control.step_response(closed, T=fine).outputs
    assume(not band_is_tangent(y, a.metrics.final_value))
    info = control.step_info(y, T=fine, yfinal=a.metrics.final_value)
    m = a.metrics
    assert 100 * m.overshoot == pytest.approx(info["Overshoot"], rel=1e-3, abs=1e-4)
    assert m.settling_time == pytest.approx(info["SettlingTime"], rel=1e-3)
    assert m.peak == pytest.approx(info["Peak"], rel=1e-5)
    assert m.peak_time == pytest.approx(info["PeakTime"], rel=1e-3, abs=2 * fine[1])
    assert m.rise_time == pytest.approx(info["RiseTime"], rel=1e-3, abs=2 * fine[1])


# -- building blocks -------------------------------------------------------------------------


@settings(max_examples=200, deadline=None)
@given(
    entries=st.lists(st.floats(-1, 1), min_size=25, max_size=25),
    scale=decade(1e-6, 1e4),
)
def test_expm_equals_scipy(entries, scale):
    """The numpy-only expm equals scipy.linalg.expm to 1e-10 relative."""
    a = np.array(entries).reshape(5, 5) * scale
    with np.errstate(over="ignore", invalid="ignore"):  # overflowing cases are assumed away
        ref = scipy.linalg.expm(a)
    assume(np.isfinite(ref).all() and np.abs(ref).max() < 1e200)
    assert np.abs(expm(a) - ref).max() <= 1e-10 * np.abs(ref).max()


def test_expm_of_a_huge_matrix_scales_before_forming_powers():
    """exp(-1e60 I) is 0, without warnings, though (1e60)^6 overflows unscaled."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert np.array_equal(expm(-1e60 * np.eye(3)), np.zeros((3, 3)))


def test_expm_does_not_over_scale_a_nilpotent_matrix():
    """A nilpotent A with a large norm keeps 1e-10 accuracy (Al-Mohy-Higham scaling)."""
    a = np.zeros((5, 5))
    a[3, 4] = a[4, 2] = 1e4  # A^3 = 0, exp(A) = I + A + A^2/2; the 2005 rule squared 11 times
    exact = np.eye(5) + a + a @ a / 2
    assert np.abs(expm(a) - exact).max() <= 1e-10 * np.abs(exact).max()


@settings(max_examples=100, deadline=None)
@given(st.one_of(plants, motors), st.booleans(), st.floats(-3, 3), st.floats(0.1, 3))
def test_state_model_realises_the_transfer_functions(system, full, re, im):
    """C (sI - A)^-1 b_u = num/den and C (sI - A)^-1 b_d = disturbance num/den at any s."""
    m = plant_model(system, full)
    poles = np.linalg.eigvals(m.a)
    s = complex(re, im) * max(1.0, float(np.abs(poles).max()))
    resolvent = np.linalg.solve(s * np.eye(m.a.shape[0]) - m.a, np.eye(m.a.shape[0]))
    g_ss = (resolvent @ m.b_u)[0]
    d_ss = (resolvent @ m.b_d)[0]
    den = np.polyval(m.den, s)
    assert g_ss == pytest.approx(np.polyval(m.num, s) / den, rel=1e-7)
    assert d_ss == pytest.approx(np.polyval(m.dist_num, s) / den, rel=1e-7)
