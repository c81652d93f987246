"""analyze(): the Analysis contract, unstable and degenerate loops, options and their errors."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from strategies import decade

import robolab
from robolab import AnalysisError, Gains, Motor, ParameterError, Plant, Spec, design
from robolab.core import analysis as A
from robolab.core.analysis import analyze

WORKED = Plant(K_m=2.0, T_m=0.5)
SPEC = Spec(0.05, 1.0)
PID = design(WORKED, SPEC, "PID", extra_pole=20.0)
CTMS = Motor(J_m=3.2284e-6, J_l=0.0, r=1.0, B=3.5077e-6, R=4.0, L=2.75e-6, K_t=0.0274, K_b=0.0274)


def test_public_api_exports_analyze():
    """robolab.analyze and the result dataclasses are re-exported at the top level."""
    assert robolab.analyze is analyze
    for name in ("Analysis", "Locus", "StepMetrics", "Voltage", "Disturbance", "Asymptotes"):
        assert getattr(robolab, name) is getattr(A, name)


def test_analysis_is_frozen_data():
    """Analysis and its parts are frozen dataclasses with the contract's fields."""
    a = analyze(WORKED, PID)
    with pytest.raises(dataclasses.FrozenInstanceError):
        a.stable = False  # type: ignore[misc]
    names = {f.name for f in dataclasses.fields(a)}
    assert names >= {
        "gains",
        "full",
        "poles",
        "zeros",
        "stable",
        "locus",
        "t",
        "y",
        "metrics",
        "voltage",
        "disturbance",
        "warnings",
    }
    assert a.t.shape == a.y.shape == a.voltage.e.shape == (500,)
    assert a.voltage.t is a.t
    assert a.t[0] == 0.0 and (np.diff(a.t) > 0).all()
    assert a.warnings == ()


def test_options_change_the_grid():
    """n_samples, t_final and n_gains are honoured."""
    a = analyze(WORKED, PID, n_samples=123, t_final=2.5, n_gains=40)
    assert a.t.size == 123 and a.t[-1] == 2.5 and a.disturbance.t[-1] == 2.5
    assert 40 <= a.locus.gains.size <= 60


# -- unstable and degenerate loops -----------------------------------------------------------


def test_unstable_loop_does_not_raise():
    """K_p < 0: stable=False, nan metrics, a growing finite response and a warning."""
    a = analyze(WORKED, Gains(Kp=-1.0))
    assert a.stable is False
    m = a.metrics
    assert all(math.isnan(getattr(m, f.name)) for f in dataclasses.fields(m))
    assert math.isnan(a.disturbance.steady_state_error)
    assert np.isfinite(a.y).all()
    growth = np.abs(a.y[-1]) / np.abs(a.y[a.y.size // 2])
    assert 10 < np.abs(a.y).max() < 1e4 and growth > 5
    (w,) = a.warnings
    assert w.startswith("the closed loop is unstable (pole at ")
    assert w.endswith("the step metrics are undefined (nan) and the response grows without bound")


def test_unstable_with_derivative_gain():
    """PID with 1 + K_m K_D < 0 (a negative K_D) is unstable too, and analysed."""
    a = analyze(WORKED, Gains(Kp=1.0, Kd=-2.0, Ki=0.5))
    assert not a.stable and any(p.real > 0 for p in a.poles)
    assert np.isfinite(a.y).all() and np.isfinite(a.voltage.e).all()


def test_marginal_loop_warning():
    """PD with K_p = 0 leaves a pole at 0: marginally stable, metrics nan, a warning."""
    a = analyze(WORKED, Gains(Kp=0.0, Kd=1.0))
    assert not a.stable
    assert a.warnings[0].startswith("the closed loop is marginally stable (pole at 0 1/s")
    assert np.isfinite(a.y).all()


def test_no_feedback():
    """All gains zero: the loop is open, y = 0, and the student is told."""
    a = analyze(WORKED, Gains(Kp=0.0))
    assert not a.stable and np.all(a.y == 0.0)
    assert "all controller gains are zero: there is no feedback, the loop is open" in a.warnings
    assert a.locus.asymptotes is None


def test_not_settled_within_a_short_grid():
    """A t_final shorter than the transient: settling time nan and a warning saying so."""
    a = analyze(WORKED, PID, t_final=0.2)
    assert math.isnan(a.metrics.settling_time)
    assert any(
        w.startswith("the step response has not settled within 2 % of its final value by t = 0.2 s")
        for w in a.warnings
    )


def test_lightly_damped_loop_hits_the_sample_cap():
    """10 samples cap a lightly damped grid at 12 samples per period and say raise n_samples."""
    a = analyze(Plant(K_m=1.0, T_m=1.0), Gains(Kp=400.0), n_samples=10)
    assert any("raise n_samples" in w for w in a.warnings)
    w = max(abs(p.imag) for p in a.poles)
    assert a.t[-1] <= 9 * 2 * math.pi / (12 * w) * (1 + 1e-12)


def test_overflow_raises_analysis_error():
    """A non-finite response (an unstable loop over a huge t_final) raises AnalysisError."""
    with pytest.raises(AnalysisError, match=r"^the step response is not finite \(overflow\)"):
        analyze(WORKED, Gains(Kp=-1.0), t_final=1e6)


def test_cancelled_slow_pole_keeps_the_grid_short():
    """A slow pole cancelled by the PID zeros (s + 1)(s + 0.01) does not stretch the grid."""
    g = Gains(Kp=1.01, Kd=1.0, Ki=0.01)
    a = analyze(Plant(K_m=1.0, T_m=0.1), g)
    slow = min(abs(p.real) for p in a.poles)
    assert slow < 0.02
    assert a.t[-1] < 0.1 * 5 / slow
    assert not math.isnan(a.metrics.settling_time)


# -- disturbance and voltage -----------------------------------------------------------------


@settings(max_examples=50, deadline=None)
@given(km=decade(0.1, 10.0), tm=decade(0.01, 2.0), kp=decade(0.1, 100.0), kd=decade(0.001, 1.0))
def test_disturbance_error_p_pd_plant(km, tm, kp, kd):
    """Plant, P or PD: a unit input disturbance leaves theta(inf) = -1/K_p, whatever K_D."""
    for g in (Gains(Kp=kp), Gains(Kp=kp, Kd=kd)):
        a = analyze(Plant(km, tm), g)
        assert a.disturbance.steady_state_error == pytest.approx(-1.0 / kp, rel=1e-12)
        assert a.disturbance.unit == "V"


@pytest.mark.parametrize("full", [True, False])
def test_disturbance_error_motor(full):
    """Motor: a unit load torque leaves theta(inf) = -R/(K_t K_p) under P or PD, 0 under PID."""
    for g in (Gains(Kp=2.0), Gains(Kp=2.0, Kd=0.01)):
        a = analyze(CTMS, g, full=full)
        assert a.disturbance.steady_state_error == pytest.approx(
            -CTMS.R / (CTMS.K_t * 2.0), rel=1e-12
        )
        assert a.disturbance.unit == "N m"
        assert a.disturbance.y[-1] == pytest.approx(a.disturbance.steady_state_error, rel=0.03)
    g = design(CTMS, Spec(0.05, 0.1), "PID")
    a = analyze(CTMS, g, full=full)
    assert a.disturbance.steady_state_error == 0.0


def test_pid_rejects_the_disturbance():
    """PID: the disturbance response returns to 0 by the end of its grid."""
    a = analyze(WORKED, PID)
    d = a.disturbance
    assert d.steady_state_error == 0.0
    assert abs(d.y[-1]) < 0.02 * d.peak
    assert d.peak == pytest.approx(np.abs(d.y).max(), rel=1e-3) and 0 < d.peak_time < d.t[-1]


@settings(max_examples=50, deadline=None)
@given(km=decade(0.1, 10.0), tm=decade(0.01, 2.0), kp=decade(0.1, 100.0), kd=decade(0.001, 1.0))
def test_voltage_kick_and_initial_value(km, tm, kp, kd):
    """PD on a Plant: impulse K_D at t = 0, then e_m(0+) = K_p - K_D^2 K_m / T_m."""
    a = analyze(Plant(km, tm), Gains(Kp=kp, Kd=kd))
    assert a.voltage.impulse == kd
    assert a.voltage.e[0] == pytest.approx(kp - kd * kd * km / tm, rel=1e-9, abs=1e-9 * kp)


def test_voltage_full_motor_starts_at_kp():
    """Full motor: the kick goes into the current, not the speed, so e_m(0+) = K_p."""
    a = analyze(CTMS, Gains(Kp=3.0, Kd=0.01))
    assert a.voltage.e[0] == pytest.approx(3.0, rel=1e-9)


def test_full_flag():
    """Analysis.full: a Motor with full=True and L > 0; False for a Plant or full=False."""
    assert analyze(CTMS, Gains(Kp=1.0)).full is True
    assert analyze(CTMS, Gains(Kp=1.0), full=False).full is False
    assert analyze(WORKED, Gains(Kp=1.0), full=True).full is False
    no_l = dataclasses.replace(CTMS, L=0.0)
    assert analyze(no_l, Gains(Kp=1.0)).full is False


def test_reduced_motor_equals_its_plant():
    """A Motor analysed with full=False gives the step response of motor.plant()."""
    a = analyze(CTMS, Gains(Kp=1.0), full=False, t_final=0.2)
    b = analyze(CTMS.plant(), Gains(Kp=1.0), t_final=0.2)
    assert np.allclose(a.y, b.y, atol=1e-13)


# -- bad options: exact messages -------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"n_samples": 0}, "n_samples must be an integer in [10, 100000] (got 0)"),
        ({"n_samples": 2.5}, "n_samples must be an integer in [10, 100000] (got 2.5)"),
        ({"n_samples": True}, "n_samples must be an integer in [10, 100000] (got True)"),
        ({"n_samples": 200_000}, "n_samples must be an integer in [10, 100000] (got 200000)"),
        ({"n_gains": 5}, "n_gains must be an integer in [20, 100000] (got 5)"),
        ({"n_gains": "300"}, "n_gains must be an integer in [20, 100000] (got '300')"),
        ({"t_final": -1.0}, "t_final must be a finite number in (0, 1e+09] s (got -1)"),
        ({"t_final": math.nan}, "t_final must be a finite number in (0, 1e+09] s (got nan)"),
        ({"t_final": 0}, "t_final must be a finite number in (0, 1e+09] s (got 0)"),
        ({"full": "yes"}, "full must be True or False (got 'yes')"),
    ],
)
def test_bad_options_raise_parameter_error(kwargs, message):
    """Each bad option raises ParameterError with its exact message and field name."""
    with pytest.raises(ParameterError) as info:
        analyze(WORKED, PID, **kwargs)
    assert str(info.value) == message
    assert info.value.field == next(iter(kwargs))


def test_bad_inputs_raise_analysis_error():
    """A system or gains of the wrong type raise AnalysisError naming what was given."""
    with pytest.raises(AnalysisError) as info:
        analyze("motor", PID)  # type: ignore[arg-type]
    assert str(info.value) == "system must be a Plant or a Motor (got str)"
    with pytest.raises(AnalysisError) as info:
        analyze(WORKED, {"Kp": 1.0})  # type: ignore[arg-type]
    assert str(info.value) == "gains must be a Gains (got dict)"


def test_unknown_option_is_a_type_error():
    """Options are keyword-only and checked by name."""
    with pytest.raises(TypeError):
        analyze(WORKED, PID, samples=10)  # type: ignore[call-arg]


# -- robustness ------------------------------------------------------------------------------


@st.composite
def any_system(draw):
    """Plants and motors over the whole range the constructors accept, or close to it."""
    if draw(st.booleans()):
        return Plant(K_m=draw(decade(1e-6, 1e6)), T_m=draw(decade(1e-6, 1e6)))
    return Motor(
        J_m=draw(decade(1e-8, 1e2)),
        J_l=draw(st.one_of(st.just(0.0), decade(1e-8, 1e2))),
        r=draw(st.floats(1e-3, 1.0)),
        B=draw(st.one_of(st.just(0.0), decade(1e-8, 10.0))),
        R=draw(decade(1e-3, 1e3)),
        L=draw(st.one_of(st.just(0.0), decade(1e-8, 1.0))),
        K_t=draw(decade(1e-3, 10.0)),
        K_b=draw(decade(1e-3, 10.0)),
    )


signed_gain = st.one_of(st.just(0.0), decade(1e-6, 1e6), decade(1e-6, 1e6).map(lambda x: -x))


@settings(max_examples=300, deadline=None)
@given(
    system=any_system(),
    kind=st.sampled_from(["P", "PD", "PID"]),
    kp=signed_gain,
    kd=signed_gain,
    ki=signed_gain,
    full=st.booleans(),
)
def test_never_crashes(system, kind, kp, kd, ki, full):
    """Any valid loop gives finite arrays or a RobolabError, with no numpy warning."""
    import warnings

    g = Gains(kp, kd if kind != "P" else 0.0, ki if kind == "PID" else 0.0, controller=kind)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            a = analyze(system, g, full=full)
        except robolab.RobolabError:
            return
    assert np.isfinite(a.t).all() and np.isfinite(a.y).all()
    assert np.isfinite(a.voltage.e).all() and np.isfinite(a.disturbance.y).all()
    assert np.isfinite(a.locus.roots).all()
    if a.stable:
        assert math.isfinite(a.metrics.final_value) and math.isfinite(a.metrics.overshoot)


@pytest.mark.parametrize(
    ("plant", "gains"),
    [
        (Plant(K_m=1.0, T_m=1e-100), Gains(1.0)),  # |p|^4 overflowed in the Hermite bound
        (Plant(K_m=1.0, T_m=1e-80), Gains(1.0, 1.0, controller="PD")),
        (Plant(K_m=3753.0, T_m=1e-4), Gains(5e-324)),  # a residue's denominator underflowed
        (Plant(K_m=1.0, T_m=1e-80), Gains(1.0, 1.0, 1.0, controller="PID")),  # cubic P^3
        (CTMS, Gains(1000.0, 1e-300, controller="PD")),  # the locus start gain delta^m
    ],
)
def test_extreme_but_valid_loops_do_not_raise_python_errors(plant, gains):
    """Loops at the edge of float range analyse (or raise RobolabError), never OverflowError."""
    try:
        a = analyze(plant, gains)
    except robolab.RobolabError:
        return
    assert np.isfinite(a.y).all() and np.isfinite(a.voltage.e).all()
