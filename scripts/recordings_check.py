"""Thin wrapper: ``python scripts/recordings_check.py [ARGS]`` is
``catchme recordings check [ARGS]`` (eval/studies/recordings_check.py holds the
analysis; docs/recordings.md quotes its figures)."""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from catchme.eval.cli.recordings import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main(["check", *sys.argv[1:]]))
