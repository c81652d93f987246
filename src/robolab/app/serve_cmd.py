"""``robolab serve``: run the live design studio for a class.

Wired into :mod:`robolab.cli` as ``add_arguments(parser)`` and ``run(args) -> int``.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from typing import Any

from ..errors import RobolabError

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``robolab serve``."""
    parser.description = (
        "Run the live design studio. Every student who opens the printed address gets a "
        "private studio (motor, specs, controller, root locus, step response, 3D arm). "
        "Runs offline: nothing is fetched from the internet. Stop it with Ctrl-C."
    )
    parser.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to listen on (default 127.0.0.1: this machine only). Use 0.0.0.0 to "
        "let students on the same network connect; the LAN address to type is printed.",
    )
    parser.add_argument(
        "--port",
        type=int,
        default=8080,
        help="TCP port (default 8080). If it is busy the next free port is used and "
        "printed; 0 picks any free port.",
    )
    parser.add_argument(
        "--robot",
        default="single_link",
        metavar="NAME|PATH.urdf",
        help="robot shown in 3D: single_link (default; its joint plays the step response of "
        "the single-joint design), planar_2r, or an example-robot-data arm (panda, ur5, ur3, "
        "ur10, kinova, xarm7, z1), or a path to a .urdf file. Robots with two or more joints "
        "get independent-joint, computed-torque and Cartesian control, animated live. "
        "Students can switch robots in the page (catalogue names only).",
    )
    parser.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="studio processes sharing the port (default: one per CPU core, here "
        f"{_default_workers()}). Each student's studio lives in one of them; more processes use "
        "more cores for a large class. 1 runs everything in this process.",
    )
    parser.add_argument(
        "--lesson",
        default=None,
        metavar="ID",
        help="open this lesson (e.g. pd-zero) in every student's lesson pane; without it the "
        "pane offers all lessons of the lessons/ folder (env ROBOLAB_LESSONS overrides it).",
    )


def _default_workers() -> int:
    from .workers import default_workers

    return default_workers()


class _Running:
    """What ``run`` serves with: one in-process studio, or several worker processes."""

    def __init__(self, args: argparse.Namespace, workers: int) -> None:
        self.workers = workers
        self.studio: Any = None
        self.pool: Any = None
        if workers == 1:
            from .server import Studio

            self.studio = Studio(
                host=args.host, port=args.port, robot=args.robot, lesson=args.lesson
            )
            self.port, self.port_moved = self.studio.port, self.studio.port_moved
            self.lesson, self.lesson_warning = self.studio.lesson, self.studio.lesson_warning
            return
        from ..lessons import find_lesson, load_lessons_report
        from .scene import resolve_robot
        from .workers import WorkerOptions, Workers

        # Refuse a bad robot or lesson here, with the one-process messages, before any
        # worker starts.
        resolve_robot(args.robot)
        lessons, problems = load_lessons_report()
        self.lesson = find_lesson(args.lesson, lessons) if args.lesson else None
        self.lesson_warning = "" if not problems else f"lessons not loaded: {problems[0]}"
        opts = WorkerOptions(host=args.host, port=args.port, robot=args.robot, lesson=args.lesson)
        self.pool = Workers(opts, workers)
        self.port, self.port_moved = self.pool.port, self.pool.port_moved

    def url(self, host: str) -> str:
        shown = "127.0.0.1" if host in ("0.0.0.0", "") else host
        return f"http://{shown}:{self.port}/"

    def stop(self) -> None:
        if self.studio is not None:
            self.studio.stop()
        if self.pool is not None:
            self.pool.stop()


def run(args: argparse.Namespace) -> int:
    """Start the studio, print where to open it, serve until Ctrl-C (or SIGTERM)."""
    from .server import lan_addresses

    if not 0 <= int(args.port) <= 65535:
        print(f"robolab serve: --port must be in 0..65535 (got {args.port})", file=sys.stderr)
        return 2
    workers = _default_workers() if args.workers is None else int(args.workers)
    if not 1 <= workers <= 64:
        print(f"robolab serve: --workers must be in 1..64 (got {workers})", file=sys.stderr)
        return 2
    from .workers import reuse_port_supported

    if workers > 1 and not reuse_port_supported():
        print("robolab serve: several workers need Linux; serving with one.", file=sys.stderr)
        workers = 1
    try:
        studio = _Running(args, workers)
    except RobolabError as exc:
        print(f"robolab serve: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"robolab serve: cannot listen on {args.host}:{args.port}: {exc}", file=sys.stderr)
        return 2
    except (RuntimeError, TimeoutError) as exc:
        print(f"robolab serve: {exc}", file=sys.stderr)
        return 1

    if studio.port_moved:
        print(f"robolab serve: port {args.port} is busy; using port {studio.port} instead.")
    print(f"robolab studio is running. Open {studio.url(args.host)} in a browser.")
    if workers > 1:
        print(f"Serving with {workers} studio processes (one per core), each student in one.")
    if args.host in ("0.0.0.0", ""):
        lan = [f"http://{a}:{studio.port}/" for a in lan_addresses()]
        if lan:
            print("Students on the same network type: " + "  or  ".join(lan))
        else:
            print("No network address found: only this machine can connect.")
    if studio.lesson is not None:
        print(f"Every student starts with the lesson {studio.lesson.title!r}.")
    elif studio.lesson_warning:
        print(f"robolab serve: {studio.lesson_warning}")
    print("Press Ctrl-C to stop.", flush=True)

    stop = threading.Event()

    def on_signal(signum: int, _frame: Any) -> None:
        stop.set()

    old = signal.signal(signal.SIGTERM, on_signal)
    try:
        while not stop.wait(0.5):
            pass
    except KeyboardInterrupt:
        pass
    finally:
        # A second Ctrl-C (or the terminal's SIGINT reaching us twice) must not cut the
        # shutdown short and leave worker processes behind.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, old)
        print("\nrobolab serve: stopping…", flush=True)
        studio.stop()
        print("robolab serve: stopped.", flush=True)
    return 0
