"""The loop with a saturating amplifier: limits, the derivative kick, windup, oracles."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from robolab import Gains, Motor, ParameterError, Plant, SimulationError, Spec, design
from robolab.core.analysis import analyze
from robolab.core.response import loop_polys, plant_model
from robolab.core.saturation import simulate_saturated

WORKED = Plant(K_m=2.0, T_m=0.5)
SPEC = Spec(0.05, 1.0)
PD = design(WORKED, SPEC, "PD")
PID = design(WORKED, SPEC, "PID", extra_pole=20.0)
CTMS = Motor(J_m=3.2284e-6, J_l=0.0, r=1.0, B=3.5077e-6, R=4.0, L=2.75e-6, K_t=0.0274, K_b=0.0274)
LOOPS = [
    (WORKED, Gains(Kp=0.5249)),
    (WORKED, PD),
    (WORKED, PID),
    (CTMS, Gains(Kp=1.0)),
    (CTMS, design(CTMS, Spec(0.05, 0.1), "PID")),
]


@pytest.mark.parametrize(("system", "gains"), LOOPS)
def test_huge_limit_equals_the_linear_analysis(system, gains):
    """v_max = 1e12 V: the clipped loop is the linear one, kick included (kick="area")."""
    a = analyze(system, gains)
    s = simulate_saturated(system, gains, v_max=1e12, step=1.0, t=a.t, kick="area")
    assert np.abs(s.theta - a.y).max() <= 1e-8
    assert np.abs(s.e_m[1:] - a.voltage.e[1:]).max() <= 1e-7 * max(1.0, a.voltage.peak)
    assert not s.saturated[1:].any()


@pytest.mark.parametrize(("system", "gains"), LOOPS)
def test_dropped_kick_equals_derivative_on_the_measurement(system, gains):
    """kick="drop", huge limit: the loop with the derivative on theta, (K - K_D s) G/(1 + K G)."""
    a = analyze(system, gains)
    s = simulate_saturated(system, gains, v_max=1e12, t=a.t, kick="drop")
    model = plant_model(system, True)
    _, _, char, _ = loop_polys(model, gains)
    nk = np.trim_zeros(gains.num, "f")
    dk = np.array(gains.den)
    nk_no_d = np.polysub(nk, gains.Kd * np.polymul([1.0, 0.0], dk))
    num = np.polymul(np.trim_zeros(nk_no_d, "f"), model.num)
    ref = control.step_response(control.tf(list(num), list(char)), T=a.t).outputs
    assert np.abs(s.theta - ref).max() <= 1e-6 * max(1.0, float(np.abs(ref).max()))


@pytest.mark.parametrize("kick", ["sampled", "area", "drop"])
def test_windup(kick):
    """PID at 12 V overshoots more without anti-windup than with clamping."""
    plain = simulate_saturated(WORKED, PID, v_max=12.0, kick=kick)
    clamped = simulate_saturated(WORKED, PID, v_max=12.0, kick=kick, anti_windup=True)
    assert plain.theta.max() > clamped.theta.max() + 0.05
    assert plain.saturated.any() and clamped.saturated.any()


def test_limits_and_mask():
    """e_m stays within +/- v_max, the mask marks the limit, the PD kick saturates at t = 0."""
    s = simulate_saturated(WORKED, PD, v_max=5.0, step=1.0, kick="area")
    assert np.abs(s.e_m).max() <= 5.0
    assert s.saturated[0]
    assert np.all(np.abs(s.e_m[s.saturated]) == 5.0)
    assert np.all(np.abs(s.e_m[~s.saturated]) <= 5.0)
    assert s.kick_duration == pytest.approx(PD.Kd / 5.0)
    assert any("saturates the amplifier at t = 0" in w for w in s.warnings)


def test_speed_is_limited_by_the_amplifier():
    """P control, 1 V limit, 10 rad step: the motor never turns faster than K_m v_max."""
    s = simulate_saturated(WORKED, Gains(Kp=5.0), v_max=1.0, step=10.0)
    speed = np.diff(s.theta) / np.diff(s.t)
    assert speed.max() <= WORKED.K_m * 1.0 * (1 + 1e-9)
    assert s.theta[-1] == pytest.approx(10.0, rel=0.02)  # the default grid waits for it


def test_negative_step():
    """A step of -2 rad is the mirror image of +2 rad."""
    up = simulate_saturated(WORKED, PID, v_max=12.0, step=2.0, t_final=3.0, n_samples=500)
    down = simulate_saturated(WORKED, PID, v_max=12.0, step=-2.0, t_final=3.0, n_samples=500)
    assert np.allclose(down.theta, -up.theta, atol=1e-12)
    assert np.allclose(down.e_m, -up.e_m, atol=1e-9)


def _ode(plant: Plant, gains: Gains, v_max: float, step: float):
    """The clipped loop as an ODE for solve_ivp (reduced plant, kick dropped)."""
    km, tm = plant.K_m, plant.T_m

    def rhs(_t, x):
        theta, w, z = x
        u = gains.Kp * (step - theta) - gains.Kd * w + gains.Ki * z
        u = min(max(u, -v_max), v_max)
        return [w, (-w + km * u) / tm, step - theta]

    return rhs


@pytest.mark.parametrize("gains", [Gains(Kp=8.0), PD, PID])
def test_against_radau(gains):
    """Piecewise-exact stepping equals scipy Radau on the clipped ODE to 1e-5 of the step."""
    s = simulate_saturated(WORKED, gains, v_max=6.0, step=1.0, kick="drop", n_samples=4000)
    sol = solve_ivp(
        _ode(WORKED, gains, 6.0, 1.0),
        (0.0, s.t[-1]),
        [0.0, 0.0, 0.0],
        method="Radau",
        t_eval=s.t,
        rtol=1e-10,
        atol=1e-12,
        max_step=s.t[1],
    )
    assert sol.success
    assert np.abs(s.theta - sol.y[0]).max() <= 1e-5


def test_stiff_motor_runs_in_few_steps():
    """The CTMS motor (1.45e6 1/s electrical pole) saturates and settles on a 1000-point grid."""
    s = simulate_saturated(CTMS, Gains(Kp=1.0), v_max=0.5, step=1.0)
    assert s.t.size == 1000 and np.isfinite(s.theta).all()
    assert s.saturated[0] and not s.saturated[-100:].any()
    assert s.theta[-1] == pytest.approx(1.0, abs=0.02)


def test_divergence_raises_simulation_error():
    """Positive feedback with an enormous limit runs away: SimulationError, not a crash."""
    with pytest.raises(SimulationError, match=r"^the saturated simulation diverged at t = "):
        simulate_saturated(WORKED, Gains(Kp=-1.0), v_max=1e12, t_final=1e4, n_samples=200)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"v_max": 0.0}, "v_max must be a finite number in (0, 1e+12] V (got 0)"),
        ({"v_max": math.inf}, "v_max must be a finite number in (0, 1e+12] V (got inf)"),
        (
            {"v_max": 12.0, "step": 1e7},
            "step must be a finite number in [-1e+06, 1e+06] rad (got 1e+07)",
        ),
        ({"v_max": 12.0, "kick": "soft"}, "kick must be 'sampled', 'area' or 'drop' (got 'soft')"),
        ({"v_max": 12.0, "anti_windup": 1}, "anti_windup must be True or False (got 1)"),
        ({"v_max": 12.0, "full": None}, "full must be True or False (got None)"),
        ({"v_max": 12.0, "n_samples": 5}, "n_samples must be an integer in [10, 100000] (got 5)"),
        ({"v_max": 12.0, "t": [0.0, 0.1, 0.3]}, "t must be evenly spaced"),
        ({"v_max": 12.0, "t": [0.1, 0.2, 0.3]}, "t must start at 0 and increase"),
        ({"v_max": 12.0, "t": [0.0]}, "t must be a 1-D array of at least 2 times (got shape (1,))"),
    ],
)
def test_bad_options(kwargs, message):
    """Each bad option raises ParameterError with its exact message."""
    with pytest.raises(ParameterError) as info:
        simulate_saturated(WORKED, PID, **kwargs)
    assert str(info.value) == message


@settings(max_examples=40, deadline=None)
@given(
    kind=st.sampled_from(["P", "PD", "PID"]),
    kp=st.floats(-100.0, 1e4),
    kd=st.floats(-1.0, 10.0),
    ki=st.floats(-100.0, 1e4),
    v_max=st.floats(0.01, 1e6),
    step=st.floats(-100.0, 100.0),
    anti_windup=st.booleans(),
    kick=st.sampled_from(["sampled", "area", "drop"]),
    motor=st.booleans(),
)
def test_saturated_never_crashes(kind, kp, kd, ki, v_max, step, anti_windup, kick, motor):
    """Any loop and limit: a finite response inside +/- v_max, or a SimulationError."""
    g = Gains(kp, kd if kind != "P" else 0.0, ki if kind == "PID" else 0.0, controller=kind)
    system = CTMS if motor else WORKED
    try:
        s = simulate_saturated(
            system, g, v_max=v_max, step=step, anti_windup=anti_windup, kick=kick, n_samples=200
        )
    except SimulationError:
        return
    assert np.isfinite(s.theta).all() and np.abs(s.e_m).max() <= v_max


def test_sampled_kick_is_one_clipped_controller_sample():
    """kick="sampled": the kick lasts at most one sample; huge v_max gives the linear response."""
    s = simulate_saturated(WORKED, PD, v_max=5.0, step=1.0, sample_time=1e-3)
    assert s.kick_duration == pytest.approx(1e-3)
    assert s.warnings[0] == (
        "the derivative kick asks for 1500 V during the first 0.001 s controller sample; the "
        "amplifier delivers 5 V of it (0.005 of 1.5 V s)"
    )
    a = analyze(WORKED, PD)
    big = simulate_saturated(WORKED, PD, v_max=1e9, step=1.0, t=a.t)
    assert big.kick_duration == pytest.approx(PD.Kd / 1e9)
    assert np.max(np.abs(big.theta - a.y)) < 1e-6


def test_sampled_kick_keeps_the_worked_pid_sensible_at_12_volts():
    """The worked PID at 12 V with a 1 ms controller overshoots far less than kick="area"."""
    sampled = simulate_saturated(WORKED, PID, v_max=12.0, step=1.0)
    area = simulate_saturated(WORKED, PID, v_max=12.0, step=1.0, kick="area")
    assert sampled.theta.max() < area.theta.max()
    assert sampled.theta.max() < 2.0
