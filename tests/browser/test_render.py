"""The studio as drawn in Chromium, per controller (P, PD, PID) and per catalogue robot.

Each check compares the page with what its session computed: panel text, plot data (root
locus traces, step response) and robot pixels in the 3D canvas.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from robolab.arm import catalogue
from robolab.tools import browser as br

pytestmark = pytest.mark.browser

CONTROLLERS = ("P", "PD", "PID")
ROBOTS = tuple(info.name for info in catalogue())

MIN_ROBOT_SHARE = 0.005
"""Smallest share of the 3D canvas the robot must cover (single_link covers about 4 %)."""


def field_label_visible(page: Any, label: str) -> bool:
    """Whether a widget label with exactly this text is shown."""
    loc = page.get_by_text(label, exact=True)
    return any(loc.nth(i).is_visible() for i in range(loc.count()))


def dropdown_value(page: Any, label: str) -> str:
    """Value shown in the dropdown whose label is ``label``."""
    uuid = page.locator("label", has_text=label).first.get_attribute("for")
    return str(page.locator(f'[id="{uuid}"]').input_value())


def finite(values: Any) -> list[float]:
    """The finite numbers of a series (NaN arrives in the page as null)."""
    return [float(v) for v in values if v is not None and math.isfinite(float(v))]


def check_plots_match_session(page: Any, session: Any) -> None:
    """The page's root locus and step response hold the data of the session's last frame."""
    frame = session.last_frame
    assert frame is not None and frame.ok, frame.errors if frame else "no frame"
    pts = br.plot_points(page)
    sent = {}
    for trace in frame.locus["data"]:
        sent[trace["name"]] = sent.get(trace["name"], 0) + len(trace["x"])
    got = pts["locus"]
    for name in ("locus branches", "open-loop poles", "closed-loop poles (now)"):
        assert got.get(name, 0) > 0, (name, got)
    assert got == sent
    assert got["closed-loop poles (now)"] == len(frame.analysis.poles)
    step = page.evaluate(
        """() => {
          const ups = Object.values((window.__viserTestpoints || {}).uplots || {});
          const u = ups.find(u => (u.chart.root.querySelector('.u-title') || {}).textContent
                                  === 'Step response');
          return u ? u.chart.data.map(s => Array.from(s)) : null;
        }"""
    )
    assert step is not None, "no step-response chart in the page"
    # The chart goes on the wire in its compact form (robolab.app.wire: float32, samples
    # kept where the curve bends): the page holds exactly what the session sent ...
    sent_step = session.panels.step.data
    assert len(step) == len(sent_step) == len(frame.step.data)
    assert len(step[0]) == len(sent_step[0]) > 50
    response = finite(step[2])
    assert len(response) == len(sent_step[0])
    assert response == [float(v) for v in sent_step[2]]
    # ... and that is the response the session computed, to float32 precision.
    t_full, y_full = frame.step.data[0], frame.step.data[2]
    t_sent = np.asarray(sent_step[0], dtype=float)
    assert np.interp(t_sent, t_full, y_full) == pytest.approx(response, rel=1e-6, abs=1e-6)
    assert max(response) > 0.5  # it rises towards the set point


def check_robot_drawn(page: Any) -> int:
    """The robot covers at least MIN_ROBOT_SHARE of the 3D canvas; returns its pixels."""
    robot, total = br.robot_pixels(page)
    assert total > 0
    assert robot / total >= MIN_ROBOT_SHARE, f"robot covers {robot} of {total} canvas pixels"
    return robot


@pytest.fixture(scope="module")
def one_studio(chromium: Any) -> Iterator[tuple[Any, Any, Any]]:
    """One single_link studio and one page for the controller tests (a page load costs
    seconds on SwiftShader; each test sets its own controller first)."""
    from robolab.app import Studio

    studio = Studio(host="127.0.0.1", port=0)
    page = br.new_page(chromium)
    try:
        page.goto(studio.url, timeout=120_000)
        (session,) = studio.wait_sessions(1, timeout=120)
        yield studio, page, session
    finally:
        page.context.close()
        studio.stop()


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_studio_renders_each_controller(one_studio: Any, controller: str) -> None:
    """Per controller: structure, gain readouts and fields, plots and the robot are drawn."""
    _studio, page, session = one_studio
    session.apply({"controller": controller})
    assert session.wait_settled(120)
    br.wait_until_ready(page, timeout_s=120, min_frame=session.frames)
    assert dropdown_value(page, "Structure") == controller
    gains = session.last_frame.gains
    assert gains.controller == controller
    assert page.get_by_text("Gains by pole placement:").is_visible()
    assert page.get_by_text(f"{gains.Kp:.6g} V/rad", exact=True).is_visible()
    assert field_label_visible(page, "K_D [V s/rad]") == (controller != "P")
    assert field_label_visible(page, "K_I [V/(rad s)]") == (controller == "PID")
    if controller != "P":
        assert page.get_by_text(f"{gains.Kd:.6g} V s/rad", exact=True).is_visible()
    if controller == "PID":
        assert page.get_by_text(f"{gains.Ki:.6g} V/(rad s)", exact=True).is_visible()
    for text in ("overshoot", "2 % settling"):
        assert page.get_by_text(text, exact=True).first.is_visible(), text
    check_plots_match_session(page, session)
    check_robot_drawn(page)
    # viser shows its software-rendering notice on SwiftShader; new_page hides it.
    toast = page.get_by_text(br.SOFTWARE_TOAST_TITLE, exact=True)
    assert toast.count() >= 1
    assert not any(toast.nth(i).is_visible() for i in range(toast.count()))
    assert session.internal_errors == []


@pytest.mark.parametrize("robot", ROBOTS)
def test_studio_renders_each_catalogue_robot(make_studio: Any, ready_page: Any, robot: str) -> None:
    """Per catalogue robot: the panels, non-empty plots and the robot in the 3D canvas."""
    studio = make_studio(robot)
    page, session = ready_page(studio)
    assert (
        session.pane("scene").robot is not None and session.pane("scene").robot.robot.name == robot
    )
    for title in ("Motor", "Specs", "Controller", "3D arm"):
        assert page.get_by_text(title, exact=True).first.is_visible(), title
    check_plots_match_session(page, session)
    check_robot_drawn(page)
    assert session.internal_errors == []
