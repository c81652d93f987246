"""One studio process's link to the class directory (:mod:`robolab.classroom.store`).

Every studio process (each worker of ``robolab serve --workers N``) opens the class
directory's SQLite database once; its sessions reach it only through this link:

- :meth:`ClassLink.publish` hands a session's snapshot to one publisher thread per process,
  which writes the newest snapshot of each session at most :data:`PUBLISH_HZ` times a second
  (a frame never waits for SQLite: the worker thread only stores it in a dict);
- seats (``--max-students``), shared designs (codes), lesson progress and a reconnecting
  student's last state are plain calls (they happen on clicks, not on every frame).

Without a class directory (``Studio`` in tests, ``--class-dir ''``) the link is
:data:`NO_CLASS`: publishing does nothing, codes are refused with a message and designs can
still be downloaded and opened as files.
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import ParameterError, RobolabError

if TYPE_CHECKING:
    from ..classroom import ClassStore, Design, Progress, Snapshot

__all__ = ["NO_CLASS", "PUBLISH_HZ", "ClassLink"]

_log = logging.getLogger("robolab.app")

PUBLISH_HZ = 2.0
"""Snapshots written per session and second at most (the dashboard reads twice a second;
each tick writes all of a process's changed sessions in one transaction)."""
PROGRESS_S = 3.0
"""Seconds between two saves of a named student's design and lesson step (a lesson step
opened or passed is saved at the next publish)."""


class ClassLink:
    """The class directory as this process's sessions use it (see the module docstring)."""

    def __init__(self, directory: Path | str | None, *, max_students: int | None = None) -> None:
        self.directory = Path(directory) if directory else None
        """The class directory (None: no class features that need one)."""
        self.max_students = max_students
        """Seats across all studio processes (None: no limit)."""
        self._store: ClassStore | None = None
        if self.directory is not None:
            from ..classroom import ClassStore

            self._store = ClassStore(self.directory)
        self._numbers = itertools.count(1)
        self._cond = threading.Condition()
        self._pending: dict[str, tuple[Callable[[], Snapshot], Any, bool]] = {}
        self._saved: dict[str, float] = {}
        self._progress: dict[str, Any] = {}  # the newest progress callable per session
        # Progress writes in the order they were decided. Why: the publisher thread takes a
        # session's progress (a snapshot of its values) and writes it some time later (SQLite
        # on a busy laptop: milliseconds to seconds); a tab closing meanwhile has leave()
        # write its newest progress, and the publisher's older write then landed after it:
        # the returning student got an older design (seen once in CI). Under this lock the
        # publisher writes only for a session still open (leave() pops it), and leave()
        # writes after any write the publisher has begun.
        self._progress_lock = threading.Lock()
        self._closed = False
        self._thread: threading.Thread | None = None
        if self._store is not None:
            self._thread = threading.Thread(
                target=self._publisher, name="robolab-class-publisher", daemon=True
            )
            self._thread.start()

    @property
    def enabled(self) -> bool:
        """Whether a class directory is open."""
        return self._store is not None

    @property
    def store(self) -> ClassStore | None:
        """The store (None without a class directory)."""
        return self._store

    def new_session(self) -> tuple[str, int]:
        """(session key unique across processes, student number for the default name)."""
        from ..classroom import ClassStore

        n = next(self._numbers)
        return ClassStore.session_key(n), n

    # -- seats ----------------------------------------------------------------------------

    def claim_seat(self, key: str) -> bool:
        """Whether session ``key`` may join (always without ``--max-students``)."""
        if self.max_students is None or self._store is None:
            return True
        try:
            return self._store.claim_seat(key, self.max_students)
        except RobolabError as exc:  # a broken class directory must not lock students out
            _log.error("robolab: seat check failed, letting the student in: %s", exc)
            return True

    def leave(self, key: str) -> None:
        """Session ``key`` ended (its tab closed): drop its pending snapshot, free its seat."""
        with self._progress_lock:
            with self._cond:
                self._pending.pop(key, None)
                self._saved.pop(key, None)
                progress = self._progress.pop(key, None)
            if progress is not None and self._store is not None:
                # The tab closed: its newest design and step are kept for the student's return.
                with contextlib.suppress(Exception):
                    self._store.record_progress(*progress())
        if self._store is not None:
            with contextlib.suppress(RobolabError):
                self._store.disconnect(key)

    # -- live presence --------------------------------------------------------------------

    def publish(self, snapshot: Snapshot) -> None:
        """Queue the newest snapshot of a session (written by the publisher thread)."""
        self.publish_lazy(snapshot.session_key, lambda: snapshot)

    def publish_lazy(
        self,
        key: str,
        make: Callable[[], Snapshot],
        progress: Callable[[], tuple[str, str | None, int, bool, Design | None]] | None = None,
        *,
        urgent: bool = False,
    ) -> None:
        """Queue ``make`` for session ``key``: the publisher thread calls the newest one when
        the session's turn comes (the frame that queued it does not pay for building it).

        ``progress`` gives (name, lesson id, step, passed, design) of a student who gave
        their name: saved every :data:`PROGRESS_S` seconds, and at the next turn when
        ``urgent`` (a lesson step opened or passed).
        """
        if self._store is None:
            return
        with self._cond:
            old = self._pending.get(key)
            was_urgent = bool(old and old[2])
            self._pending[key] = (make, progress, urgent or was_urgent)
            self._progress[key] = progress
            self._cond.notify()

    def _publisher(self) -> None:
        store = self._store
        assert store is not None  # the thread is started only with a store, which stays
        period = 1.0 / PUBLISH_HZ
        last_tick = -period
        while True:
            with self._cond:
                self._cond.wait_for(lambda: self._closed or bool(self._pending))
                if self._closed:
                    return
                now = time.monotonic()
                # A tick writes every session that changed since the last one, so each
                # session is written at most PUBLISH_HZ times a second; an urgent one (a
                # lesson step opened or passed) does not wait for the tick.
                if now - last_tick >= period:
                    due, self._pending = self._pending, {}
                    last_tick = now
                else:
                    due = {k: v for k, v in self._pending.items() if v[2]}
                    for k in due:
                        del self._pending[k]
                wait = 0.0 if due else max(0.0, last_tick + period - now)
            # Every due snapshot of this process in one transaction (one commit, not one per
            # student: sqlite's commit was 5 % of a worker's CPU with 30 students, issue 11).
            snapshots = []
            for make, _progress, _urgent in due.values():
                try:
                    snapshots.append(make())
                except Exception:  # a bug in a snapshot must not stop the class's publisher
                    _log.exception("robolab: building a snapshot failed")
            try:
                store.publish_many(snapshots)
            except RobolabError as exc:
                _log.warning("robolab: could not publish the snapshots: %s", exc)
            for key, (_make, progress, urgent) in due.items():
                if progress is None or not (
                    urgent or now - self._saved.get(key, -PROGRESS_S) >= PROGRESS_S
                ):
                    continue
                with self._progress_lock:  # see __init__: never after leave()'s write
                    with self._cond:
                        if key not in self._progress:
                            continue  # the tab closed: leave() saved its newest progress
                        self._saved[key] = now
                    try:
                        store.record_progress(*progress())
                    except RobolabError as exc:
                        _log.warning("robolab: could not save a student's progress: %s", exc)
                    except Exception:
                        _log.exception("robolab: building a student's progress failed")
            if wait:
                time.sleep(wait)

    # -- designs and progress ---------------------------------------------------------------

    def _need_store(self) -> ClassStore:
        if self._store is None:
            raise ParameterError(
                "share codes need a class directory (robolab serve --class-dir); download the "
                "design as a file instead",
                "code",
            )
        return self._store

    def save_design(self, design: Design) -> str:
        """Store ``design``; its new share code."""
        return self._need_store().save_design(design)

    def load_design(self, code: str) -> Design:
        """The design of share code ``code`` (ParameterError naming what is wrong)."""
        from ..classroom import normalise_code

        return self._need_store().load_design(normalise_code(code))

    def record_progress(
        self, name: str, lesson_id: str, step: int, passed: bool, design: Design | None
    ) -> None:
        """Note that ``name`` reached ``step`` of ``lesson_id`` (and whether it passed)."""
        if self._store is None or not name:
            return
        try:
            self._store.record_progress(name, lesson_id, step, passed, design)
        except RobolabError as exc:
            _log.warning("robolab: could not record progress: %s", exc)

    def progress(self, name: str) -> Progress | None:
        """Where ``name`` left off (None: a new student, or no class directory)."""
        if self._store is None or not name:
            return None
        try:
            return self._store.progress(name)
        except RobolabError as exc:
            _log.warning("robolab: could not read progress: %s", exc)
            return None

    def close(self) -> None:
        """Stop the publisher and close the store (its sessions count as disconnected)."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        if self._thread is not None:
            self._thread.join(5)
        if self._store is not None:
            self._store.close()


class _NoClass(ClassLink):
    def __init__(self) -> None:
        super().__init__(None)


NO_CLASS: Any = _NoClass()
"""The link of a studio without a class directory."""


def design_file_name(title: str | None) -> str:
    """A safe download name for a design ("robolab-design.json" or from its title)."""
    import re

    stem = re.sub(r"[^A-Za-z0-9_-]+", "-", (title or "").strip()).strip("-")[:40]
    return f"{stem or 'robolab-design'}.json"
