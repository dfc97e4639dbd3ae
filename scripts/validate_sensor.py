"""Thin wrapper: ``python scripts/validate_sensor.py [ARGS]`` is
``catchme recordings validate-sensor [ARGS]`` (eval/studies/sensor_validation_report.py
prints the figures of docs/simulator.md's validation section)."""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from catchme.eval.cli.recordings import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main(["validate-sensor", *sys.argv[1:]]))
