"""catchme.eval.studies.outcomes: outcome counts per cell of a reproduce folder."""
import json

import pandas as pd
import pytest

from catchme.eval.studies import outcomes


def _folder(tmp_path, rows):
    d = tmp_path / "results" / "chunks"
    d.mkdir(parents=True)
    pd.DataFrame(rows).to_parquet(d / "part-x.parquet")
    return tmp_path


def _row(cell, sim, outcome, t):
    return {"protocol": "cage", "policy": "avoid", "cell": cell, "outcome": outcome, "flight_time": t,
            "extra": json.dumps({"sim_outcome": sim})}


def test_counts_and_median_per_cell(tmp_path):
    f = _folder(tmp_path, [_row("a", "caught", "caught", 2.0), _row("a", "crash_wall", "crash_wall", 4.0),
                           _row("a", "caught", "caught", 6.0), _row("b", "survived", "success", 60.0)])
    rows = outcomes.breakdown(f)
    assert [(r["cell"], r["runs"], r["sim"], r["median_flight_time"]) for r in rows] == [
        ("a", 3, {"caught": 2, "crash_wall": 1}, 4.0), ("b", 1, {"survived": 1}, 60.0)]
    assert outcomes.breakdown(f, ["maze"]) == []


@pytest.mark.parametrize("argv, code", [([], 2), (["NOWHERE"], 2)])
def test_cli_mistakes(tmp_path, capsys, argv, code):
    argv = [str(tmp_path / a) for a in argv]
    assert outcomes.main(argv) == code
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
