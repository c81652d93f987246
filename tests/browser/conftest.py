"""Fixtures of the browser tests beyond tests/conftest.py: studios per robot, ready pages,
failure artefacts.

The browser itself is the shared session-scoped ``chromium`` fixture (one Chromium per test
run); pages come from :mod:`robolab.tools.browser` (the same launch flags, deterministic
context and readiness wait that ``robolab shot`` uses).

Failure artefacts: when a test that uses ``chromium`` fails, every page still open in that
browser is saved as ``<artefacts>/<test id>/page-<n>.png`` and ``page-<n>.html``, where
``<artefacts>`` is ``$ROBOLAB_ARTIFACTS`` or ``test-artifacts/`` (``.ci/run`` sets it), so CI
output can be read after the run.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from robolab.tools import browser as br


def artifacts_root() -> Path:
    """``$ROBOLAB_ARTIFACTS`` or ``test-artifacts/`` (relative to the working directory)."""
    return Path(os.environ.get("ROBOLAB_ARTIFACTS") or "test-artifacts")


def artifacts_dir_for(nodeid: str) -> Path:
    """Directory for one test's artefacts (created), named after its node id."""
    name = re.sub(r"[^A-Za-z0-9_.=-]+", "_", nodeid.split("::", 1)[-1]).strip("_")
    d = artifacts_root() / "browser" / (name or "test")
    d.mkdir(parents=True, exist_ok=True)
    return d


def _save_pages(browser: Any, dest: Path) -> list[Path]:
    saved: list[Path] = []
    n = 0
    for ctx in list(browser.contexts):
        for page in list(ctx.pages):
            n += 1
            try:
                shot = dest / f"page-{n}.png"
                page.screenshot(path=str(shot), timeout=15_000)
                saved.append(shot)
            except Exception as exc:  # a crashed page: keep what we can
                (dest / f"page-{n}.screenshot-error.txt").write_text(repr(exc))
            try:
                html = dest / f"page-{n}.html"
                html.write_text(page.content(), encoding="utf-8")
                saved.append(html)
            except Exception as exc:
                (dest / f"page-{n}.html-error.txt").write_text(repr(exc))
    return saved


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]) -> Iterator[None]:
    """On a failed browser test, save a screenshot and the HTML of every open page."""
    outcome = yield
    rep = outcome.get_result()  # type: ignore[attr-defined]
    if rep.when != "call" or not rep.failed:
        return
    # Still inside the call phase: the test's fixtures (and their pages) are alive.
    browser = getattr(item, "funcargs", {}).get("chromium")
    if browser is None:
        return
    dest = artifacts_dir_for(item.nodeid)
    saved = _save_pages(browser, dest)
    if saved:
        rep.sections.append(("browser artefacts", "\n".join(str(p) for p in saved)))


@pytest.fixture
def failure_dir(request: pytest.FixtureRequest) -> Callable[[], Path]:
    """Returns this test's artefact folder (created on first call; see the module doc)."""
    return lambda: artifacts_dir_for(request.node.nodeid)


@pytest.fixture
def make_studio() -> Iterator[Callable[..., Any]]:
    """Factory of :class:`robolab.app.Studio` on free ports of 127.0.0.1 (``robot=`` as for
    ``robolab serve --robot``); all are stopped after the test."""
    from robolab.app import Studio

    made: list[Any] = []

    def make(robot: str | None = None) -> Any:
        s = Studio(host="127.0.0.1", port=0, robot=robot)
        made.append(s)
        return s

    try:
        yield make
    finally:
        for s in made:
            s.stop()


@pytest.fixture
def ready_page(chromium: Any) -> Iterator[Callable[..., tuple[Any, Any]]]:
    """Open a studio in a fresh context; returns (page, session) once the page is ready.

    ``ready_page(studio, size=(w, h), settings={...})``: ``settings`` go through
    ``Session.apply`` and the page is returned when the frame computed from them is drawn.
    """
    pages: list[Any] = []

    def open_page(
        studio: Any,
        *,
        size: tuple[int, int] = br.DEFAULT_SIZE,
        settings: dict[str, Any] | None = None,
        timeout_s: float = 120.0,
    ) -> tuple[Any, Any]:
        before = set(studio.sessions)
        page = br.new_page(chromium, size)
        pages.append(page)
        page.goto(studio.url, timeout=timeout_s * 1000)
        session = _new_session(studio, before, timeout_s)
        if settings:
            session.apply(settings)
        assert session.wait_settled(timeout_s), "the session did not compute in time"
        br.wait_until_ready(page, timeout_s=timeout_s, min_frame=session.frames)
        return page, session

    try:
        yield open_page
    finally:
        for p in pages:
            p.context.close()


def _new_session(studio: Any, before: set[int], timeout_s: float) -> Any:
    session = studio.wait_new_session(before, timeout=timeout_s)
    if session is None:
        raise AssertionError(f"the page opened no studio session within {timeout_s:g} s")
    return session


@pytest.fixture
def busy_core() -> Iterator[None]:
    """Another process spinning on a core while the test runs (a student's laptop, CI)."""
    proc = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        yield
    finally:
        proc.kill()
        proc.wait()
