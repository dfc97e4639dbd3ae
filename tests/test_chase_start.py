"""How the chase logs begin (eval/studies/chase_start.py), and its one-line errors."""
import pytest

from catchme.eval.data import flights as F
from catchme.eval.studies import chase_start as cs
from catchme.eval.studies.readings_evidence import EvidenceError

needs_data = pytest.mark.skipif(F.data_root() is None, reason="the thesis's Vicon logs are absent "
                                "(set CATCHME_SHARED to the shared folder to run these)")


@needs_data
@pytest.mark.parametrize("name, hold, rate, sep", [
    ("test1", (3.5, 4.5), (15, 25), (2.2, 2.6)),
    ("test2", (2.5, 3.5), (15, 25), (2.3, 2.7)),
])
def test_the_logs_start_with_a_hold_then_search_with_the_person_off(name, hold, rate, sep):
    f = cs.start_facts(F.load_run(name))
    assert hold[0] < f["hold"] < hold[1]
    assert rate[0] < f["search_rate"] < rate[1]
    assert sep[0] < f["start_separation"] < sep[1]
    assert 3.0 < f["to_approach"] < 5.0 and 0.5 < f["to_flight"] < 1.0


@needs_data
def test_a_log_turning_from_its_start_has_no_hold():
    assert cs.start_facts(F.load_run("general1"))["hold"] is None


@needs_data
def test_a_log_without_search_is_refused_in_one_line():
    with pytest.raises(EvidenceError, match="maze1: no SEARCH rotation found"):
        cs.start_facts(F.load_run("maze1"))


@needs_data
def test_main_prints_the_table(capsys):
    assert cs.main([]) == 0
    out = capsys.readouterr().out
    assert out.count("\n| test") == 2 and "| general1 | - |" in out


def test_main_names_a_missing_folder(tmp_path, capsys):
    assert cs.main(["--data", str(tmp_path / "nope")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("chase_start: ") and len(err.splitlines()) == 1
