"""The class in the studio: share and open designs, names and progress, the dashboard's view.

Real sessions on real viser servers (no browser) with a real class directory in tmp_path.
"""

from __future__ import annotations

import contextlib
import io
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import viser

from robolab.app.arm_plan import robot_by_name
from robolab.app.classlink import ClassLink
from robolab.app.panes.classboard import board_part, splane_figure, table_md
from robolab.app.session import Session
from robolab.classroom import ClassStore, Design, Snapshot, design_from_values
from robolab.lessons import load_lessons


@pytest.fixture
def servers() -> Iterator[list[viser.ViserServer]]:
    """Two viser servers (two students' pages) on free ports."""
    made: list[viser.ViserServer] = []
    with contextlib.redirect_stdout(io.StringIO()):
        made = [viser.ViserServer(host="127.0.0.1", port=0, verbose=False) for _ in range(2)]
    try:
        yield made
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            for s in made:
                s.stop()


@pytest.fixture
def link(tmp_path: Path) -> Iterator[ClassLink]:
    """A class directory in tmp_path."""
    c = ClassLink(tmp_path / "class")
    try:
        yield c
    finally:
        c.close()


def session(server: viser.ViserServer, link: ClassLink, robot: str = "single_link") -> Session:
    """A settled studio linked to the class."""
    s = Session(
        server, robot=robot_by_name(robot), name="s", lessons=load_lessons(), classroom=link
    )
    assert s.wait_settled(120)
    return s


def same_frame(a: Session, b: Session) -> None:
    """Two sessions show the same design: gains, poles and metrics to the last digit."""
    fa, fb = a.last_frame, b.last_frame
    assert fa is not None and fb is not None and fa.ok and fb.ok
    assert fa.gains == fb.gains
    assert np.array_equal(np.asarray(fa.analysis.poles), np.asarray(fb.analysis.poles))
    assert fa.analysis.metrics == fb.analysis.metrics
    assert fa.result_md == fb.result_md


def test_share_then_open_the_code_gives_the_identical_frame(
    servers: list[viser.ViserServer], link: ClassLink
) -> None:
    """A shared design opened by its code in another studio: the same gains, poles, metrics."""
    a, b = session(servers[0], link), session(servers[1], link)
    try:
        a.apply({"controller": "PID", "overshoot_pct": 7.3, "J_m": "0.07125", "d_ratio": 6.5})
        assert a.wait_settled(60)
        a.pane("share").on_share()
        code_md = a.panels.share_code.content
        code = code_md.split("**")[1]
        assert len(code) == 7 and code[3] == "-"
        b.panels.open_code.value = code.lower().replace("-", "")  # typed sloppily
        b.pane("share").on_open_code()
        assert b.wait_settled(60)
        same_frame(a, b)
        assert b.panels.fields["J_m"].value == "0.07125"
        assert b.internal_errors == [] and a.internal_errors == []
    finally:
        a.close()
        b.close()


def test_a_design_file_opens_to_the_identical_frame_and_junk_changes_nothing(
    servers: list[viser.ViserServer], link: ClassLink
) -> None:
    """The JSON file round-trips exactly; 10 MB of junk, a newer version: a message only."""
    a, b = session(servers[0], link), session(servers[1], link)
    try:
        a.apply({"controller": "P", "p_match": "zeta_d", "settling_time": "2.5"})
        assert a.wait_settled(60)
        text = a.pane("share").design().to_json()
        before = b.values()
        for junk, said in (
            (b"\x00" * 10_000_000, "cannot open 'junk.json': "),
            (text.replace('"version": 1', '"version": 2').encode(), "newer robolab"),
            (text[: len(text) // 2].encode(), "cannot open 'junk.json': "),
        ):
            b.pane("share").upload._impl.value = _upload("junk.json", junk)
            b.pane("share").on_open_file()
            msg = b.panels.messages["class"]
            assert msg.visible and said in msg.content
            assert b.values() == before
        b.pane("share").upload._impl.value = _upload("design.json", text.encode())
        b.pane("share").on_open_file()
        assert b.wait_settled(60)
        same_frame(a, b)
    finally:
        a.close()
        b.close()


def _upload(name: str, content: bytes) -> Any:
    from viser._gui_handles import UploadedFile

    return UploadedFile(name, content)


def test_bad_codes_say_what_is_wrong(servers: list[viser.ViserServer], link: ClassLink) -> None:
    """An unknown code and a malformed one: a message naming it; the inputs stay."""
    b = session(servers[0], link)
    try:
        before = b.values()
        for typed, said in (("ZZZ-ZZZ", "no design with code ZZZ-ZZZ"), ("<script>", "code")):
            b.panels.open_code.value = typed
            b.pane("share").on_open_code()
            msg = b.panels.messages["class"]
            assert msg.visible and said in msg.content and "<script>" not in msg.content
        assert b.values() == before
    finally:
        b.close()


def test_a_returning_student_continues_where_they_left_off(
    servers: list[viser.ViserServer], tmp_path: Path
) -> None:
    """Name, lesson step, design: back after the class directory is closed and reopened."""
    first = ClassLink(tmp_path / "class")
    a = session(servers[0], first)
    try:
        a.panels.name.value = "  Ada   Lovelace "
        assert a.pane("share").name == "Ada Lovelace"
        lesson = a.pane("lesson")
        lesson.open(next(x for x in lesson._lessons.values() if x.id == "pd-zero"))
        lesson.go(1)
        a.apply({"overshoot_pct": 11.0})
        assert a.wait_settled(60)
        a.refresh()
        assert a.wait_settled(60)
    finally:
        a.close()
        first.close()
    again = ClassLink(tmp_path / "class")  # a server restart
    b = session(servers[1], again)
    try:
        b.panels.name.value = "ada lovelace"
        assert b.wait_settled(60)
        pane = b.pane("lesson")
        assert pane.lesson is not None and pane.lesson.id == "pd-zero" and pane.step == 1
        assert b.values()["overshoot_pct"] == 11.0
        assert "Welcome back" in b.panels.messages["class"].content
    finally:
        b.close()
        again.close()


def test_a_closing_tabs_newest_progress_is_not_overwritten_by_an_older_write(
    link: ClassLink, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A progress write the publisher began before the tab closed never lands after leave()'s."""
    store = link.store
    assert store is not None
    old = design_from_values({"overshoot_pct": 5.0})
    new = design_from_values({"overshoot_pct": 11.0})
    entered, release, written = threading.Event(), threading.Event(), threading.Event()
    real = store.record_progress

    def slow_for_the_old(name: str, lesson: Any, step: int, passed: bool, d: Any) -> None:
        if d != old:
            return real(name, lesson, step, passed, d)
        entered.set()  # the publisher's write of the older design: held until leave() ran
        assert release.wait(60)
        real(name, lesson, step, passed, d)
        written.set()

    monkeypatch.setattr(store, "record_progress", slow_for_the_old)
    snap = Snapshot(session_key="k1", name="Ada", connected=True)
    link.publish_lazy("k1", lambda: snap, lambda: ("Ada", None, 0, False, old), urgent=True)
    assert entered.wait(60)  # the publisher is writing the older design
    link.publish_lazy("k1", lambda: snap, lambda: ("Ada", None, 0, False, new))
    closing = threading.Thread(target=link.leave, args=("k1",))
    closing.start()
    # Unfixed, leave() writes the newest design at once; fixed, it waits for the publisher
    # (this join then always takes its full second, and the order is the same either way).
    closing.join(1.0)
    release.set()
    assert written.wait(60)
    closing.join(60)
    assert not closing.is_alive()
    got = link.progress("Ada")
    assert got is not None and got.design == new


def test_the_dashboard_sees_each_student_live(
    servers: list[viser.ViserServer], tmp_path: Path
) -> None:
    """A student's edit reaches the class directory's snapshot (gains, poles, marks)."""
    link = ClassLink(tmp_path / "class")
    a = session(servers[0], link)
    store = ClassStore(tmp_path / "class")
    try:
        a.panels.name.value = "<script>alert(1)</script>"
        a.apply({"controller": "PID"})
        assert a.wait_settled(60)
        want = a.last_frame.gains

        def seen() -> Snapshot | None:
            for s in store.snapshots():
                if s.name == "<script>alert(1)</script>" and s.controller == "PID":
                    return s
            return None

        deadline = __import__("time").monotonic() + 30
        snap = seen()
        while snap is None and __import__("time").monotonic() < deadline:
            __import__("time").sleep(0.1)
            snap = seen()
        assert snap is not None and snap.connected
        assert snap.gains == (want.Kp, want.Kd, want.Ki)
        assert len(snap.poles) == len(a.last_frame.analysis.poles)
        assert Design.from_json(snap.design).inputs["controller"] == "PID"
        md = table_md([snap])
        assert "<script>" not in md and "&lt;script&gt;alert(1)&lt;/script&gt;" in md
        fig = splane_figure([snap]).to_json()
        assert "<script>" not in fig
        assert board_part([snap]).choices == ("<script>alert(1)</script>",)
    finally:
        a.close()
        store.close()
        link.close()
