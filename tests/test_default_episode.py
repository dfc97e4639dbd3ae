"""The shipped default episode study (catchme.eval.studies.default_episode)."""
import pytest

from catchme.eval.studies import default_episode as de


def test_settings_reach_the_scenario():
    sc = de.scenario(incidence="none", body="walker", mix=0.25)
    assert sc.sensor.incidence == "none"
    assert sc.sensor.person_mix_min == 0.25
    assert all(p.params.body.kind.value == "walker" for p in sc.people)
    assert de.scenario().sensor.incidence == "lambert"  # the shipped default


def test_one_seed_row_and_report():
    rs = de.rows(range(1))
    assert rs[0]["outcome"] in {"caught", "crash_wall", "survived", "motors_stopped"}
    assert 0.0 < rs[0]["flight_time"] <= 120.0
    lines = de.report_lines(rs)
    assert lines[-1].startswith("median flight")


@pytest.mark.parametrize("argv", [["--seeds", "0"], ["--mix", "2"], ["--incidence", "phong"]])
def test_bad_arguments_exit_2(argv):
    with pytest.raises(SystemExit) as e:
        de.main(argv)
    assert e.value.code == 2
