"""Command line: ``robolab serve | shot | bench | loadtest | lessons | class``.

Each subcommand lives in its own module, which provides ``add_arguments(parser)`` and
``run(args) -> int``; this file only wires them up (imports are lazy so ``--help`` is fast).
"""

from __future__ import annotations

import argparse
import importlib
import sys

# name -> (module, one-line help)
_COMMANDS: dict[str, tuple[str, str]] = {
    "serve": ("robolab.app.serve_cmd", "run the live design studio for a class"),
    "shot": ("robolab.tools.shot", "save a headless screenshot of the studio"),
    "bench": ("robolab.tools.bench", "benchmark the analysis engine and the arm simulation"),
    "loadtest": ("robolab.tools.loadtest", "simulate a class of students against a studio"),
    "lessons": ("robolab.tools.lessons_cmd", "list, check and create lesson files"),
    "class": ("robolab.classroom.cli", "the class directory: export progress"),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="robolab",
        description="Interactive robot joint control, after handbook chapter 176.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name, (module, help_) in _COMMANDS.items():
        p = sub.add_parser(name, help=help_, description=help_)
        try:
            mod = importlib.import_module(module)
        except ImportError as exc:  # a subcommand not built yet must not break the others
            p.set_defaults(_unavailable=f"robolab {name} is not available: {exc}")
            continue
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if getattr(args, "_unavailable", None):
        print(args._unavailable, file=sys.stderr)
        return 2
    return int(args._run(args) or 0)


if __name__ == "__main__":
    raise SystemExit(main())
