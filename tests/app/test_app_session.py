"""Session: drive the real widget handlers (no browser) and check what is pushed.

A real ``viser.ViserServer`` on a free port hosts the widgets; assigning a handle's
``value`` from Python runs its callbacks exactly as a browser event does (viser calls them
synchronously on the assigning thread), so these tests go through the same handlers.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
import viser

from robolab.app.model import MOTOR_FIELDS
from robolab.app.presets import PRESETS
from robolab.app.scene import resolve_robot
from robolab.app.session import Session


@pytest.fixture
def session(server: viser.ViserServer) -> Iterator[Session]:
    """A session with the single-link robot, settled on its first frame."""
    s = Session(server, robot=resolve_robot("single_link"), name="test")
    try:
        assert s.wait_settled(60)
        yield s
    finally:
        s.close()


def step_data(s: Session) -> tuple[np.ndarray, ...]:
    """The step-response arrays currently pushed to the chart."""
    return s.panels.step.data


def test_first_frame_fills_plots_readouts_and_status(session: Session) -> None:
    """After connecting, the locus, step plot and readouts are set; voltage and disturbance
    once shown."""
    p = session.panels
    assert session.frames >= 1 and session.internal_errors == []
    traces = p.locus.figure["data"]
    assert any(t["name"] == "locus branches" for t in traces)
    assert step_data(session)[0].size > 50
    # The voltage and disturbance charts are hidden: nothing sent until the student asks.
    assert p.voltage.data[0].size == 2 and not p.voltage.visible and not p.disturbance.visible
    p.inputs["voltage_plots"].value = True
    assert session.wait_settled(60)
    assert p.voltage.visible and p.disturbance.visible
    assert p.voltage.data[0].size > 50 and p.disturbance.data[0].size > 50
    assert "<msub><mi>T</mi><mi>m</mi></msub>" in p.motor_readout.content  # T_m as MathML
    assert "<msub><mi>&#x003B6;</mi><mi>d</mi></msub>" in p.spec_readout.content  # ζ_d
    assert "overshoot" in p.result.content
    assert 'data-state="ready"' in p.status.content and 'data-robot="1"' in p.status.content
    assert not any(m.visible for m in p.messages.values())


def test_log_slider_writes_its_value_into_the_text_box_and_recomputes(session: Session) -> None:
    """Moving log10 R to 0.5 sets R = 3.162 (10**0.5, 4 digits) and a new frame is pushed."""
    before = step_data(session)
    n = session.frames
    session.panels.fields["R"].slider.value = 0.5
    assert session.panels.fields["R"].text.value == "3.162"
    assert session.values()["R"] == "3.162"
    assert session.wait_settled(60)
    assert session.frames > n
    f = session.last_frame
    assert f is not None and f.motor is not None and f.motor.R == 3.162
    assert not np.array_equal(step_data(session)[2], before[2])


def test_typed_value_moves_the_log_slider(session: Session) -> None:
    """Typing L = 1e-5 moves its log slider to -5."""
    session.panels.fields["L"].text.value = "1e-5"
    assert session.panels.fields["L"].slider.value == pytest.approx(-5.0)
    assert session.wait_settled(60)
    assert session.last_frame is not None and session.last_frame.motor.L == 1e-5


BAD = [
    ("J_m", "0", "motor", "J_m must be a finite number in (0, 1e+09] kg m^2 (got 0)"),
    ("R", "-3", "motor", "R must be a finite number in (0, 1e+09] Ohm (got -3)"),
    ("K_t", "nan", "motor", "K_t must be a finite number in (0, 1e+09] N m/A (got nan)"),
    ("B", "1e999", "motor", "B must be a finite number in [0, 1e+09] N m s/rad (got inf)"),
    (
        "L",
        "<b>x</b>",
        "motor",
        "L must be a finite number in [0, 1e+09] H (got '&lt;b&gt;x&lt;/b&gt;')",
    ),
    (
        "settling_time",
        "-1",
        "specs",
        "settling_time must be a finite number in [1e-06, 1e+06] s (got -1)",
    ),
    ("V_max", "0", "simulation", "V_max must be a finite number in (0, 1e+06] V (got 0)"),
]


@pytest.mark.parametrize(("key", "text", "panel", "message"), BAD)
def test_bad_text_shows_the_message_and_keeps_the_last_good_plots(
    session: Session, key: str, text: str, panel: str, message: str
) -> None:
    """0, negative, NaN, huge, markup: exact message in the panel, plots untouched, no bug."""
    p = session.panels
    step_before, locus_before = step_data(session), p.locus.figure
    p.fields[key].text.value = text
    assert session.wait_settled(60)
    assert p.messages[panel].visible
    assert p.messages[panel].content == f"⚠ {message}"
    if panel != "simulation":
        assert step_data(session) is step_before
        assert p.locus.figure is locus_before
    assert 'data-state="error"' in p.status.content
    assert session.internal_errors == []
    # A good value clears the message again.
    p.fields[key].text.value = "1"
    assert session.wait_settled(60)
    assert not p.messages[panel].visible
    assert session.internal_errors == []


@pytest.mark.parametrize("bad", [0.0, -5.0, math.nan, 1e308, -math.inf])
def test_bad_overshoot_slider_values_are_refused(session: Session, bad: float) -> None:
    """The overshoot slider fed 0, negative, NaN, huge: Specs panel message, plots kept."""
    before = step_data(session)
    session.panels.inputs["overshoot_pct"].value = bad
    assert session.wait_settled(60)
    msg = session.panels.messages["specs"]
    assert msg.visible and msg.content.startswith(
        "⚠ overshoot must be a finite number in (0, 60] %"
    )
    assert step_data(session) is before
    assert session.internal_errors == []


@pytest.mark.parametrize("bad", [math.nan, 1e308, -1e308])
def test_log_slider_fed_nan_or_huge_never_breaks(session: Session, bad: float) -> None:
    """A NaN log position is refused with a message; a huge one is held at the slider end."""
    session.panels.fields["J_m"].slider.value = bad
    assert session.wait_settled(60)
    assert session.internal_errors == []
    text = session.panels.fields["J_m"].text.value
    if math.isnan(bad):
        assert session.panels.messages["motor"].visible
        assert text == "nan"
    else:
        assert text in ("1", "1e-08")


def test_unstable_manual_design_explains_and_keeps_time_plots(session: Session) -> None:
    """Manual K_p < 0 gives an unstable loop: warning in Result, time plots kept, locus new."""
    p = session.panels
    step_before, locus_before = step_data(session), p.locus.figure
    p.inputs["gain_mode"].value = "manual"
    assert session.wait_settled(60)
    step_before = step_data(session)
    p.fields["Kp"].text.value = "-4"
    assert session.wait_settled(60)
    assert "unstable loop" in p.result.content
    assert step_data(session) is step_before
    assert p.locus.figure is not locus_before
    assert session.internal_errors == []


def test_switching_to_manual_keeps_the_designed_gains(session: Session) -> None:
    """From specs -> manual: the boxes keep the designed numbers and the loop barely moves."""
    p = session.panels
    f0 = session.last_frame
    assert f0 is not None and f0.gains is not None
    kp_text, kd_text = p.fields["Kp"].text.value, p.fields["Kd"].text.value
    assert float(kp_text) == pytest.approx(f0.gains.Kp, rel=1e-5)
    assert p.fields["Kp"].disabled
    p.inputs["gain_mode"].value = "manual"
    assert session.wait_settled(60)
    f1 = session.last_frame
    assert f1 is not None and f1.gains is not None
    assert not p.fields["Kp"].disabled
    assert (p.fields["Kp"].text.value, p.fields["Kd"].text.value) == (kp_text, kd_text)
    assert f1.gains.Kp == pytest.approx(f0.gains.Kp, rel=1e-5)
    assert f1.gains.Kd == pytest.approx(f0.gains.Kd, rel=1e-5)


def test_controller_choice_shows_only_its_gains(session: Session) -> None:
    """P hides K_D and K_I; PID shows both and the extra-pole slider."""
    p = session.panels
    p.inputs["controller"].value = "P"
    assert not p.fields["Kd"].visible and not p.fields["Ki"].visible
    assert p.inputs["p_match"].visible and not p.inputs["d_ratio"].visible
    p.inputs["controller"].value = "PID"
    assert p.fields["Kd"].visible and p.fields["Ki"].visible
    assert p.inputs["d_ratio"].visible
    assert session.wait_settled(60)
    f = session.last_frame
    assert f is not None and f.gains is not None and f.gains.controller == "PID"


def test_preset_fills_the_motor_and_spec(session: Session) -> None:
    """Choosing the CTMS preset writes its constants and its 16 %, 40 ms spec."""
    p = session.panels
    p.inputs["preset"].value = PRESETS[1].name
    for name in MOTOR_FIELDS:
        assert float(p.fields[name].text.value) == getattr(PRESETS[1].motor, name)
    assert p.inputs["overshoot_pct"].value == 16.0
    assert p.fields["settling_time"].text.value == "0.04"
    assert session.values()["preset"] == "ctms"
    assert session.wait_settled(60)
    f = session.last_frame
    assert f is not None and f.motor is not None and f.motor.K_t == 0.0274
    assert f.spec is not None and f.spec.settling_time == 0.04


def test_a_burst_of_slider_events_ends_on_the_final_value(session: Session) -> None:
    """60 overshoot values from 6 threads: the last frame shows the slider's final value."""
    handle = session.panels.inputs["overshoot_pct"]
    barrier = threading.Barrier(6)

    def drag(k: int) -> None:
        barrier.wait()
        for i in range(10):
            handle.value = 2.0 + k + 0.1 * i

    threads = [threading.Thread(target=drag, args=(k,)) for k in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert session.wait_settled(60)
    final = handle.value
    assert session.values()["overshoot_pct"] == final
    f = session.last_frame
    assert f is not None and f.spec is not None
    assert f.spec.overshoot == pytest.approx(final / 100.0)
    limit = step_data(session)[4]
    assert limit[0] == pytest.approx(f.analysis.metrics.final_value * (1 + final / 100.0))
    assert session.internal_errors == []


def test_a_blocked_session_does_not_hold_up_another(server: viser.ViserServer) -> None:
    """While one session's state is locked (busy), another session still computes."""
    a = Session(server, robot=None, name="a")
    b = Session(server, robot=None, name="b")
    try:
        assert a.wait_settled(60) and b.wait_settled(60)
        with a._lock:  # a handler of session a is stuck
            a_frames = a.frames
            b.panels.inputs["overshoot_pct"].value = 9.0
            assert b.wait_settled(60)
            assert b.last_frame is not None and b.last_frame.spec.overshoot == 0.09
            assert a.frames == a_frames
    finally:
        a.close()
        b.close()


def test_close_stops_the_worker_thread(session: Session) -> None:
    """close() ends the session's worker thread; later events are ignored."""
    session.close()
    assert not session.worker.alive
    session.panels.fields["R"].text.value = "2"
    assert session.values()["R"] != "2"
    assert session.internal_errors == []


def test_play_runs_and_pauses_the_arm(session: Session) -> None:
    """Play starts the animation thread, a second click pauses it."""
    assert session.pane("scene").player is not None
    session.pane("scene").on_play()
    assert session.pane("scene").player.playing
    assert session.panels.play.label == "Pause"
    session.pane("scene").on_play()
    assert not session.pane("scene").player.playing
    assert session.panels.play.label == "Play step response"


def test_handlers_survive_any_value(session: Session) -> None:
    """Every text box fed every kind of bad text: messages only, never an internal error."""
    bad: list[Any] = ["", " ", "-", "1e", "0x10", "∞", "None", "1/0", "__import__('os')", "9" * 400]
    for key in (*MOTOR_FIELDS, "settling_time", "V_max", "step"):
        good = session.panels.fields[key].text.value
        for text in bad:
            session.panels.fields[key].text.value = text
        assert session.wait_settled(60)
        session.panels.fields[key].text.value = good
    assert session.wait_settled(60)
    assert session.internal_errors == []
    assert not any(m.visible for m in session.panels.messages.values())


def test_every_studio_input_is_settable_by_lessons(server: viser.ViserServer) -> None:
    """Session.apply and lesson set blocks accept the same keys: every panel input."""
    from robolab.app.arm_plan import robot_by_name
    from robolab.inputs import MAX_JOINTS, target_key
    from robolab.lessons import SETTABLE

    shown: set[str] = {"robot"}
    for robot in ("single_link", "planar_2r"):
        s = Session(server, robot=robot_by_name(robot), name=robot)
        try:
            shown |= set(s.panels.fields) | set(s.panels.inputs)
        finally:
            s.close()
    shown |= {target_key(j) for j in range(MAX_JOINTS)}  # planar_2r shows two of them
    assert shown == set(SETTABLE)


def test_apply_sets_anti_windup(session: Session) -> None:
    """anti_windup (Voltage panel) is a settable input like saturation."""
    session.apply({"saturation": True, "anti_windup": True})
    assert session.wait_settled(60)
    assert session.values()["anti_windup"] is True


def test_a_stale_frame_does_not_overwrite_a_gain_typed_since(session: Session) -> None:
    """A designed-gains frame pushed after the student typed K_p keeps the typed K_p."""
    ctrl = session.pane("controller")
    stale = session._parts["controller"]  # the settled frame's part: designed gains
    assert stale.gain_text and not stale.manual
    session.apply({"gain_mode": "manual", "Kp": "2.5"})
    ctrl.push(stale, None)  # as if the frame read before apply() were pushed only now
    assert session.values()["Kp"] == "2.5"
    assert session.panels.fields["Kp"].value == "2.5"
    assert session.wait_settled(60)
    assert session.last_frame is not None and session.last_frame.gains.Kp == 2.5
