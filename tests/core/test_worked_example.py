"""The errata's worked example (K_m = 2, T_m = 0.5, M_p = 5 %, t_s = 1 s) and the CTMS motor,
reproduced by analyze() to the digits printed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robolab import Gains, Motor, Plant, Spec, design
from robolab.core.analysis import analyze
from robolab.core.specs import ideal_step

WORKED = Plant(K_m=2.0, T_m=0.5)
SPEC = Spec(0.05, 1.0)
CTMS = Motor(J_m=3.2284e-6, J_l=0.0, r=1.0, B=3.5077e-6, R=4.0, L=2.75e-6, K_t=0.0274, K_b=0.0274)


def pct(x: float) -> float:
    return 100.0 * x


def test_target_second_order():
    """Target 2nd order: 5.00 % overshoot and 1.034 s settling (errata table, first row)."""
    # The target system is the P loop whose K(s) G(s) = w_n^2 / (s (s + 2 zeta w_n)).
    zeta, wn = SPEC.zeta, SPEC.wn
    plant = Plant(K_m=1.0 / (2 * zeta * wn), T_m=1.0 / (2 * zeta * wn))
    a = analyze(plant, Gains(Kp=wn**2))
    assert f"{pct(a.metrics.overshoot):.2f}" == "5.00"
    assert f"{a.metrics.settling_time:.3f}" == "1.034"
    assert np.allclose(a.y, ideal_step(zeta, wn, a.t), atol=1e-12)


def test_pd_row():
    """PD: poles -4 +/- 4.1948j, zero -5.5993, 12.67 % (peak 0.461 s), 0.869 s."""
    a = analyze(WORKED, design(WORKED, SPEC, "PD"))
    assert sorted((round(p.real, 4), round(abs(p.imag), 4)) for p in a.poles) == [
        (-4.0, 4.1948),
        (-4.0, 4.1948),
    ]
    assert [round(z.real, 4) for z in a.zeros] == [-5.5993]
    m = a.metrics
    assert f"{pct(m.overshoot):.2f}" == "12.67"
    assert f"{m.peak_time:.3f}" == "0.461"
    assert f"{m.settling_time:.3f}" == "0.869"


def test_pid_row():
    """PID d = 20: poles -20, -4 +/- 4.1948j, zeros -3.723 +/- 3.462j, 15.19 %, 0.447 s."""
    a = analyze(WORKED, design(WORKED, SPEC, "PID", extra_pole=20.0))
    assert sorted((round(p.real, 4), round(abs(p.imag), 4)) for p in a.poles) == [
        (-20.0, 0.0),
        (-4.0, 4.1948),
        (-4.0, 4.1948),
    ]
    assert sorted((round(z.real, 3), round(z.imag, 3)) for z in a.zeros) == [
        (-3.723, -3.462),
        (-3.723, 3.462),
    ]
    assert f"{pct(a.metrics.overshoot):.2f}" == "15.19"
    assert f"{a.metrics.settling_time:.3f}" == "0.447"


def test_p_critically_damped_row():
    """P K_p = 1/(4 K_m T_m) = 0.25: double pole -1, 0 % overshoot, 5.834 s settling."""
    a = analyze(WORKED, Gains(Kp=0.25))
    assert np.allclose(a.poles, [-1.0, -1.0], atol=1e-7)
    assert a.metrics.overshoot == 0.0
    assert f"{a.metrics.settling_time:.3f}" == "5.834"


def test_p_tuned_for_overshoot_row():
    """P K_p = 0.5249 (the 5 % design): poles -1 +/- 1.0487j, 5.0 % overshoot, 4.137 s."""
    g = design(WORKED, SPEC, "P", p_match="zeta")
    a = analyze(WORKED, g)
    assert sorted((round(p.real, 4), round(abs(p.imag), 4)) for p in a.poles) == [
        (-1.0, 1.0487),
        (-1.0, 1.0487),
    ]
    for gains in (g, Gains(Kp=0.5249)):  # the designed gain and its printed rounding
        m = analyze(WORKED, gains).metrics
        assert f"{pct(m.overshoot):.1f}" == "5.0"
        assert f"{m.settling_time:.3f}" == "4.137"


def test_p_design_by_zeta_is_the_0_5249_row():
    """design(P, p_match='zeta') gives the K_p = 0.5249 row of the table."""
    g = design(WORKED, SPEC, "P", p_match="zeta")
    assert round(g.Kp, 4) == 0.5249


def test_ctms_full_model_unity_feedback():
    """CTMS motor, full model with L, Gains(Kp=1): 7.16 % overshoot, type-1 final value 1."""
    a = analyze(CTMS, Gains(Kp=1.0), full=True)
    assert a.full is True and a.stable
    assert f"{pct(a.metrics.overshoot):.2f}" == "7.16"
    assert a.metrics.final_value == 1.0 and a.metrics.steady_state_error == 0.0


def test_ctms_grid_follows_slow_dynamics():
    """The CTMS grid spans the ~0.13 s mechanical transient, not the 1.45e6 1/s pole's 1 us."""
    a = analyze(CTMS, Gains(Kp=1.0))
    fast = min(p.real for p in a.poles)
    assert fast < -1e6
    assert 0.1 < a.t[-1] < 0.5
    assert a.metrics.settling_time < 0.8 * a.t[-1]


def test_p_control_cannot_meet_1s_spec():
    """P control fixes zeta w_n = 1/(2 T_m) = 1: the 0.5249 loop settles in ~4 s, not 1 s."""
    a = analyze(WORKED, Gains(Kp=0.5249))
    assert all(math.isclose(p.real, -1.0 / (2 * WORKED.T_m)) for p in a.poles)
    assert a.metrics.settling_time > 4 * SPEC.settling_time


@pytest.mark.parametrize("controller", ["PD", "PID"])
def test_zero_raises_overshoot_above_spec(controller):
    """The PD / PID zeros raise the overshoot above the 5 % target (errata lessons)."""
    extra = {"extra_pole": 20.0} if controller == "PID" else {}
    a = analyze(WORKED, design(WORKED, SPEC, controller, **extra))
    assert a.metrics.overshoot > 0.12
