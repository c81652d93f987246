"""design(): pole placement for P, PD, PID (176.18-176.48, corrected 176.33, errata PID)."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from strategies import decade, plants

from robolab import DesignError, Gains, Motor, ParameterError, Plant, Spec, design

WORKED = Plant(K_m=2.0, T_m=0.5)
SPEC = Spec(0.05, 1.0)


specs = st.builds(Spec, overshoot=st.floats(0.001, 0.6), settling_time=decade(1e-2, 10.0))


def closed_loop_poles(plant: Plant, gains: Gains) -> np.ndarray:
    """python-control's poles of K G / (1 + K G)."""
    return control.feedback(gains.tf() * plant.tf(), 1).poles()


def assert_same_roots(a, b, rel: float) -> None:
    a = sorted(np.asarray(a, complex), key=lambda z: (round(z.real, 6), z.imag))
    b = sorted(np.asarray(b, complex), key=lambda z: (round(z.real, 6), z.imag))
    assert len(a) == len(b)
    scale = max(abs(z) for z in b)
    for x, y in zip(a, b, strict=True):
        assert abs(x - y) <= rel * scale, (a, b)


def test_worked_example_gains():
    """PD K_p = 8.398998, K_D = 1.5; PID K_P = 48.399, K_D = 6.5, K_I = 167.980 (errata)."""
    pd = design(WORKED, SPEC, "PD")
    assert round(pd.Kp, 6) == 8.398998 and round(pd.Kd, 6) == 1.5
    pid = design(WORKED, SPEC, "PID", extra_pole=20.0)
    assert (round(pid.Kp, 3), round(pid.Kd, 3), round(pid.Ki, 3)) == (48.399, 6.5, 167.980)
    assert design(WORKED, SPEC, "PID").extra_pole == pytest.approx(20.0)  # default 5 zeta w_n


def test_worked_example_zeros():
    """PD zero at -5.5993; PID zeros at -3.723 +/- 3.462j (errata example)."""
    (z,) = design(WORKED, SPEC, "PD").zeros
    assert round(z.real, 4) == -5.5993
    zs = sorted(design(WORKED, SPEC, "PID", 20.0).zeros, key=lambda z: z.imag)
    assert [(round(z.real, 3), round(z.imag, 3)) for z in zs] == [(-3.723, -3.462), (-3.723, 3.462)]


def test_p_design_follows_176_22_and_176_23():
    """P: K_p = w_nd^2 T_m/K_m and zeta = 1/(2 w_nd T_m); p_match='zeta' gives 0.5249."""
    p = design(WORKED, SPEC, "P")
    assert p.Kp == pytest.approx(SPEC.wn**2 * 0.5 / 2.0, rel=1e-14)
    assert p.zeta_reached == pytest.approx(1 / (2 * SPEC.wn * 0.5), rel=1e-14)
    assert round(design(WORKED, SPEC, "P", p_match="zeta").Kp, 4) == 0.5249


def test_p_design_warns_the_settling_spec_is_unreachable():
    """P control fixes zeta w_n = 1/(2 T_m): a 1 s settling spec is unreachable for T_m = 0.5."""
    p = design(WORKED, SPEC, "P")
    assert p.warnings[0] == (
        "P control fixes zeta w_n = 1/(2 T_m) = 1 1/s; the spec needs 4 1/s, so a 1 s settling "
        "time is unreachable (about 4 s)"
    )


@settings(max_examples=100, deadline=None)
@given(plants, specs, st.sampled_from(["PD", "PID"]), st.floats(0.5, 20.0))
def test_pd_pid_place_the_target_poles(plant, spec, controller, d_factor):
    """Closed-loop poles (python-control oracle) equal the target poles to 1e-9 relative."""
    d = d_factor * spec.sigma if controller == "PID" else None
    try:
        g = design(plant, spec, controller, extra_pole=d)
    except DesignError:  # gains beyond +/-1e12 (tested in test_extreme_plants_...)
        assume(False)
    assume(g.feasible)
    assert_same_roots(closed_loop_poles(plant, g), g.target_poles, rel=1e-9)


@settings(max_examples=100, deadline=None)
@given(plants, specs)
def test_p_places_the_poles_it_reports(plant, spec):
    """P: python-control's closed-loop poles equal Gains.target_poles."""
    try:
        g = design(plant, spec, "P")
    except DesignError:  # gains beyond +/-1e12
        assume(False)
    assert_same_roots(closed_loop_poles(plant, g), g.target_poles, rel=1e-9)


def test_pd_zero_ratio_formula():
    """|zero|/(zeta w_n) = w_n T_m / [zeta (2 zeta w_n T_m - 1)] (errata PD locus row)."""
    g = design(WORKED, SPEC, "PD")
    (z,) = g.zeros
    zeta, wn, tm = SPEC.zeta, SPEC.wn, 0.5
    assert -z.real / (zeta * wn) == pytest.approx(wn * tm / (zeta * (2 * zeta * wn * tm - 1)))
    assert g.warnings == (
        "zero at -5.599 is only 1.40x as far left as the dominant poles (Re = -4); the 3x rule "
        "fails, so expect more overshoot than the spec",
    )


def test_pid_with_d_zero_gives_back_the_pd_gains():
    """The closed-form PID gains with d -> 0 reduce to the PD gains (errata)."""
    pd = design(WORKED, SPEC, "PD")
    pid = design(WORKED, SPEC, "PID", extra_pole=1e-12)
    assert pid.Kp == pytest.approx(pd.Kp, rel=1e-9)
    assert pid.Kd == pytest.approx(pd.Kd, rel=1e-9)
    assert pid.Ki == pytest.approx(0.0, abs=1e-9)


def test_pid_warns_about_complex_zeros():
    """The worked-example PID zeros are complex, contrary to the chapter's text."""
    g = design(WORKED, SPEC, "PID", 20.0)
    assert g.warnings[0] == (
        "the PID zeros are complex (K_P^2 < 4 K_D K_I), not on the real axis as the chapter's "
        "text says"
    )


def test_pd_needing_negative_kd_is_infeasible_with_reason():
    """A slow spec (2 zeta w_n T_m < 1) needs K_D < 0: reported infeasible, with the reason."""
    g = design(WORKED, Spec(0.05, 10.0), "PD")
    assert not g.feasible
    assert g.Kd < 0
    assert g.reason == (
        "K_D = -0.3 < 0: the spec asks for 2 zeta_d w_nd T_m = 0.4 < 1, i.e. less damping than "
        "the motor has open-loop; relax the spec or use P control"
    )


def test_pid_needing_negative_kd_is_infeasible_with_reason():
    """PID with T_m (2 zeta w_n + d) < 1 is infeasible and says to move d."""
    g = design(WORKED, Spec(0.05, 10.0), "PID", extra_pole=0.5)
    assert not g.feasible
    assert g.reason == (
        "K_D = -0.175 < 0: T_m (2 zeta_d w_nd + d) = 0.65 < 1; move the extra pole d further "
        "left or relax the spec"
    )


def test_design_accepts_a_motor():
    """design() on a Motor uses its reduced plant (the chapter designs on 176.8)."""
    m = Motor(J_m=1e-3, J_l=0.0, r=1.0, B=1e-4, R=2.0, L=1e-3, K_t=0.05, K_b=0.05)
    assert design(m, SPEC, "PD") == design(m.plant(), SPEC, "PD")


def test_gains_derive_the_controller():
    """Gains names its structure from the nonzero gains."""
    assert Gains(1.0).controller == "P"
    assert Gains(1.0, 0.5).controller == "PD"
    assert Gains(1.0, 0.5, 2.0).controller == "PID"
    assert Gains(1.0, controller="pid").controller == "PID"
    assert Gains(1.0, 0.0, 2.0).zeros == (complex(-2.0),)


@pytest.mark.parametrize(
    ("call", "error", "message"),
    [
        (
            lambda: design(WORKED, SPEC, "PI"),
            DesignError,
            "controller must be one of 'P', 'PD', 'PID' (got 'PI')",
        ),
        (
            lambda: design(WORKED, SPEC, "PID", extra_pole=0.0),
            ParameterError,
            "extra_pole must be a finite number in (0, 1e+09] 1/s (got 0)",
        ),
        (
            lambda: design(WORKED, SPEC, "PID", extra_pole=math.nan),
            ParameterError,
            "extra_pole must be a finite number in (0, 1e+09] 1/s (got nan)",
        ),
        (
            lambda: design(WORKED, SPEC, "PD", extra_pole=3.0),
            DesignError,
            "extra_pole is only used by a PID design",
        ),
        (
            lambda: design(WORKED, SPEC, "P", p_match="x"),
            DesignError,
            "p_match must be 'wn' or 'zeta' (got 'x')",
        ),
        (
            lambda: design("motor", SPEC, "P"),
            DesignError,
            "plant must be a Plant or a Motor (got str)",
        ),
        (lambda: design(WORKED, 0.05, "P"), DesignError, "spec must be a Spec (got float)"),
        (
            lambda: Gains(math.nan),
            ParameterError,
            "Kp must be a finite number in [-1e+12, 1e+12] (got nan)",
        ),
        (
            lambda: Gains(1.0, math.inf),
            ParameterError,
            "Kd must be a finite number in [-1e+12, 1e+12] (got inf)",
        ),
        (lambda: Gains(1.0, 1.0, controller="P"), DesignError, "a P controller has Kd = Ki = 0"),
        (lambda: Gains(1.0, 1.0, 1.0, controller="PD"), DesignError, "a PD controller has Ki = 0"),
    ],
)
def test_bad_design_requests_raise_with_exact_message(call, error, message):
    """Every bad design request raises the named error with its exact message."""
    with pytest.raises(error) as info:
        call()
    assert str(info.value) == message


def test_extreme_plants_raise_design_error_not_overflow():
    """Admissible but extreme plants give a DesignError, never OverflowError or LinAlgError."""
    with pytest.raises(DesignError) as info:
        design(Plant(1e-9, 1e9), Spec(0.05, 1e-6), "PID")
    assert str(info.value) == (
        "the design needs K_P = 1.94e+32, beyond +/-1e+12: the plant (K_m = 1e-09, T_m = 1e+09) "
        "or the spec is too extreme"
    )
    with pytest.raises(DesignError) as info:
        design(Plant(20.0, 4e-236), SPEC, "P")
    assert str(info.value) == (
        "the design overflows: the plant or spec is too extreme for pole placement "
        "(K_m = 20, T_m = 4e-236, w_nd = 5.8)"
    )


def test_denormal_derivative_gain_has_no_finite_zero():
    """A denormal K_D puts the PD zero at infinity instead of crashing np.roots."""
    assert Gains(1.0, 2e-309).zeros == ()
    assert Gains(0.0).zeros == ()


@settings(max_examples=200, deadline=None)
@given(
    kd=st.floats(1e-6, 1e6) | st.just(0.0),
    kp=st.floats(1e-6, 1e6) | st.just(0.0),
    ki=st.floats(1e-6, 1e6) | st.just(0.0),
    controller=st.sampled_from(["PD", "PID"]),
)
def test_zeros_match_python_control(kd: float, kp: float, ki: float, controller: str) -> None:
    """Gains.zeros (closed forms) equal python-control's zeros of K(s) on random gains."""
    assume(kd > 0.0 or kp > 0.0)
    g = Gains(controller=controller, Kp=kp, Kd=kd, Ki=ki if controller == "PID" else 0.0)
    want = control.tf(g.num, g.den).zeros()
    want = want[np.isfinite(want)]
    if len(want) == 0:
        assert g.zeros == ()
        return
    assert_same_roots(g.zeros, want, 1e-9)
