"""``catchme recordings``: checks on the real VL53L5CX flight recordings.

- ``check``: zone order, range model, moving-object detector
  (docs/recordings.md sections 1-3; :mod:`catchme.eval.studies.recordings_check`);
- ``validate-sensor``: the simulator's sensor and flight models against the
  recordings (docs/simulator.md; :mod:`catchme.eval.studies.sensor_validation_report`);
- ``perception``: false detections, person detections and suspect labels,
  per settings preset side by side (docs/recordings.md section 4;
  :mod:`catchme.eval.studies.recordings_perception`).

Each takes the data folder (``--data DIR``) and the runs per role
(``--approach``, ``--rotate``, ``--object``, ``--person``, comma-separated);
the defaults come from the folder (:mod:`catchme.eval.data.recording_runs`). Runs asked
for but absent are named in one line and the rest is checked.
"""
from __future__ import annotations

import argparse
import re

from catchme.eval.cli.helptext import plain

#: Subcommand -> (help, roles it uses).
COMMANDS = {
    "check": ("zone order, range model, detector (docs/recordings.md 1-3)",
              ("approach", "rotate", "object", "person")),
    "validate-sensor": ("the simulator's sensor and flight models on the recordings (docs/simulator.md)",
                        ("approach", "rotate", "person")),
    "perception": ("perception per preset: false detections, person detections, suspect labels "
                   "(docs/recordings.md 4)", ("approach", "rotate", "object", "person")),
}


def register(subparsers) -> None:
    """Add the ``recordings`` command and its subcommands."""
    from catchme.eval.data.recording_runs import add_arguments

    p = subparsers.add_parser("recordings", help="checks on the real ToF flight recordings",
                              description=plain(__doc__),
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="recordings_command", metavar="SUBCOMMAND")
    p.set_defaults(func=lambda args: (p.print_help(), 0)[1])
    for name, (text, roles) in COMMANDS.items():
        s = sub.add_parser(name, help=text, description=text)
        add_arguments(s, roles)
        if name == "perception":
            s.add_argument("--presets", default="as_written,as_flown", metavar="NAMES",
                           help="HeuristicSettings presets, comma-separated (default: as_written,as_flown)")
        s.set_defaults(func=run, roles=roles)


def run(args) -> int:
    """Run the chosen subcommand; returns the exit code."""
    from catchme.eval.errors import UserError
    from catchme.eval.data.recording_runs import from_args

    prog = f"catchme recordings {args.recordings_command}"
    presets = None
    if args.recordings_command == "perception":
        from catchme.eval.studies.recordings_perception import PRESETS

        presets = [x.strip() for x in args.presets.split(",") if x.strip()]
        bad = [x for x in presets if x not in PRESETS]
        if bad or not presets:
            raise UserError(f"--presets: unknown preset(s) {', '.join(bad) or '(none given)'}; "
                            f"choose from {', '.join(PRESETS)}")
    try:
        return _run(args.recordings_command, from_args(args, prog, args.roles), presets)
    except ValueError as e:
        # catchme.eval.data.recordings names the file and line of a malformed recording;
        # any other ValueError is a bug and keeps its traceback.
        if not re.search(r"\.csv(, line \d+)?: ", str(e)):
            raise
        raise UserError(f"{e}; fix the file or leave its run out (--approach, --rotate, ...)") from None


def _run(command: str, runs, presets) -> int:
    if command == "check":
        from catchme.eval.studies.recordings_check import report
        return report(runs)
    if command == "validate-sensor":
        from catchme.eval.studies.sensor_validation_report import report
        return report(runs)
    from catchme.eval.studies.recordings_perception import figures, tables

    print(f"data: {runs.root}; presets {', '.join(presets)}")
    for line in tables(runs, figures(runs, presets)):
        print(line)
    return 0


def main(argv: list[str] | None = None) -> int:
    """``catchme recordings ARGV`` (for the scripts that wrap it)."""
    from catchme.eval.cli import main as cli_main

    return cli_main(["recordings", *(argv or [])])
