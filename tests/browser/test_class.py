"""The class in real browsers: a student's page and the instructor's dashboard side by side.

A student types a name and edits; the dashboard's table and s-plane show it. Share in one
context and Open in another gives the identical frame. The class directory survives a
studio restart (a returning name continues its lesson step). A student's browser cannot load
a token-protected dashboard.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from robolab.tools import browser as br

pytestmark = pytest.mark.browser


def field(page: Any, label: str) -> Any:
    """The text box of the row whose label reads ``label`` (viser puts both in one row)."""
    row = page.locator("label", has_text=label).first.locator(
        "xpath=ancestor::div[contains(@class, 'mantine-Flex-root')][1]"
    )
    return row.locator("input").first


def type_into(page: Any, label: str, text: str) -> None:
    """Type ``text`` into the text box ``label`` as a student does, then leave it."""
    box = field(page, label)
    box.scroll_into_view_if_needed()
    box.fill(text)
    box.press("Enter")


def open_folder(page: Any, title: str) -> None:
    """Expand the collapsed folder ``title``."""
    head = page.get_by_text(title, exact=True).first
    head.scroll_into_view_if_needed()
    head.click()


@pytest.fixture
def class_dir(tmp_path: Path) -> Path:
    """A fresh class directory."""
    return tmp_path / "class"


@pytest.fixture
def class_studio(class_dir: Path) -> Iterator[Any]:
    """A studio linked to the class directory."""
    from robolab.app import Studio

    s = Studio(host="127.0.0.1", port=0, class_dir=class_dir)
    try:
        yield s
    finally:
        s.stop()


def student_page(chromium: Any, studio: Any, pages: list[Any]) -> tuple[Any, Any]:
    """A new browser context on the studio; (page, its session) once ready."""
    before = set(studio.sessions)
    page = br.new_page(chromium, (1440, 900))
    pages.append(page)
    page.goto(studio.url)
    session = studio.wait_new_session(before, timeout=120)
    assert session is not None and len(set(studio.sessions) - before) == 1
    assert session.wait_settled(120)
    br.wait_until_ready(page, timeout_s=180, min_frame=session.frames)
    return page, session


def test_a_students_edit_shows_on_the_dashboard(
    chromium: Any, class_studio: Any, class_dir: Path, wait_until: Callable[..., bool]
) -> None:
    """Name typed and a PID chosen in the student's page: the dashboard's table and s-plane
    show both, with the name escaped."""
    from robolab.app.dashboard import Dashboard

    dash = Dashboard(class_dir, poll_s=0.25)
    pages: list[Any] = []
    try:
        page, session = student_page(chromium, class_studio, pages)
        open_folder(page, "You and the class")
        type_into(page, "Your name", "Ada <i>L</i>")
        assert wait_until(lambda: session.pane("share").name == "Ada <i>L</i>")
        session.apply({"controller": "PID"})
        assert session.wait_settled(60)
        board_page = br.new_page(chromium, (1440, 900))
        pages.append(board_page)
        board_page.goto(dash.url)
        board_page.get_by_text("Ada <i>L</i>", exact=False).first.wait_for(timeout=120_000)
        assert board_page.locator("i", has_text="L").count() == 0  # no markup from a name
        names = board_page.evaluate(
            """() => Array.from(document.querySelectorAll('.js-plotly-plot'))
                 .flatMap(el => (el.data || []).map(t => t.name))"""
        )
        assert any("Ada" in str(n) for n in names), names
        assert board_page.get_by_text("PID", exact=True).count() >= 1
    finally:
        for p in pages:
            p.context.close()
        dash.stop()


def test_share_then_open_in_another_context_gives_the_identical_frame(
    chromium: Any, class_studio: Any, wait_until: Callable[..., bool]
) -> None:
    """Share in one student's page, type the code in another's: the same gains, poles,
    metrics."""
    pages: list[Any] = []
    try:
        a_page, a = student_page(chromium, class_studio, pages)
        a.apply({"controller": "PID", "overshoot_pct": 7.7, "R": "1.25"})
        assert a.wait_settled(60)
        open_folder(a_page, "You and the class")
        a_page.get_by_role("button", name="Share this design").click()
        a_page.get_by_text("Share code:", exact=False).first.wait_for(timeout=60_000)
        code = a.panels.share_code.content.split("**")[1]
        b_page, b = student_page(chromium, class_studio, pages)
        open_folder(b_page, "You and the class")
        type_into(b_page, "Open a code", code)
        assert wait_until(lambda: b.panels.open_code.value == code)
        b_page.get_by_role("button", name="Open", exact=True).click()
        assert wait_until(lambda: b.values().get("R") == "1.25")
        assert b.wait_settled(60)
        fa, fb = a.last_frame, b.last_frame
        assert fa.gains == fb.gains
        assert np.array_equal(np.asarray(fa.analysis.poles), np.asarray(fb.analysis.poles))
        assert fa.analysis.metrics == fb.analysis.metrics
        assert a.internal_errors == [] and b.internal_errors == []
    finally:
        for p in pages:
            p.context.close()


def test_progress_survives_a_studio_restart(
    chromium: Any, class_dir: Path, wait_until: Callable[..., bool]
) -> None:
    """A named student's lesson step is back after the studio restarts on the same class
    directory, once they type the same name."""
    from robolab.app import Studio

    pages: list[Any] = []
    first = Studio(host="127.0.0.1", port=0, class_dir=class_dir, lesson="pd-zero")
    try:
        page, s = student_page(chromium, first, pages)
        open_folder(page, "You and the class")
        type_into(page, "Your name", "Grace")
        assert wait_until(lambda: s.pane("share").named)
        s.pane("lesson").go(2)
        assert s.wait_settled(60)
    finally:
        for p in pages:
            p.context.close()
        pages.clear()
        first.stop()
    again = Studio(host="127.0.0.1", port=0, class_dir=class_dir, lesson="pd-zero")
    try:
        page, s = student_page(chromium, again, pages)
        assert s.pane("lesson").step == 0
        open_folder(page, "You and the class")
        type_into(page, "Your name", "grace")
        assert wait_until(lambda: s.pane("lesson").step == 2)
        page.get_by_text("Welcome back", exact=False).first.wait_for(timeout=60_000)
    finally:
        for p in pages:
            p.context.close()
        again.stop()


def test_a_student_browser_cannot_load_a_token_dashboard(
    chromium: Any, class_dir: Path, wait_until: Callable[..., bool]
) -> None:
    """Without the token path the dashboard answers 404 and builds no instructor studio."""
    from robolab.app.dashboard import Dashboard

    dash = Dashboard(class_dir, host="127.0.0.1", token="t0k3n-for-test", poll_s=0.25)
    page = br.new_page(chromium, (1024, 768))
    try:
        base = f"http://127.0.0.1:{dash.port}"
        for path in ("/", "/i/guess/", "/?token=t0k3n-for-test"):
            response = page.goto(base + path)
            assert response is not None and response.status == 404, path
        assert dash.views == 0
        page.goto(dash.url)
        assert wait_until(lambda: dash.views == 1)
    finally:
        page.context.close()
        dash.stop()
