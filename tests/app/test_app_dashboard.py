"""The instructor's dashboard: loopback or token only, the class live, Show this design."""

from __future__ import annotations

import urllib.error
import urllib.request
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import viser

from robolab.app.arm_plan import robot_by_name
from robolab.app.classlink import ClassLink
from robolab.app.dashboard import Dashboard
from robolab.app.session import Session
from robolab.tools.bench_arm_studio import HeadlessClient


def test_the_dashboard_shows_a_students_edit_and_their_design(
    tmp_path: Path, server: viser.ViserServer, wait_until: Callable[..., bool]
) -> None:
    """A student's name and edit reach the table; Show this design loads the same frame."""
    link = ClassLink(tmp_path / "class")
    student = Session(server, robot=robot_by_name("single_link"), classroom=link)
    dash = Dashboard(tmp_path / "class", poll_s=0.2, robot=robot_by_name("single_link"))
    client = HeadlessClient(dash.url)
    try:
        assert wait_until(lambda: dash.views == 1, 60)
        (board,) = dash.boards()
        student.panels.name.value = "Grace <b>H</b>"
        student.apply({"controller": "PID", "overshoot_pct": 8.0})
        assert student.wait_settled(60)
        assert wait_until(lambda: "Grace &lt;b&gt;H&lt;/b&gt;" in board.table.content, 30)
        assert wait_until(lambda: "Grace <b>H</b>" in board.choose.options, 30)
        assert wait_until(
            lambda: any(
                s.controller == "PID" for s in dash.snapshots() if s.name.startswith("Grace")
            ),
            30,
        )
        board.choose.value = "Grace <b>H</b>"
        board.on_show()
        (instructor,) = [v[0] for v in dash._views.values()]
        assert instructor.wait_settled(60)
        a, b = student.last_frame, instructor.last_frame
        assert a.gains == b.gains
        assert np.array_equal(np.asarray(a.analysis.poles), np.asarray(b.analysis.poles))
        assert a.analysis.metrics == b.analysis.metrics
        # Nothing changed on the student's page.
        assert student.values()["controller"] == "PID"
        assert instructor.internal_errors == [] and student.internal_errors == []
    finally:
        client.close()
        dash.stop()
        student.close()
        link.close()


def test_a_token_dashboard_answers_only_under_its_path(
    tmp_path: Path, wait_until: Callable[..., bool]
) -> None:
    """With a token: / and wrong tokens get 404 and no studio; /i/<token>/ gets the page."""
    dash = Dashboard(tmp_path / "class", token="s3cret-T0ken", poll_s=0.2)
    try:
        base = f"http://127.0.0.1:{dash.port}"
        for path in ("/", "/i/wrong/", "/index.html", "/i/", "/i/s3cret-T0ke/"):
            with pytest.raises(urllib.error.HTTPError) as exc:
                urllib.request.urlopen(base + path, timeout=30)
            assert exc.value.code == 404, path
        with urllib.request.urlopen(dash.url, timeout=30) as r:
            assert r.status == 200 and b"<html" in r.read(2000).lower()
        from websockets.exceptions import InvalidStatus

        with pytest.raises(InvalidStatus, match="404"):  # the websocket handshake is refused
            HeadlessClient(base + "/")
        assert dash.views == 0
        ok = HeadlessClient(dash.url.rstrip("/"))
        try:
            assert wait_until(lambda: dash.views == 1, 60)
        finally:
            ok.close()
    finally:
        dash.stop()
