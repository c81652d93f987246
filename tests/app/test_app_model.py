"""compute(): panel values -> Frame, errors routed to their panel, plot data as promised."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import robolab as rl
from robolab.app import plots
from robolab.app.model import DEFAULTS, MOTOR_FIELDS, compute, inputs_from_preset, parse_number
from robolab.app.presets import PRESETS


def values(**changes: Any) -> dict[str, Any]:
    """DEFAULTS with ``changes``."""
    return {**DEFAULTS, **changes}


def motor_of(v: dict[str, Any]) -> rl.Motor:
    """The Motor the panel values describe (independent of compute)."""
    return rl.Motor(**{k: float(v[k]) for k in MOTOR_FIELDS})


def test_presets_give_the_documented_constants() -> None:
    """Handbook preset: K_m = 2, T_m = 0.5; QUBE disk J = m r^2 / 2; CTMS as published."""
    hb = PRESETS[0].motor
    assert hb.K_m == 2.0
    assert hb.T_m == 0.5
    ctms = PRESETS[1].motor
    assert (ctms.J, ctms.B, ctms.K_t, ctms.K_b, ctms.R, ctms.L) == (
        3.2284e-6,
        3.5077e-6,
        0.0274,
        0.0274,
        4.0,
        2.75e-6,
    )
    q = PRESETS[2].motor
    assert q.J_l == pytest.approx(0.053 * 0.0248**2 / 2, rel=1e-15)
    assert (q.R, q.K_t, q.K_b, q.J_m, q.L) == (8.4, 0.042, 0.042, 4.0e-6, 1.16e-3)


def test_default_frame_is_the_pd_design_of_the_worked_example() -> None:
    """The first frame analyses design(motor, 5 %, 1 s, PD): K_p = 8.399, K_D = 1.5."""
    f = compute(values())
    assert f.ok, f.errors
    expected = rl.design(motor_of(DEFAULTS), rl.Spec(0.05, 1.0), "PD")
    assert f.gains is not None
    assert (f.gains.Kp, f.gains.Kd) == (expected.Kp, expected.Kd)
    assert f.gains.Kp == pytest.approx(8.398998, rel=1e-6)  # errata worked example
    assert f.gains.Kd == pytest.approx(1.5, rel=1e-12)
    assert f.gain_text == {"Kp": "8.399", "Kd": "1.5", "Ki": "0"}
    assert f.stable and f.step is not None and f.locus is not None


def test_manual_gains_are_used_as_typed() -> None:
    """In manual mode the typed K_p, K_D (strings) become the analysed gains."""
    f = compute(values(gain_mode="manual", controller="PD", Kp="3.5", Kd="0.25"))
    assert f.gains is not None
    assert (f.gains.Kp, f.gains.Kd, f.gains.Ki) == (3.5, 0.25, 0.0)
    assert f.gain_text == {}


def test_pid_extra_pole_is_the_ratio_times_sigma() -> None:
    """PID from specs places the extra pole at d = ratio * zeta_d w_nd (176.48)."""
    f = compute(values(controller="PID", d_ratio=2.5))
    spec = rl.Spec(0.05, 1.0)
    assert f.gains is not None and f.gains.extra_pole == pytest.approx(2.5 * spec.sigma)
    assert any("extra pole" in w and "3x rule" in w for w in f.gains.warnings)
    assert "extra pole" in f.result_md


@pytest.mark.parametrize(
    ("field", "text", "panel", "message"),
    [
        ("J_m", "0", "motor", "J_m must be a finite number in (0, 1e+09] kg m^2 (got 0)"),
        ("R", "-1", "motor", "R must be a finite number in (0, 1e+09] Ohm (got -1)"),
        ("K_t", "nan", "motor", "K_t must be a finite number in (0, 1e+09] N m/A (got nan)"),
        ("L", "abc", "motor", "L must be a finite number in [0, 1e+09] H (got 'abc')"),
        ("B", "1e400", "motor", "B must be a finite number in [0, 1e+09] N m s/rad (got inf)"),
        ("K_b", "1e300", "motor", "K_b must be a finite number in (0, 1e+09] V s/rad (got 1e+300)"),
        ("r", "0", "motor", "r must be a finite number in (0, 1] (got 0)"),
        (
            "settling_time",
            "0",
            "specs",
            "settling_time must be a finite number in [1e-06, 1e+06] s (got 0)",
        ),
        ("overshoot_pct", 0.0, "specs", "overshoot must be a finite number in (0, 60] % (got 0)"),
        (
            "overshoot_pct",
            math.nan,
            "specs",
            "overshoot must be a finite number in (0, 60] % (got nan)",
        ),
        ("V_max", "-12", "simulation", "V_max must be a finite number in (0, 1e+06] V (got -12)"),
        ("step", "", "simulation", "step must be a finite number in (0, 1000] rad (got '')"),
    ],
)
def test_bad_values_become_a_message_in_their_panel(
    field: str, text: Any, panel: str, message: str
) -> None:
    """Zero, negative, NaN, huge and non-numbers give the exact message in the right panel."""
    f = compute(values(**{field: text}))
    assert f.errors == {panel: message}
    if panel in ("motor", "specs"):
        assert f.analysis is None and f.step is None and f.locus is None


def test_bad_manual_gain_and_bad_extra_pole_ratio() -> None:
    """Manual K_p text and a NaN PID pole ratio are refused in the Controller panel."""
    f = compute(values(gain_mode="manual", Kp="x"))
    assert f.errors == {
        "controller": "Kp must be a finite number in [-1e+12, 1e+12] V/rad (got 'x')"
    }
    f = compute(values(controller="PID", d_ratio=math.nan))
    assert f.errors == {
        "controller": "extra pole ratio must be a finite number in [0.5, 20] (got nan)"
    }


def test_unstable_design_keeps_time_plots_but_explains() -> None:
    """A negative manual K_p is analysed: locus shown, time plots withheld, warning first."""
    f = compute(values(gain_mode="manual", controller="PD", Kp="-2", Kd="0.5"))
    assert f.analysis is not None and not f.stable
    assert f.step is None and f.voltage is None and f.link_angle is None
    assert f.locus is not None
    assert "unstable loop" in f.result_md
    rows = [line for line in f.result_md.splitlines() if line.startswith("| ")]
    assert sum("✗ not met" in row for row in rows) == 2


def test_result_marks_met_and_not_met_against_the_spec() -> None:
    """PD on the worked example overshoots 12.7 % > 5 % (not met) but settles in time (met)."""
    f = compute(values())
    a = f.analysis
    assert a is not None
    assert a.metrics.overshoot > 0.05
    row_os = next(line for line in f.result_md.splitlines() if line.startswith("| overshoot"))
    row_ts = next(line for line in f.result_md.splitlines() if line.startswith("| 2 % settling"))
    assert "✗ not met" in row_os
    assert "✓ met" in row_ts


def test_step_plot_series_match_the_analysis_and_the_ideal_target() -> None:
    """x is sorted; the response is the analysis' y; the target is 176.39 with zeta_d, w_nd."""
    f = compute(values())
    a, spec = f.analysis, f.spec
    assert a is not None and spec is not None and f.step is not None
    t, sat, y, target, limit, up, down, peak, sett = f.step.data
    assert np.all(np.diff(t) > 0)
    assert len({arr.size for arr in f.step.data}) == 1
    assert t.size <= plots.MAX_PLOT_POINTS + 2
    np.testing.assert_allclose(y, np.interp(t, a.t, a.y), rtol=0, atol=1e-12)
    z, w = spec.zeta, spec.wn
    wd = w * math.sqrt(1 - z * z)
    r1 = 1 - np.exp(-z * w * t) * (z / math.sqrt(1 - z * z) * np.sin(wd * t) + np.cos(wd * t))
    np.testing.assert_allclose(target, r1, atol=1e-12)
    fv = a.metrics.final_value
    np.testing.assert_allclose(limit, fv * 1.05)
    np.testing.assert_allclose(up, fv * 1.02)
    np.testing.assert_allclose(down, fv * 0.98)
    (ip,) = np.nonzero(np.isfinite(peak))[0]
    assert t[ip] == pytest.approx(a.metrics.peak_time, abs=2 * (a.t[1] - a.t[0]))
    assert np.count_nonzero(np.isfinite(sett)) == 1
    np.testing.assert_array_equal(sat, y)  # no saturation simulated: hidden under y
    finite = [a for a in f.step.data if np.isfinite(a).all()]
    assert len(finite) == len(f.step.data) - 2  # only the two markers have gaps


def test_voltage_plot_scales_with_the_step_and_warns_beyond_v_max() -> None:
    """e_m is step * Voltage.e; a command above V_max is named in the result warnings."""
    f = compute(values(step="2", V_max="5"))
    a = f.analysis
    assert a is not None and f.voltage is not None
    t, _, e, vp, vm = f.voltage.data
    np.testing.assert_allclose(e, 2.0 * np.interp(t, a.voltage.t, a.voltage.e), atol=1e-9)
    assert np.all(vp == 5.0) and np.all(vm == -5.0)
    assert 2.0 * a.voltage.peak > 5.0
    assert "beyond the amplifier limit V_max = 5 V" in f.result_md


def test_locus_view_is_not_squashed_by_a_stiff_electrical_pole() -> None:
    """CTMS motor (electrical pole near -1.45e6): axes stay within 10x w_nd, pole reported."""
    v = values(**inputs_from_preset(1), preset=PRESETS[1].key)
    f = compute(v)
    assert f.locus is not None and f.spec is not None
    lay = f.locus["layout"]
    x0, x1 = lay["xaxis"]["range"]
    assert x0 > -15 * f.spec.wn and x1 < 15 * f.spec.wn
    assert x0 < -f.spec.sigma  # the dominant region is inside
    (note,) = lay["annotations"]
    assert "off the plot" in note["text"] and "e+06" in note["text"]


@settings(max_examples=60, deadline=None)
@given(
    zeta=st.floats(0.05, 0.99),
    sigma=st.floats(1e-3, 1e4),
    stretch=st.floats(1.05, 50.0),
    ystretch=st.floats(0.05, 50.0),
)
def test_spec_region_vertices_meet_both_specs(
    zeta: float, sigma: float, stretch: float, ystretch: float
) -> None:
    """Every vertex has Re s <= -sigma and damping >= zeta (176.13-176.14), up to rounding."""
    x_min = -stretch * sigma
    y_max = ystretch * sigma
    poly = plots.spec_region(zeta, sigma, x_min, y_max)
    k = math.sqrt(1 - zeta * zeta) / zeta
    assert poly
    for x, y in poly:
        assert x <= -sigma * (1 - 1e-12)
        assert x >= x_min * (1 + 1e-12)
        assert abs(y) <= -x * k * (1 + 1e-9) + 1e-12
        assert abs(y) <= y_max * (1 + 1e-12)


def test_figure_json_is_strict_and_maps_nan_to_null() -> None:
    """FigureDict.to_json() is valid JSON for JSON.parse: NaN and inf become null."""
    fig = plots.FigureDict(data=[{"x": np.array([1.0, np.nan, np.inf])}], layout={})
    assert json.loads(fig.to_json())["data"][0]["x"] == [1.0, None, None]
    f = compute(values())
    assert f.locus is not None
    json.loads(f.locus.to_json())


def test_parse_number_only_converts_numbers() -> None:
    """Numbers (incl. a decimal comma) become floats; anything else is returned as typed."""
    assert parse_number(" 3.2e-6 ") == 3.2e-6
    assert parse_number("0,5") == 0.5
    assert parse_number("__import__('os')") == "__import__('os')"
    assert parse_number(True) is True


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    field=st.sampled_from([*MOTOR_FIELDS, "settling_time", "Kp", "Kd", "Ki", "V_max", "step"]),
    text=st.one_of(
        st.text(max_size=12),
        st.floats(allow_nan=True, allow_infinity=True).map(repr),
        st.sampled_from(["0", "-0", "-1", "1e308", "1e-320", "inf", "-inf", "nan", "", " "]),
    ),
    mode=st.sampled_from(["from specs", "manual"]),
    controller=st.sampled_from(["P", "PD", "PID"]),
)
def test_compute_never_raises_on_any_text(
    field: str, text: str, mode: str, controller: str
) -> None:
    """Whatever a student types into any box, compute() returns a frame (no exception)."""
    f = compute(values(**{field: text}, gain_mode=mode, controller=controller))
    assert isinstance(f.errors, dict)
    if f.errors:
        assert all(isinstance(m, str) and m for m in f.errors.values())


def test_saturation_option_draws_the_clipped_simulation() -> None:
    """With saturation on, the orange series is simulate_saturated's angle per unit step."""
    from robolab.core.saturation import simulate_saturated

    f = compute(values(saturation=True, step="2", V_max="6"))
    assert f.ok and f.step is not None and f.voltage is not None and f.gains is not None
    sim = simulate_saturated(
        motor_of(DEFAULTS), f.gains, v_max=6.0, step=2.0, n_samples=500, full=True
    )
    t, sat = f.step.data[0], f.step.data[1]
    np.testing.assert_allclose(sat, np.interp(t, sim.t, sim.theta) / 2.0, atol=1e-12)
    assert t[-1] == pytest.approx(max(sim.t[-1], f.analysis.t[-1]))
    tv, clipped = f.voltage.data[0], f.voltage.data[1]
    assert np.all(np.abs(clipped) <= 6.0 + 1e-9)
    np.testing.assert_allclose(clipped, np.interp(tv, sim.t, sim.e_m), atol=1e-12)
    assert "with saturation:" in f.result_md


def test_anti_windup_changes_the_saturated_pid_response() -> None:
    """For a saturating PID, clamping the integrator gives a different clipped response."""
    wound = compute(values(controller="PID", saturation=True, V_max="12"))
    clamped = compute(values(controller="PID", saturation=True, V_max="12", anti_windup=True))
    assert wound.step is not None and clamped.step is not None
    assert np.nanmax(clamped.step.data[1]) < np.nanmax(wound.step.data[1])
