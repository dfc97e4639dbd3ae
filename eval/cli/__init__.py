"""The ``catchme`` command line: one entry point, a subcommand per job.

Each subcommand lives in its own module exposing ``register(subparsers)``,
which adds its parser and sets ``func`` (called with the parsed args, returns
an exit code). Add a module to ``COMMAND_MODULES`` to add a command.

Command modules keep their top level light (argparse and the standard
library; numpy, scipy, pandas ... are imported inside the command function),
so that ``catchme --help`` starts fast; ``tests/test_cli.py`` guards it.

:func:`main` turns :class:`catchme.eval.errors.UserError` into one line on stderr and
exit code 2, and Ctrl-C into one line (with the command's resume hint, see
:class:`catchme.eval.errors.Interrupted`) and exit code 130; never a traceback.
"""
from __future__ import annotations

import argparse
import importlib
import sys
import warnings
from pathlib import Path

from catchme.eval.errors import EXIT_INTERRUPTED, EXIT_USAGE, UserError

COMMAND_MODULES = (
    "catchme.eval.cli.demo",
    "catchme.eval.cli.sim",
    "catchme.eval.cli.reproduce",
    "catchme.eval.cli.report",
    "catchme.eval.cli.calibrate",
    "catchme.eval.cli.codegen",
    "catchme.eval.cli.compare",
    "catchme.eval.cli.bench",
    "catchme.eval.cli.scenarios",
    "catchme.eval.cli.recordings",
    "catchme.eval.cli.flights",
    "catchme.eval.cli.fit_people",
    "catchme.eval.cli.fly",
)


class OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose mistakes are one line on stderr and exit 2
    (``catchme CMD: error: argument --runs: ...; see catchme CMD --help``), not the
    usage block; sub-parsers inherit it."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}; see {self.prog} --help\n")


def build_parser() -> argparse.ArgumentParser:
    """The ``catchme`` parser with every command of :data:`COMMAND_MODULES`.

    A module that fails to import is left out with a one-line warning on
    stderr, so one broken command does not take ``--help`` and the others down.
    """
    parser = OneLineParser(
        prog="catchme",
        description="Nano-drone escape from moving obstacles: the thesis heuristic, "
        "an MPC, embedded solver code and a statistical evaluation harness.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except Exception as e:  # noqa: BLE001 - any import failure: report, go on
            print(f"catchme: {name} failed to import ({type(e).__name__}: {e}); "
                  "its command is unavailable", file=sys.stderr)
            continue
        module.register(sub)
    return parser


def one_line_warnings(name: str):
    """A ``warnings.showwarning`` that prints catchme's own warnings (a store
    repair, a plug-in left out) as one line ``NAME: message``; other
    libraries' warnings keep their usual form."""
    import catchme

    ours = str(Path(catchme.__file__).resolve().parent)
    default = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        if str(Path(filename).resolve()).startswith(ours):
            print(f"{name}: {message}", file=file or sys.stderr)
        else:
            default(message, category, filename, lineno, file, line)

    return show


def main(argv: list[str] | None = None) -> int:
    """Run ``catchme`` with ``argv`` (default ``sys.argv[1:]``); returns the exit code."""
    name, args = "catchme", None
    try:  # Ctrl-C while the commands import is clean too
        parser = build_parser()
        args = parser.parse_args(argv)
        if getattr(args, "func", None) is None:
            parser.print_help()
            return 0
        name = f"catchme {args.command}"
        args._argv = ["catchme", *(sys.argv[1:] if argv is None else argv)]  # as typed, for manifests
        with warnings.catch_warnings():
            warnings.showwarning = one_line_warnings(name)
            return int(args.func(args) or 0)
    except UserError as e:
        print(f"{name}: {e}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt as e:
        hint = getattr(e, "hint", "") or getattr(args, "resume_hint", "")
        print(f"{name}: interrupted" + (f"; {hint}" if hint else ""), file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
