"""Responses and metrics: refinement between samples, the time grid, ZOH vs modal sums."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from robolab import Gains, Motor, Plant
from robolab.core import response as R
from robolab.core.locus import roots
from robolab.core.specs import ideal_settling_time, ideal_step

WORKED = Plant(K_m=2.0, T_m=0.5)
CTMS = Motor(J_m=3.2284e-6, J_l=0.0, r=1.0, B=3.5077e-6, R=4.0, L=2.75e-6, K_t=0.0274, K_b=0.0274)


def ideal_dy(zeta: float, wn: float, t: np.ndarray) -> np.ndarray:
    """Derivative of 176.39: the impulse response (w_n/sqrt(1-zeta^2)) e^(-zeta w_n t) sin."""
    wd = wn * math.sqrt(1 - zeta * zeta)
    return wn / math.sqrt(1 - zeta * zeta) * np.exp(-zeta * wn * t) * np.sin(wd * t)


@settings(max_examples=100, deadline=None)
@given(zeta=st.floats(0.2, 0.95), wn=st.floats(0.1, 100.0), n=st.integers(60, 400))
def test_hermite_metrics_of_the_second_order_target(zeta, wn, n):
    """Coarse-grid overshoot, peak and settling times match the 2nd-order closed forms."""
    ts_exact = ideal_settling_time(zeta, wn)
    t_peak = math.pi / (wn * math.sqrt(1 - zeta**2))
    t = np.linspace(0.0, 1.5 * max(ts_exact, t_peak), n)
    m = R.step_metrics(t, ideal_step(zeta, wn, t), ideal_dy(zeta, wn, t), 1.0)
    # Hermite's error in a value is ~ h^4 |y^(4)|/384 ~ (h w_n)^4/384; in a crossing time it
    # is that over the slope at the 2 % band (~ zeta w_n 0.02): bounds with a margin
    hw = t[1] * wn
    os_exact = math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    assert m.overshoot == pytest.approx(os_exact, abs=hw**4 / 50 + 1e-12)
    assert m.peak_time == pytest.approx(t_peak, rel=hw**3 / 5)
    assert m.settling_time == pytest.approx(ts_exact, rel=hw**4 / 5 + 1e-12)


def test_exact_polish_removes_grid_error():
    """With the modal sum as ``exact``, even 25 samples give metrics exact to 1e-12."""
    zeta, wn = 0.3, 7.0
    p = complex(-zeta * wn, wn * math.sqrt(1 - zeta * zeta))
    poles = [p, p.conjugate()]
    char = (1.0, 2 * zeta * wn, wn * wn)
    modes = R.modal_coefficients(poles, char, [(wn * wn,)])
    assert modes is not None and modes.poles.size == 1  # the pair is folded into one mode
    t = np.linspace(0.0, 2.0, 25)
    rows = R.modal_eval(modes, slice(0, 1), t)
    assert not R.hermite_is_exact(modes, 0, 2.0, 25)
    m = R.step_metrics(t, rows[0], rows[1], 1.0, R.modal_exact(modes, 0))
    assert m.overshoot == pytest.approx(
        math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)), abs=1e-13
    )
    assert m.peak_time == pytest.approx(math.pi / (wn * math.sqrt(1 - zeta**2)), rel=1e-12)
    assert m.settling_time == pytest.approx(ideal_settling_time(zeta, wn), rel=1e-10)


def test_settling_sees_an_excursion_between_samples():
    """A last band exit between two in-band samples still sets the settling time."""
    from scipy.optimize import brentq

    # zeta with its second extremum 2.1 % off the final value: a narrow last excursion
    zeta, wn = 0.524, 1.0
    wd = wn * math.sqrt(1 - zeta * zeta)
    t_p = 2 * math.pi / wd
    assert abs(ideal_step(zeta, wn, np.array([t_p]))[0] - 1) > 0.02

    def dev(x: float) -> float:
        return abs(ideal_step(zeta, wn, np.array([x]))[0] - 1.0) - 0.02

    t_zero = brentq(lambda x: ideal_step(zeta, wn, np.array([x]))[0] - 1.0, math.pi / wd, t_p)
    t_a = brentq(dev, t_zero, t_p)
    t_b = brentq(dev, t_p, t_p + math.pi / (2 * wd))
    assert t_b == pytest.approx(ideal_settling_time(zeta, wn), rel=1e-9)
    # a uniform grid with samples k h < t_a and (k + 1) h > t_b
    k = int(0.5 * t_a / (t_b - t_a))
    h = 0.5 * (t_b / (k + 1) + t_a / k)
    t = h * np.arange(int(1.5 * t_b / h) + 2)
    y = ideal_step(zeta, wn, t)
    assert (np.abs(y[[k, k + 1]] - 1.0) < 0.02).all()
    last_outside_sample = t[np.flatnonzero(np.abs(y - 1.0) >= 0.02)[-1]]
    assert last_outside_sample < t_a
    m = R.step_metrics(t, y, ideal_dy(zeta, wn, t), 1.0)
    assert m.settling_time == pytest.approx(t_b, rel=2e-3)


def test_crossing_helpers():
    """_crossing finds the first and the last root of a cubic in [0, 1]."""
    # (x - 0.2)(x - 0.5)(x - 0.9) = x^3 - 1.6 x^2 + 0.73 x - 0.09
    c = (-0.09, 0.73, -1.6, 1.0)
    assert R._crossing(c, 0.0, last=False) == pytest.approx(0.2, abs=1e-14)
    assert R._crossing(c, 0.0, last=True) == pytest.approx(0.9, abs=1e-14)
    assert R._crossing(c, 5.0, last=False) is None


# -- the time grid ---------------------------------------------------------------------------


def test_double_pole_grid_estimate():
    """A double pole at -s: the grid ends at 1.5 x 5.83/s, so settling lands at 2/3 of it."""
    poles = np.array([-2.0 + 0j, -2.0 + 0j])
    amps = R.mode_amplitudes(poles, (1.0, 4.0, 4.0), [(4.0,)])
    (t_end,), cap = R.choose_t_final(poles, amps, [1.0], 500)
    assert cap == math.inf
    assert t_end == pytest.approx(1.5 * 5.8339 / 2.0, rel=0.01)


def test_cancelled_pole_does_not_stretch_the_grid():
    """A slow pole cancelled by a zero (residue ~0) does not set the grid length."""
    # (s + 0.01 + 1e-6) over (s + 0.01)(s + 1)(s + 2): the 0.01 pole is nearly cancelled
    num = (1.0, 0.010001)
    char = tuple(np.poly([-0.01, -1.0, -2.0]))
    poles = roots(char)
    final = num[-1] / char[-1]
    modes = R.modal_coefficients(poles, char, [num])
    assert modes is not None
    (t_end,), _ = R.choose_t_final(modes.poles, np.abs(modes.coeffs).tolist(), [final], 500)
    amps = R.mode_amplitudes(poles, char, [num])
    (t_floor,), _ = R.choose_t_final(poles, amps, [final], 500)
    assert t_floor < 20.0
    assert t_end < 20.0  # the 0.01 1/s mode alone would need ~400 s


def test_unstable_grid_shows_growth_of_about_1e3():
    """An unstable pole at +0.5: the grid lasts ln(1e3)/0.5 s."""
    poles = np.array([0.5 + 0j, -3.0 + 0j])
    amps = R.mode_amplitudes(poles, (1.0, 2.5, -1.5), [(1.0,)])
    (t_end,), _ = R.choose_t_final(poles, amps, [1.0], 500)
    assert t_end == pytest.approx(math.log(R.GROWTH_SHOWN) / 0.5)


def test_oscillation_cap_keeps_12_samples_per_period():
    """A lightly damped pair: never fewer than 12 samples per period."""
    w = 50.0
    poles = np.array([complex(-0.01, w), complex(-0.01, -w)])
    char = (1.0, 0.02, 0.01**2 + w * w)
    amps = R.mode_amplitudes(poles, char, [(char[-1],)])
    (t_end,), cap = R.choose_t_final(poles, amps, [1.0], 100)
    assert t_end == cap == pytest.approx(99 * 2 * math.pi / (12 * w))


# -- models and the two sampling paths -------------------------------------------------------


def test_reduced_motor_model_is_the_plant_with_torque_input():
    """The reduced Motor model is the Plant's, with the load torque entering as (R/K_t) tau V."""
    m_red = R.plant_model(CTMS, False)
    m_pl = R.plant_model(CTMS.plant())
    assert np.array_equal(m_red.a, m_pl.a) and np.array_equal(m_red.b_u, m_pl.b_u)
    assert m_red.dist_num[0] == pytest.approx(m_pl.dist_num[0] * CTMS.R / CTMS.K_t)
    assert m_red.unit == "N m" and m_pl.unit == "V" and not m_red.full
    assert R.plant_model(CTMS, True).full


@settings(max_examples=60, deadline=None)
@given(
    km=st.floats(0.1, 10.0),
    tm=st.floats(0.05, 5.0),
    kind=st.sampled_from(["P", "PD", "PID"]),
    kp=st.floats(0.1, 50.0),
    kd=st.floats(0.01, 5.0),
    ki=st.floats(0.1, 50.0),
)
def test_zoh_and_modal_paths_agree(km, tm, kind, kp, kd, ki):
    """Exact ZOH samples of the state model equal the modal (partial-fraction) sums."""
    plant = Plant(km, tm)
    g = Gains(kp, kd if kind != "P" else 0.0, ki if kind == "PID" else 0.0, controller=kind)
    model = R.plant_model(plant)
    num, _, char, dnum = R.loop_polys(model, g)
    poles = roots(char)
    vnum = tuple(np.polymul(np.trim_zeros(g.num, "f"), model.den))
    modes = R.modal_coefficients(poles, char, [num, vnum, dnum])
    assume(modes is not None)
    t_end = 3.0
    t = np.linspace(0.0, t_end, 300)
    modal = R.modal_eval(modes, slice(0, 3), t)
    loop = R.loop_model(model, g)
    sim = R.simulate(loop, t_end, 300, ("ref", "dist"))
    nx = loop.a.shape[0]
    e = loop.c_e @ sim[:nx, :, 0] + loop.d_e
    scale = max(1.0, float(np.abs(modal).max()))
    growth = math.exp(max(0.0, max(p.real for p in poles)) * t_end)
    tol = 1e-9 * scale * growth
    assert np.abs(sim[0, :, 0] - modal[0]).max() <= tol
    assert np.abs(e - modal[1]).max() <= tol
    assert np.abs(sim[0, :, 1] - modal[2]).max() <= tol
    assert np.abs(sim[1, :, 0] - modal[3]).max() <= tol * max(1.0, float(np.abs(poles).max()))


def test_modal_refuses_repeated_and_zero_poles():
    """Repeated or zero poles make the residues blow up: the modal path steps aside."""
    assert R.modal_coefficients([-1.0, -1.0], (1.0, 2.0, 1.0), [(1.0,)]) is None
    assert R.modal_coefficients([0.0, -1.0], (1.0, 1.0, 0.0), [(1.0,)]) is None
    assert R.modal_coefficients([-1.0, -2.0], (1.0, 3.0, 2.0), [(1.0,)]) is not None


def test_settling_when_a_sample_lies_on_the_band_edge():
    """A sample on the 2 % edge to rounding still gives the crossing, not the sample before."""
    zeta, wn = 0.647754924832251, 16.75  # hypothesis found it: t[112] is t_s exactly
    ts_exact = ideal_settling_time(zeta, wn)
    t = np.linspace(0.0, 1.5 * ts_exact, 169)
    y = ideal_step(zeta, wn, t)
    assert abs(abs(y[112] - 1.0) - 0.02) < 1e-15
    m = R.step_metrics(t, y, ideal_dy(zeta, wn, t), 1.0)
    assert m.settling_time == pytest.approx(ts_exact, rel=1e-9)
