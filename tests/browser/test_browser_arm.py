"""The multi-joint studio in a real browser (Playwright + Debian Chromium).

A planar 2R and a Panda render; Play (a mouse click in the page) animates the arm -- the
pose three.js draws and the canvas pixels change over time; the controller dropdown switches
to computed torque; the robot menu switches robots.
"""

from __future__ import annotations

import io
from collections.abc import Callable
from typing import Any

import pytest

from robolab.tools import browser as br

pytestmark = pytest.mark.browser

NODE_QUAT_JS = """(name) => {
  const o = window.__viserMutable && window.__viserMutable.nodeRefFromName[name];
  return o ? [o.quaternion.w, o.quaternion.x, o.quaternion.y, o.quaternion.z] : null;
}"""

COUNT_POSES_JS = """([name, ms]) => new Promise(resolve => {
  // Distinct orientations of one joint frame seen by the page over `ms` milliseconds.
  const o = window.__viserMutable.nodeRefFromName[name];
  let last = null, n = 0;
  const t0 = performance.now();
  const poll = () => {
    const q = o.quaternion, k = [q.w, q.x, q.y, q.z].join(',');
    if (k !== last) { n++; last = k; }
    if (performance.now() - t0 < ms) setTimeout(poll, 5); else resolve(n);
  };
  poll();
})"""


def click_button(page: Any, text: str) -> None:
    """Click the GUI button whose label is ``text``."""
    page.get_by_role("button", name=text, exact=True).first.click()


def choose(page: Any, label: str, option: str) -> None:
    """Pick ``option`` in the dropdown labelled ``label``, as a student does with the mouse."""
    uuid = page.locator("label", has_text=label).first.get_attribute("for")
    box = page.locator(f'[id="{uuid}"]')
    box.scroll_into_view_if_needed()
    box.click()
    page.get_by_role("option", name=option, exact=True).click()


def canvas_png(page: Any) -> Any:
    """The 3D canvas as a Pillow image."""
    from PIL import Image

    br.wait_rendered(page)
    return Image.open(io.BytesIO(page.screenshot(clip=br.canvas_box(page)))).convert("RGB")


def changed_pixels(a: Any, b: Any, threshold: int = 24) -> int:
    """Pixels whose largest channel difference exceeds ``threshold``."""
    from PIL import ImageChops

    d = ImageChops.difference(a, b).split()
    peak = ImageChops.lighter(ImageChops.lighter(d[0], d[1]), d[2])
    return sum(peak.histogram()[threshold + 1 :])


def test_planar_arm_renders_plays_and_switches_controller(
    make_studio: Any, ready_page: Any, artifacts: Any, wait_until: Callable[..., bool]
) -> None:
    """planar_2r: drawn, Play moves pose and pixels, Pause holds, dropdown -> computed torque."""
    studio = make_studio("planar_2r")
    page, session = ready_page(studio, size=(1440, 900))
    robot, total = br.robot_pixels(page)
    assert robot / total >= 0.005, f"robot covers {robot} of {total} canvas pixels"
    assert page.get_by_text("Tracking error e(t)").first.is_visible()
    link = "/robot/visual/link1"
    q0 = page.evaluate(NODE_QUAT_JS, link)
    assert q0 is not None
    before = canvas_png(page)
    click_button(page, "Play")
    page.wait_for_function(
        "([n, q0]) => { const o = window.__viserMutable.nodeRefFromName[n].quaternion;"
        " return Math.abs(o.w - q0[0]) + Math.abs(o.y - q0[2]) > 0.05; }",
        arg=[link, q0],
        timeout=60_000,
    )
    poses = page.evaluate(COUNT_POSES_JS, [link, 1000])
    assert poses >= 5, f"only {poses} poses reached the page in 1 s"
    moving = canvas_png(page)
    assert changed_pixels(before, moving) > 500
    if artifacts is not None:
        page.screenshot(path=str(artifacts / "arm-playing.png"))
    click_button(page, "Pause")
    # The click reaches the server a little later (later still on a busy machine): wait for
    # the pause to be applied and its last frame pushed, then for the page to show that frame
    # (the live readout's time; messages reach a tab in order, so every pose before it has
    # been applied too). Only then does "standing still" mean something.
    assert wait_until(lambda: not session.pane("arm").runner.playing)
    assert session.pane("arm").runner.wait_paused(60)
    t_paused = f"t = {session.pane('arm').runner.t:.2f} s"
    page.get_by_text(t_paused, exact=False).first.wait_for(timeout=60_000)
    q_paused = page.evaluate(NODE_QUAT_JS, link)
    page.wait_for_timeout(500)
    assert page.evaluate(NODE_QUAT_JS, link) == q_paused
    choose(page, "Arm controller", "Computed torque")
    assert wait_until(lambda: session.values()["arm_controller"] == "Computed torque")
    assert session.wait_settled(120)
    assert session.pane("arm").runner.plan.kind == "computed_torque"
    page.get_by_text("Computed torque, inverse dynamics", exact=False).first.wait_for(
        timeout=60_000
    )
    assert page.get_by_label("Computed-torque form").first.is_visible()
    assert session.internal_errors == [] and session.pane("arm").runner.internal_errors == []


def test_panda_renders_and_animates(make_studio: Any, ready_page: Any) -> None:
    """Panda (7 joints, meshes from example-robot-data, offline): drawn, and Play moves it."""
    studio = make_studio("panda")
    page, session = ready_page(studio, size=(1440, 900))
    robot, total = br.robot_pixels(page)
    assert robot / total >= 0.005, f"robot covers {robot} of {total} canvas pixels"
    names = page.evaluate(
        "() => Object.keys(window.__viserMutable.nodeRefFromName)"
        ".filter(n => n.startsWith('/robot/visual/'))"
    )
    link = min((n for n in names if n.endswith("panda_link2")), key=len)
    q0 = page.evaluate(NODE_QUAT_JS, link)
    session.pane("arm").on_play()
    page.wait_for_function(
        "([n, q0]) => { const o = window.__viserMutable.nodeRefFromName[n].quaternion;"
        " return Math.abs(o.w - q0[0]) + Math.abs(o.x - q0[1]) + Math.abs(o.y - q0[2])"
        " + Math.abs(o.z - q0[3]) > 0.02; }",
        arg=[link, q0],
        timeout=60_000,
    )
    session.pane("arm").runner.pause()
    assert session.internal_errors == [] and session.pane("arm").runner.internal_errors == []


def test_robot_menu_switches_to_another_robot(
    make_studio: Any, ready_page: Any, wait_until: Callable[..., bool]
) -> None:
    """The Robot menu (catalogue names only) replaces planar_2r by UR5 in the page."""
    studio = make_studio("planar_2r")
    page, session = ready_page(studio, size=(1440, 900))
    page.get_by_text("Robot", exact=True).first.click()  # open the folder
    choose(page, "Robot", "ur5")

    def ur5_shown() -> bool:
        f = session.last_frame
        return bool(f and f.arm and f.arm.plan and f.arm.plan.robot.name == "ur5")

    assert wait_until(ur5_shown, 180)
    assert session.wait_settled(180) and session.robot_model.name == "ur5"
    br.wait_until_ready(page, timeout_s=180, min_frame=session.frames)
    robot, total = br.robot_pixels(page)
    assert robot / total >= 0.005
    assert page.get_by_text("shoulder_pan_joint [°]", exact=True).first.is_visible()
    assert session.internal_errors == []
