"""Shared fixtures: a studio on a free port, and one Chromium per test session.

Browser tests are marked ``@pytest.mark.browser``. When Playwright or Debian's Chromium is
missing they are skipped, unless ``ROBOLAB_REQUIRE_BROWSER=1`` (set by ``.ci/run``), in
which case the fixture errors so CI cannot pass without running them.

Hypothesis explores new random examples on every local run (failures are kept in
``.hypothesis/`` and replayed first). ``HYPOTHESIS_PROFILE=ci`` (set by ``.ci/run``) makes the
examples a fixed function of each test, so CI gives the same verdict on the same commit.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from hypothesis import settings

# No deadline in either profile: hypothesis's default (200 ms per example) is a timed test,
# and the suite must pass on a busy or slow machine (this project's CI machine has run up to
# four times slower from one day to the next).
settings.register_profile("default", deadline=None)
settings.register_profile("ci", derandomize=True, print_blob=True, deadline=None)

# robolab serve keeps a class directory in the user's data directory by default: tests (and
# the studios they start as subprocesses) keep theirs in a temporary one instead.
if "ROBOLAB_TEST_DATA" not in os.environ:
    import tempfile

    os.environ["ROBOLAB_TEST_DATA"] = tempfile.mkdtemp(prefix="robolab-test-data-")
    os.environ["XDG_DATA_HOME"] = os.environ["ROBOLAB_TEST_DATA"]
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))

VIEWPORT = {"width": 1440, "height": 900}
"""Browser window size of the browser tests and screenshots."""


def _require_browser() -> bool:
    return os.environ.get("ROBOLAB_REQUIRE_BROWSER", "") not in ("", "0")


def _no_browser(reason: str) -> None:
    if _require_browser():
        pytest.fail(f"ROBOLAB_REQUIRE_BROWSER=1 but {reason}", pytrace=False)
    pytest.skip(reason)


@pytest.fixture
def studio() -> Iterator[Any]:
    """A running :class:`robolab.app.Studio` on a free port of 127.0.0.1 (stopped after)."""
    from robolab.app import Studio

    s = Studio(host="127.0.0.1", port=0)
    try:
        yield s
    finally:
        s.stop()


@pytest.fixture(scope="session")
def chromium() -> Iterator[Any]:
    """One headless Chromium (Playwright) shared by every browser test of the run."""
    from robolab.tools.browser import BrowserUnavailable, find_chromium, launch_chromium

    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _no_browser("Playwright is not installed (pip install playwright)")
    exe = find_chromium()
    if exe is None:
        _no_browser("Chromium is not installed (apt-get install chromium)")
    with sync_playwright() as pw:
        try:
            browser = launch_chromium(pw, executable=exe)
        except BrowserUnavailable as exc:
            _no_browser(str(exc))
        try:
            yield browser
        finally:
            browser.close()


@pytest.fixture
def artifacts() -> Path | None:
    """Directory for screenshots (env ROBOLAB_ARTIFACTS), or None when unset."""
    d = os.environ.get("ROBOLAB_ARTIFACTS")
    if not d:
        return None
    path = Path(d)
    path.mkdir(parents=True, exist_ok=True)
    return path


@pytest.fixture
def open_studio(chromium: Any, studio: Any) -> Iterator[Callable[..., Any]]:
    """Open the studio in a fresh browser context; returns the page once it says ready.

    Each call is a separate context (its own cookies and storage), i.e. another student.
    """
    from robolab.app.format import STATUS_ID
    from robolab.tools.browser import new_page

    contexts: list[Any] = []

    def open_page(timeout_ms: float = 180_000, requests: list[str] | None = None) -> Any:
        page = new_page(chromium, (VIEWPORT["width"], VIEWPORT["height"]), hide_toast=False)
        contexts.append(page.context)
        if requests is not None:
            page.on("request", lambda req: requests.append(req.url))
        page.goto(studio.url)
        page.wait_for_selector(
            f'#{STATUS_ID}[data-state="ready"][data-robot="1"]', timeout=timeout_ms
        )
        return page

    try:
        yield open_page
    finally:
        for ctx in contexts:
            ctx.close()


def _wait_until(pred: Callable[[], object], timeout: float = 120.0) -> bool:
    """Poll ``pred()`` until true; False after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while not pred():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.05)
    return True


@pytest.fixture
def wait_until() -> Callable[..., bool]:
    """``wait_until(pred, timeout=120.0)``: poll a condition (browser events, processes and
    threads reach their state at their own pace on a busy machine; never a fixed sleep)."""
    return _wait_until
