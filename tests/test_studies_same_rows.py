"""python -m catchme.eval.studies.same_rows: two folders' runs, identical or not."""
import pytest

from catchme.eval.harness import SweepSettings, all_cells, run_sweep
from catchme.eval.studies import same_rows

CELLS = all_cells(["detection", "avoid-wall"])


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    a, b, c = (tmp_path_factory.mktemp(n) for n in "abc")
    for d, seed in ((a, 0), (b, 0), (c, 1)):
        run_sweep(CELLS, "toy", d / "results", SweepSettings(runs=3, progress=False, master_seed=seed),
                  executor="serial")
    return a, b, c


def test_the_same_seeds_give_identical_runs(folders, capsys):
    a, b, _ = folders
    assert same_rows.main([str(a), str(b)]) == 0
    assert "0 differ, 0 in one folder only" in capsys.readouterr().out


def test_other_seeds_are_told_apart(folders, capsys):
    a, _, c = folders
    assert same_rows.main([str(a), str(c)]) == 1
    assert "in one folder only" in capsys.readouterr().out


def test_a_folder_without_rows_is_one_line(tmp_path, capsys):
    assert same_rows.main([str(tmp_path), str(tmp_path)]) == 2
    assert "no result rows" in capsys.readouterr().err


def test_which_cast_ran_is_provenance_not_flight():
    row = {"outcome": "kept", "flight_time": 30.0, "min_separation": 0.5, "params": "{}", "error": None}
    a = same_rows._flight({**row, "extra": '{"acquire_time": 0.3, "sensor_cast": "numpy"}'})
    b = same_rows._flight({**row, "extra": '{"sensor_cast": "native", "acquire_time": 0.3}'})
    c = same_rows._flight({**row, "extra": '{"acquire_time": 0.4, "sensor_cast": "native"}'})
    assert a == b != c
