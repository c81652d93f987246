"""The class directory: designs, progress, presence and seats across threads and processes."""

from __future__ import annotations

import csv
import io
import multiprocessing as mp
import os
import sqlite3
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from robolab.classroom import store as store_mod
from robolab.classroom.share import Design
from robolab.classroom.store import DB_NAME, ClassStore, Snapshot, StoreError
from robolab.errors import ParameterError

FORK = mp.get_context("fork")
"""Children inherit the imported modules (a spawned child would re-import numpy, scipy)."""
WAIT = 120.0
"""Longest wait [s] for another process or thread on a busy machine (a failure, not a pace)."""


class Clock:
    """A settable Unix clock."""

    def __init__(self, t: float = 1_700_000_000.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


@pytest.fixture
def store(tmp_path: Path) -> Iterator[ClassStore]:
    """A fresh class directory."""
    s = ClassStore(tmp_path / "class")
    try:
        yield s
    finally:
        s.close()


def _design(title: str = "d", kp: str = "10") -> Design:
    return Design(inputs={"Kp": kp, "overshoot_pct": 5.0, "controller": "PD"}, title=title)


# -- the file --------------------------------------------------------------------------------


def test_creates_the_directory_in_wal_mode(tmp_path: Path) -> None:
    """The store creates its directory and one WAL-mode database file in it."""
    d = tmp_path / "a" / "b"
    ClassStore(d).close()
    assert (d / DB_NAME).is_file()
    with sqlite3.connect(d / DB_NAME) as c:
        assert c.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        assert c.execute("PRAGMA user_version").fetchone()[0] == store_mod.SCHEMA_VERSION


def test_refuses_a_newer_schema(tmp_path: Path) -> None:
    """A class directory written by a newer robolab is refused, not rewritten."""
    ClassStore(tmp_path).close()
    with sqlite3.connect(tmp_path / DB_NAME) as c:
        c.execute("PRAGMA user_version = 7")
    with pytest.raises(StoreError) as exc:
        ClassStore(tmp_path)
    assert str(exc.value) == (
        f"the class directory {tmp_path} was written by a newer robolab (schema 7, this "
        "robolab reads 1)"
    )


def test_a_closed_store_refuses_work(tmp_path: Path) -> None:
    """After close(), a new thread's call fails with a clear message."""
    s = ClassStore(tmp_path)
    s.close()
    errors: list[str] = []

    def use() -> None:
        try:
            s.count_connected()
        except StoreError as exc:
            errors.append(str(exc))

    t = threading.Thread(target=use)
    t.start()
    t.join()
    assert errors == [f"the class store {tmp_path / DB_NAME} is closed"]


# -- shared designs --------------------------------------------------------------------------


def test_save_and_load_design(store: ClassStore) -> None:
    """A saved design loads back equal under its code, typed in any accepted way."""
    d = _design("mine")
    code = store.save_design(d)
    assert store.load_design(code) == d
    assert store.load_design(code.lower().replace("-", " ")) == d


def test_load_unknown_code(store: ClassStore) -> None:
    """An unknown code is refused naming the canonical code; a malformed one as malformed."""
    with pytest.raises(ParameterError) as exc:
        store.load_design("k7f29q")
    assert str(exc.value) == "no design with code K7F-29Q in this class"
    assert exc.value.field == "code"
    with pytest.raises(ParameterError) as exc:
        store.load_design("<script>")
    assert str(exc.value) == "a share code is 6 letters and digits like K7F-29Q (got '<script>')"


def test_codes_are_unique_even_when_new_code_collides(
    store: ClassStore, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A drawn code that is taken is drawn again: every design keeps its own code."""
    drawn = iter(["AAA-AAA", "AAA-AAA", "AAA-AAA", "BBB-BBB"])
    monkeypatch.setattr(store_mod, "new_code", lambda: next(drawn))
    assert store.save_design(_design("one")) == "AAA-AAA"
    assert store.save_design(_design("two")) == "BBB-BBB"
    assert store.load_design("AAA-AAA").title == "one"
    assert store.load_design("BBB-BBB").title == "two"


def test_a_tampered_design_row_is_refused(store: ClassStore) -> None:
    """What the database holds is checked again when loaded (the file may be edited)."""
    with sqlite3.connect(store.path) as c:
        c.execute(
            "INSERT INTO designs VALUES ('ZZZ-ZZZ', ?, 0)",
            (_design().to_json().replace('"Kp": "10"', '"Kp": "<script>"'),),
        )
    with pytest.raises(ParameterError) as exc:
        store.load_design("ZZZ-ZZZ")
    assert exc.value.field == "Kp"


# -- progress --------------------------------------------------------------------------------


def test_progress_survives_a_restart(tmp_path: Path) -> None:
    """A student reconnecting after a server restart gets their lesson, step and design back
    (their name matched case-insensitively)."""
    clock = Clock()
    s = ClassStore(tmp_path, clock=clock)
    s.record_progress("Ana Lee", "pd-zero", 0, True, _design("first"))
    clock.t += 60
    s.record_progress("Ana Lee", "pd-zero", 1, False, _design("second", "20"))
    clock.t += 60
    s.record_progress("ana lee", "pd-zero", 2, False)  # no design: the last one is kept
    s.close()

    again = ClassStore(tmp_path)
    try:
        p = again.progress("ANA LEE")
        assert p is not None
        assert (p.name, p.lesson_id, p.step, p.updated) == ("ana lee", "pd-zero", 2, clock.t)
        assert p.design == _design("second", "20")
        assert p.design_error == ""
        assert [(lp.lesson_id, lp.furthest_step, lp.passed_steps) for lp in p.lessons] == [
            ("pd-zero", 2, (0,))
        ]
        assert again.progress("Bob") is None
    finally:
        again.close()


def test_a_pass_is_never_undone(store: ClassStore) -> None:
    """Failing a step's check after passing it keeps the pass."""
    store.record_progress("Ana", "p-only", 1, True)
    store.record_progress("Ana", "p-only", 1, False)
    store.record_progress("Ana", "p-only", 0, False)
    (lp,) = store.all_progress()
    assert (lp.furthest_step, lp.passed_steps) == (1, (1,))


def test_progress_without_lesson_keeps_the_design(store: ClassStore) -> None:
    """A student outside any lesson can still leave a design to come back to."""
    store.record_progress("Ana", None, 0, False, _design("free"))
    p = store.progress("Ana")
    assert p is not None
    assert (p.lesson_id, p.step, p.design, p.lessons) == (None, 0, _design("free"), ())
    assert store.all_progress() == []


def test_a_design_the_table_now_refuses_is_dropped_with_a_reason(store: ClassStore) -> None:
    """A recorded design that no longer passes the checks does not block the reconnect."""
    store.record_progress("Ana", "pd-zero", 1, False, _design())
    bad = _design().to_json().replace('"Kp": "10"', '"Kp": "1e99"')
    with sqlite3.connect(store.path) as c:
        c.execute("UPDATE students SET design = ?", (bad,))
    p = store.progress("Ana")
    assert p is not None
    assert (p.lesson_id, p.step, p.design) == ("pd-zero", 1, None)
    assert p.design_error.startswith("Kp must be a finite number in ")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("", "pd-zero", 0, True), "name must contain a letter, digit or symbol (got '')"),
        (
            ("Ana", "../x", 0, True),
            "lesson must be a lesson id: a lowercase letter or digit, then up to 40 of a-z, 0-9 "
            "and '-' (got '../x')",
        ),
        (("Ana", "pd-zero", -1, True), "step must be a whole number in [0, 999] (got -1)"),
        (("Ana", "pd-zero", 0, 1), "passed must be true or false (got 1)"),
    ],
)
def test_record_progress_refuses(store: ClassStore, args: tuple[Any, ...], message: str) -> None:
    """Bad names, lesson ids, steps and flags are refused before anything is written."""
    with pytest.raises(ParameterError) as exc:
        store.record_progress(*args)
    assert str(exc.value) == message
    assert store.all_progress() == []


def test_script_names_are_stored_verbatim(store: ClassStore) -> None:
    """A name full of markup is stored and returned as the same plain text everywhere."""
    name = '<script>alert("x")</script>'
    store.record_progress(name, "pd-zero", 0, True)
    store.publish(Snapshot("1:1", name))
    p = store.progress(name)
    assert p is not None and p.name == name
    assert store.all_progress()[0].name == name
    assert store.snapshots()[0].name == name
    out = io.StringIO()
    store.export_csv(out)
    assert list(csv.reader(io.StringIO(out.getvalue())))[1][0] == name


def test_export_csv(tmp_path: Path) -> None:
    """The grade book: one row per student and lesson, sorted, steps counted from 1, UTC."""
    clock = Clock(1_700_000_000.0)
    s = ClassStore(tmp_path, clock=clock)
    s.record_progress("Zoë", "pd-zero", 0, True)
    s.record_progress("Zoë", "pd-zero", 1, True)
    clock.t += 3600
    s.record_progress("Zoë", "pd-zero", 3, False)
    s.record_progress("ana", "p-only", 0, False)
    s.record_progress("Ana", "pd-zero", 2, True)
    s.record_progress("=HYPERLINK(1)", "pd-zero", 0, False)
    out = io.StringIO()
    assert s.export_csv(out) == 4
    s.close()
    assert out.getvalue().split("\r\n") == [
        "name,lesson,furthest_step,steps_passed,last_update",
        "'=HYPERLINK(1),pd-zero,1,0,2023-11-14T23:13:20Z",
        "Ana,p-only,1,0,2023-11-14T23:13:20Z",
        "Ana,pd-zero,3,1,2023-11-14T23:13:20Z",
        "Zoë,pd-zero,4,2,2023-11-14T23:13:20Z",
        "",
    ]


# -- threads and processes -------------------------------------------------------------------


def test_many_threads_share_one_store(store: ClassStore) -> None:
    """Eight threads writing designs, progress and presence at once lose nothing."""
    codes: dict[str, str] = {}
    errors: list[BaseException] = []
    lock = threading.Lock()
    start = threading.Barrier(8)

    def work(t: int) -> None:
        try:
            start.wait(WAIT)
            for i in range(25):
                code = store.save_design(_design(f"t{t}-{i}"))
                with lock:
                    codes[code] = f"t{t}-{i}"
                store.record_progress(f"Student {t}", "pd-zero", i, i % 2 == 0)
                store.publish(Snapshot(f"{os.getpid()}:{t}", f"Student {t}", step=i))
        except BaseException as exc:
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(t,)) for t in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    assert len(codes) == 200
    assert all(store.load_design(c).title == title for c, title in codes.items())
    rows = store.all_progress()
    assert [(r.name, r.furthest_step, len(r.passed_steps)) for r in rows] == [
        (f"Student {t}", 24, 13) for t in range(8)
    ]
    assert [s.step for s in store.snapshots()] == [24] * 8
    assert store.count_connected() == 8


def _writer_process(directory: str, proc: int, results: Any) -> None:
    s = ClassStore(Path(directory))
    out: list[tuple[str, str]] = []

    def work(t: int) -> None:
        for i in range(20):
            title = f"p{proc}-t{t}-{i}"
            out.append((s.save_design(_design(title)), title))
            s.record_progress(f"P{proc} T{t}", "pd-zero", i, True)

    threads = [threading.Thread(target=work, args=(t,)) for t in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    s.close()
    results.put(out)


def test_two_processes_share_one_store(tmp_path: Path) -> None:
    """Two processes of four threads each write at once; every write is there after."""
    results = FORK.Queue()
    procs = [
        FORK.Process(target=_writer_process, args=(str(tmp_path), p, results)) for p in range(2)
    ]
    for p in procs:
        p.start()
    saved = [results.get(timeout=WAIT) for _ in procs]
    for p in procs:
        p.join(WAIT)
        assert p.exitcode == 0
    s = ClassStore(tmp_path)
    try:
        pairs = [pair for chunk in saved for pair in chunk]
        assert len(pairs) == len({code for code, _ in pairs}) == 160
        assert all(s.load_design(code).title == title for code, title in pairs)
        rows = s.all_progress()
        assert len(rows) == 8
        assert all(r.furthest_step == 19 and len(r.passed_steps) == 20 for r in rows)
    finally:
        s.close()


# -- presence and seats ----------------------------------------------------------------------


def _claimer_process(
    directory: str, proc: int, start: Any, results: Any, release: Any, threads: int
) -> None:
    s = ClassStore(Path(directory))

    def claim(t: int) -> None:
        start.wait(WAIT)
        results.put((f"{os.getpid()}:{t}", s.claim_seat(s.session_key(t), 10, name=f"S{proc}.{t}")))

    ts = [threading.Thread(target=claim, args=(t,)) for t in range(threads)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    release.wait(WAIT)
    os._exit(0)  # die without closing: the rows stay "connected" in the file


def test_twenty_claimers_ten_seats(tmp_path: Path) -> None:
    """20 sessions in 4 processes claim 10 seats at once: exactly 10 get one; when their
    processes die, their seats are free again."""
    ClassStore(tmp_path).close()
    start = FORK.Barrier(20)
    results = FORK.Queue()
    release = FORK.Event()
    procs = [
        FORK.Process(target=_claimer_process, args=(str(tmp_path), p, start, results, release, 5))
        for p in range(4)
    ]
    for p in procs:
        p.start()
    try:
        claims = [results.get(timeout=WAIT) for _ in range(20)]
        s = ClassStore(tmp_path)
        assert sum(ok for _, ok in claims) == 10
        assert s.count_connected() == 10
        seated = {k for k, ok in claims if ok}
        assert {snap.session_key for snap in s.snapshots() if snap.connected} == seated
        assert not s.claim_seat("late:1", 10)
    finally:
        release.set()
        for p in procs:
            p.join(WAIT)
    assert [p.exitcode for p in procs] == [0, 0, 0, 0]
    assert s.count_connected() == 0  # their pids are gone
    assert s.claim_seat("late:1", 10)
    s.close()


def test_threads_race_for_seats_in_one_process(store: ClassStore) -> None:
    """20 threads of one process claim 10 seats: exactly 10 win."""
    start = threading.Barrier(20)
    wins: list[bool] = []

    def claim(i: int) -> None:
        start.wait(WAIT)
        wins.append(store.claim_seat(f"t:{i}", 10))

    threads = [threading.Thread(target=claim, args=(i,)) for i in range(20)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sorted(wins) == [False] * 10 + [True] * 10
    assert store.count_connected() == 10


def test_claim_seat_is_idempotent_and_freed_by_disconnect(store: ClassStore) -> None:
    """A seated session claiming again keeps its seat; a disconnect frees it at once."""
    assert store.claim_seat("a:1", 1)
    assert store.claim_seat("a:1", 1)
    assert not store.claim_seat("a:2", 1)
    store.disconnect("a:1")
    assert store.count_connected() == 0
    assert store.claim_seat("a:2", 1)


def test_claim_seat_refuses_a_bad_limit(store: ClassStore) -> None:
    """The limit is a whole number >= 1."""
    for bad in (0, -3, 2.5, True):
        with pytest.raises(ParameterError) as exc:
            store.claim_seat("a:1", bad)  # type: ignore[arg-type]
        assert str(exc.value) == f"limit must be a whole number >= 1 (got {bad!r})"


def test_a_silent_owner_loses_its_sessions(tmp_path: Path) -> None:
    """Sessions of an owner whose heartbeat is older than stale_after are not connected
    (a hung process), are reported disconnected, and come back when it beats again."""
    clock = Clock()
    a = ClassStore(tmp_path, stale_after=1000.0, clock=clock)
    b = ClassStore(tmp_path, stale_after=1000.0, clock=clock)
    try:
        a.publish(Snapshot("a:1", "Ana"))
        assert b.count_connected() == 1
        before = clock.t
        clock.t += 1001.0
        assert b.count_connected() == 0
        assert [(s.session_key, s.connected) for s in b.snapshots()] == [("a:1", False)]
        assert [s.session_key for s in b.snapshots(since=before)] == ["a:1"]  # marked
        assert b.claim_seat("b:1", 1)
        a.beat()
        a.publish(Snapshot("a:1", "Ana"))
        assert b.count_connected() == 2
    finally:
        a.close()
        b.close()


def test_publish_and_snapshots(tmp_path: Path) -> None:
    """Snapshots come back as published, sorted by name then key, filtered by since."""
    clock = Clock()
    s = ClassStore(tmp_path, clock=clock)
    snap = Snapshot(
        "9:1",
        "bob",
        lesson_id="pd-zero",
        lesson_title="The PD zero",
        step=2,
        checks_passed=1,
        robot="single_link",
        controller="PD",
        gains=(12.5, 0.25, 0.0),
        overshoot_met=True,
        settling_met=False,
        poles=((-2.0, 3.5), (-2.0, -3.5), (-40.0, 0.0)),
        spec_region=(0.69, 4.0),
    )
    s.publish(snap)
    clock.t += 1
    s.publish(Snapshot("9:2", "Ana"))
    clock.t += 1
    s.publish(Snapshot("9:3", "ana"))
    got = s.snapshots()
    assert [g.session_key for g in got] == ["9:2", "9:3", "9:1"]
    assert got[2] == Snapshot(**{**snap.__dict__, "updated": clock.t - 2})
    assert [g.session_key for g in s.snapshots(since=clock.t - 1.5)] == ["9:2", "9:3"]
    assert s.snapshots(since=clock.t) == []
    s.close()


def test_disconnect_is_final_for_the_same_owner(tmp_path: Path) -> None:
    """A late publish of a disconnected session does not bring it back; the same key
    published by another owner (a reused pid after a restart) is a new session."""
    a = ClassStore(tmp_path)
    b = ClassStore(tmp_path)
    try:
        a.publish(Snapshot("7:1", "Ana"))
        a.disconnect("7:1")
        a.publish(Snapshot("7:1", "Ana", step=3))
        (snap,) = a.snapshots()
        assert (snap.connected, snap.step) == (False, 3)
        assert a.count_connected() == 0
        b.publish(Snapshot("7:1", "Bea"))
        assert a.count_connected() == 1
    finally:
        a.close()
        b.close()


def test_close_disconnects_own_sessions(tmp_path: Path) -> None:
    """A store closed on shutdown frees its sessions' seats at once."""
    a = ClassStore(tmp_path)
    b = ClassStore(tmp_path)
    a.claim_seat("a:1", 5)
    a.publish(Snapshot("a:2", "x"))
    b.publish(Snapshot("b:1", "y"))
    assert b.count_connected() == 3
    a.close()
    assert b.count_connected() == 1
    b.close()


def test_prune_forgets_old_disconnected_sessions(tmp_path: Path) -> None:
    """prune() removes disconnected rows older than its time, never connected ones."""
    clock = Clock()
    s = ClassStore(tmp_path, clock=clock)
    s.publish(Snapshot("1:1", "a"))
    s.publish(Snapshot("1:2", "b"))
    s.disconnect("1:1")
    clock.t += 10
    assert s.prune(clock.t - 5) == 1
    assert [x.session_key for x in s.snapshots()] == ["1:2"]
    s.close()


def test_publish_checks_its_input(store: ClassStore) -> None:
    """A bad session key or a non-Snapshot is refused."""
    with pytest.raises(ParameterError) as exc:
        store.publish(Snapshot("", "Ana"))
    assert str(exc.value) == "session_key must be 1 to 64 printable characters (got '')"
    with pytest.raises(ParameterError) as exc:
        store.publish({"session_key": "1:1"})  # type: ignore[arg-type]
    assert str(exc.value) == "snapshot must be a Snapshot (got a dict)"


def test_heartbeat_thread_keeps_an_idle_session(tmp_path: Path) -> None:
    """An owner that publishes once keeps its heartbeat fresh from its own thread."""
    clock = Clock()
    a = ClassStore(tmp_path, stale_after=0.2, clock=clock)
    b = ClassStore(tmp_path, stale_after=0.2, clock=clock)
    try:
        a.publish(Snapshot("a:1", "Ana"))
        first = clock.t
        clock.t += 10.0  # far beyond stale_after: only a new heartbeat keeps a:1
        with sqlite3.connect(a.path) as c:
            for _ in range(int(WAIT / 0.05)):
                (hb,) = c.execute("SELECT max(heartbeat) FROM owners").fetchone()
                if hb > first:
                    break
                threading.Event().wait(0.05)
        assert b.count_connected() == 1
    finally:
        a.close()
        b.close()
