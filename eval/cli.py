"""The ``catchme`` command line: one entry point, a subcommand per job.

Each subcommand lives in its own module exposing ``register(subparsers)``,
which adds its parser and sets ``func`` (called with the parsed args, returns
an exit code). Add a module to ``COMMAND_MODULES`` to add a command.
"""
from __future__ import annotations

import argparse
import importlib
import sys

COMMAND_MODULES = (
    "eval.demo",
    "eval.sim_cli",
    "eval.reproduce_cli",
    "eval.calibrate_cli",
    "codegen.cli",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="catchme",
        description="Nano-drone escape from moving obstacles: the thesis heuristic, "
        "an MPC, embedded solver code and a statistical evaluation harness.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 0
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
