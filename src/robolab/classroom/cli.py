"""``robolab class``: the class directory from the command line.

- ``robolab class export --csv`` writes the grade book (one row per student and lesson:
  name, lesson, furthest step, steps passed, last update; see
  :meth:`robolab.classroom.store.ClassStore.export_csv`) to stdout, or to ``--out FILE``
  (UTF-8 with a byte-order mark, so spreadsheets read accents; replaced atomically).

``--class-dir DIR`` reads another class directory (default: :func:`default_class_dir`,
``$XDG_DATA_HOME/robolab/class``, else ``~/.local/share/robolab/class``). Exit 0 on success,
1 when the class directory has no database or cannot be read, 2 on bad usage.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

from ..errors import RobolabError
from .store import DB_NAME, ClassStore

__all__ = ["add_arguments", "default_class_dir", "run"]


def default_class_dir() -> Path:
    """Where ``robolab serve`` keeps the class: ``$XDG_DATA_HOME/robolab/class`` when
    ``XDG_DATA_HOME`` is set to an absolute path, else ``~/.local/share/robolab/class``."""
    xdg = os.environ.get("XDG_DATA_HOME", "")
    base = Path(xdg) if xdg and Path(xdg).is_absolute() else Path.home() / ".local" / "share"
    return base / "robolab" / "class"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``robolab class``."""
    sub = parser.add_subparsers(dest="class_command", metavar="ACTION")
    sub.required = True
    p = sub.add_parser(
        "export",
        help="write the grade book (progress per student and lesson)",
        description="Write the grade book: one row per student and lesson (name, lesson, "
        "furthest step, steps passed, last update in UTC).",
    )
    p.add_argument("--csv", action="store_true", help="as CSV (the only format so far)")
    p.add_argument(
        "--class-dir",
        type=Path,
        default=None,
        metavar="DIR",
        help="class directory (default: $XDG_DATA_HOME/robolab/class or "
        "~/.local/share/robolab/class)",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="FILE",
        help="write to FILE (replaced atomically) instead of stdout",
    )


def run(args: argparse.Namespace) -> int:
    """Run ``robolab class ACTION``; the exit status."""
    if args.class_command != "export":  # pragma: no cover - argparse allows only export
        print(f"robolab class: unknown action {args.class_command!r}", file=sys.stderr)
        return 2
    if not args.csv:
        print("robolab class export: choose a format: --csv", file=sys.stderr)
        return 2
    directory = args.class_dir if args.class_dir is not None else default_class_dir()
    if not (directory / DB_NAME).is_file():
        # Exporting must not create an empty class where the instructor mistyped a path.
        print(
            f"robolab class export: no class directory at {directory} (no {DB_NAME}); "
            "robolab serve creates it, or pass --class-dir",
            file=sys.stderr,
        )
        return 1
    try:
        with ClassStore(directory) as store:
            if args.out is None:
                store.export_csv(sys.stdout)
                sys.stdout.flush()
                return 0
            out: Path = args.out
            fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", dir=out.parent)
            try:
                with os.fdopen(fd, "w", encoding="utf-8-sig", newline="") as f:
                    rows = store.export_csv(f)
                os.replace(tmp, out)
            except BaseException:
                Path(tmp).unlink(missing_ok=True)
                raise
    except (RobolabError, OSError) as exc:
        print(f"robolab class export: {exc}", file=sys.stderr)
        return 1
    print(f"wrote {rows} row(s) to {out}", file=sys.stderr)
    return 0
