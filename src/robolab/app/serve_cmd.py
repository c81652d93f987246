"""``robolab serve``: run the live design studio for a class.

Wired into :mod:`robolab.cli` as ``add_arguments(parser)`` and ``run(args) -> int``.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
from pathlib import Path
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
        "--no-pin",
        dest="pin",
        action="store_false",
        help="with several workers, let the scheduler move them between cores (default: each "
        "worker stays on a core of its own when there are enough cores; its threads then hand "
        "the interpreter lock over without crossing cores)",
    )
    parser.add_argument(
        "--lesson",
        default=None,
        metavar="ID",
        help="open this lesson (e.g. pd-zero) in every student's lesson pane; without it the "
        "pane offers all lessons of the lessons/ folder (env ROBOLAB_LESSONS overrides it).",
    )
    _add_browser_arguments(parser)
    _add_class_arguments(parser)


def _default_workers() -> int:
    from .workers import default_workers

    return default_workers()


class _Running:
    """What ``run`` serves with: one in-process studio, or several worker processes."""

    def __init__(self, args: argparse.Namespace, workers: int, klass: _Class) -> None:
        self.workers = workers
        self.studio: Any = None
        self.pool: Any = None
        if workers == 1:
            from .server import Studio

            self.studio = Studio(
                host=args.host,
                port=args.port,
                robot=args.robot,
                lesson=args.lesson,
                class_dir=klass.directory,
                max_students=klass.max_students,
                design=klass.design,
            )
            self.port, self.port_moved = self.studio.port, self.studio.port_moved
            self.lesson, self.lesson_warning = self.studio.lesson, self.studio.lesson_warning
            from .heap import freeze_startup

            freeze_startup()  # `robolab serve` only serves from here on (see heap.py)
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
        opts = WorkerOptions(
            host=args.host,
            port=args.port,
            robot=args.robot,
            lesson=args.lesson,
            extra=klass.studio_options(),
        )
        self.pool = Workers(
            opts,
            workers,
            pin=getattr(args, "pin", True),
            balance=os.environ.get("ROBOLAB_HANDOFF", "1") != "0",
        )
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
        klass = _Class.from_args(args)
        studio = _Running(args, workers, klass)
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
        pool = getattr(studio, "pool", None)
        pinned = pool is not None and all(c is not None for c in pool.cpus)
        where = "each on a core of its own" if pinned else "sharing the cores"
        print(f"Serving with {workers} studio processes ({where}), each student in one.")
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
    dashboard = _start_dashboard(args, klass, studio)
    _announce_and_open(args, studio.url(args.host))
    stop = threading.Event()

    def on_signal(signum: int, _frame: Any) -> None:
        stop.set()

    # Ctrl-C and SIGTERM set the same event from here on: a signal that arrives the moment
    # "Press Ctrl-C" is printed still stops everything cleanly.
    old = signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    try:
        print("Press Ctrl-C to stop.", flush=True)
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
        if dashboard is not None:
            dashboard.stop()
        studio.stop()
        print("robolab serve: stopped.", flush=True)
    return 0


# -- the browser and presentation mode (issue 15) ------------------------------------------


def _add_browser_arguments(parser: argparse.ArgumentParser) -> None:
    """``--present``, ``--show`` and ``--no-browser``."""
    parser.add_argument(
        "--present",
        action="store_true",
        help="presentation mode (large type, thick lines, darker colours) for the instructor's "
        "own tab: the address opened and printed for this machine carries ?present=1; "
        "students' tabs are unchanged (any tab can tick View > Presentation mode).",
    )
    show = parser.add_mutually_exclusive_group()
    show.add_argument(
        "--show",
        dest="browser",
        action="store_const",
        const=True,
        default=None,
        help="open the studio in this machine's web browser (the default when run from a "
        "terminal with a display; never with a --host other than this machine, without a "
        "display, or when the output is not a terminal, as in tests and CI).",
    )
    show.add_argument(
        "--no-browser",
        dest="browser",
        action="store_const",
        const=False,
        help="do not open a web browser.",
    )


def present_url(url: str) -> str:
    """``url`` with the presentation flag (``?present=1``)."""
    return url + ("&" if "?" in url else "?") + "present=1"


def is_loopback(host: str) -> bool:
    """Whether ``host`` names this machine only (127.0.0.0/8, ::1, localhost)."""
    import ipaddress

    if host.strip().lower() in ("localhost", "localhost."):
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def browser_decision(
    wanted: bool | None,
    host: str,
    *,
    tty: bool,
    platform: str,
    environ: Any,
) -> tuple[bool, str]:
    """(open a browser?, why not) for ``robolab serve``: ``wanted`` is ``--show`` (True),
    ``--no-browser`` (False) or neither (None: open). Never for a ``host`` other than this
    machine, when stdout is not a terminal (tests, CI, a service), in CI (``CI`` set), or on
    Linux without a display (no ``DISPLAY`` nor ``WAYLAND_DISPLAY``)."""
    if wanted is False:
        return False, "--no-browser"
    if not is_loopback(host):
        return False, f"--host {host} is not this machine only"
    if not tty:
        return False, "the output is not a terminal"
    if environ.get("CI"):
        return False, "CI is set"
    if platform.startswith("linux") and not (
        environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY")
    ):
        return False, "no display (DISPLAY and WAYLAND_DISPLAY are unset)"
    return True, ""


def _announce_and_open(args: argparse.Namespace, url: str) -> None:
    import os

    present = bool(getattr(args, "present", False))
    mine = present_url(url) if present else url
    if present:
        print(f"Presentation mode for your own tab: {mine}")
    ok, why = browser_decision(
        getattr(args, "browser", None),
        args.host,
        tty=sys.stdout.isatty(),
        platform=sys.platform,
        environ=os.environ,
    )
    if not ok:
        if getattr(args, "browser", None):
            print(f"robolab serve: not opening a browser: {why}.")
        return
    import webbrowser

    # In a thread: some browsers' launchers block until they exit.
    threading.Thread(
        target=lambda: webbrowser.open(mine, new=2), name="robolab-browser", daemon=True
    ).start()
    print("Opening the studio in your web browser (--no-browser to stop that).")


# -- the class: its directory, seats, shared designs, the dashboard (issue 13) ---------------


def _add_class_arguments(parser: argparse.ArgumentParser) -> None:
    """``--class-dir``, ``--max-students``, ``--open``, the dashboard's options."""
    from ..classroom.cli import default_class_dir

    parser.add_argument(
        "--class-dir",
        default=None,
        metavar="DIR",
        help="the class directory: students' names and lesson progress, shared designs (their "
        f"codes), what the dashboard shows (default {default_class_dir()}; '' for none). It "
        "survives a restart: a student who comes back with the same name continues.",
    )
    parser.add_argument(
        "--max-students",
        type=int,
        default=None,
        metavar="N",
        help="take at most N students at a time; the next tab gets a friendly 'class is full' "
        "page instead of slowing everyone down.",
    )
    parser.add_argument(
        "--open",
        default=None,
        metavar="CODE|FILE",
        help="every student starts from this shared design: a share code of the class "
        "directory (K7F-29Q) or a design file (.json).",
    )
    parser.add_argument(
        "--dashboard-port",
        type=int,
        default=0,
        metavar="PORT",
        help="port of the instructor's dashboard (default: any free one, printed).",
    )
    parser.add_argument(
        "--instructor-token",
        action="store_true",
        help="serve the dashboard on --host too, under a secret address (printed) that only "
        "the instructor knows, e.g. to open it on a tablet; without it the dashboard listens on "
        "this machine only (127.0.0.1) and no student device can reach it.",
    )
    parser.add_argument(
        "--no-dashboard", action="store_true", help="do not start the instructor's dashboard."
    )


class _Class:
    """The class options of one ``robolab serve``, checked before anything starts."""

    def __init__(self, directory: str | None, max_students: int | None, design: Any) -> None:
        self.directory = directory
        self.max_students = max_students
        self.design = design

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> _Class:
        from ..classroom.cli import default_class_dir
        from ..errors import ParameterError

        directory = default_class_dir() if args.class_dir is None else args.class_dir
        directory = str(directory) if str(directory).strip() else None
        n = args.max_students
        if n is not None and not 1 <= n <= 10_000:
            raise ParameterError(f"--max-students must be in 1..10000 (got {n})", "max_students")
        if n is not None and directory is None:
            raise ParameterError("--max-students needs a class directory (--class-dir)")
        design = open_design(args.open, directory) if args.open else None
        return cls(directory, n, design)

    def studio_options(self) -> tuple[tuple[str, Any], ...]:
        """Studio keyword arguments for a worker process (the design as JSON: picklable)."""
        out: list[tuple[str, Any]] = [
            ("class_dir", self.directory),
            ("max_students", self.max_students),
        ]
        if self.design is not None:
            out.append(("design_json", self.design.to_json()))
        return tuple(out)


def open_design(text: str, class_dir: str | Path | None) -> Any:
    """The design ``--open`` names: a file path (``.json``, or any existing file) or a share
    code of the class directory. Raises ParameterError saying what is wrong."""
    from ..classroom import ClassStore, Design, normalise_code
    from ..errors import ParameterError

    path = Path(text).expanduser()
    if path.suffix.lower() == ".json" or path.is_file():
        try:
            data = path.read_bytes()
        except OSError as exc:
            raise ParameterError(f"cannot read the design file {text!r}: {exc}", "open") from None
        return Design.from_json(data)
    code = normalise_code(text)
    if class_dir is None:
        raise ParameterError("a share code needs the class directory (--class-dir)", "open")
    with ClassStore(Path(class_dir)) as store:
        return store.load_design(code)


def _start_dashboard(args: argparse.Namespace, klass: _Class, studio: Any) -> Any:
    """Start the instructor's dashboard and print its address (and the students' QR code)."""
    from .server import lan_addresses

    lan = (
        [f"http://{a}:{studio.port}/" for a in lan_addresses()]
        if args.host in ("0.0.0.0", "")
        else []
    )
    if lan:
        from ..classroom.qr import qr_terminal

        print("Students can also scan:\n" + qr_terminal(lan[0]))
    if args.no_dashboard or klass.directory is None:
        return None
    from ..lessons import load_lessons_report
    from .dashboard import Dashboard, new_token
    from .scene import resolve_robot

    token = new_token() if args.instructor_token else None
    try:
        dash = Dashboard(
            klass.directory,
            host=args.host if token else "127.0.0.1",
            port=int(args.dashboard_port),
            token=token,
            student_urls=tuple(lan) or (studio.url(args.host),),
            robot=resolve_robot(args.robot),
            lessons=load_lessons_report()[0],
        )
    except (OSError, RobolabError) as exc:
        print(f"robolab serve: no instructor dashboard: {exc}", file=sys.stderr)
        return None
    where = "keep this address to yourself" if token else "this machine only"
    print(f"Instructor dashboard ({where}): {dash.url}")
    return dash
