"""catchme.eval.studies.probe: controlled changes of the replay world (catchme flights probe)."""
from __future__ import annotations

import json
import re

import pytest

from catchme.eval.data import flights as F
from catchme.eval.studies import probe as P

needs_data = pytest.mark.skipif(F.data_root() is None, reason="thesis flight logs not found: set "
                                "CATCHME_SHARED (or CATCHME_FLIGHTS to the folder holding vicon/)")
TEXT = 'name = "x"\n[room]\nrectangle = [0.0, 0.0, 1.0, 1.0]\n[drone]\nyaw_deg = 10.00\nheight = 0.930\n[sensor]\ntrim_front_deg = 1.0\ntrim_left_deg = -2.0\n' \
       '[[people]]\nradius = 0.21\n'


@pytest.mark.parametrize("change, line", [
    ("yaw+10", "yaw_deg = 20.00"), ("yaw-10", "yaw_deg = 0.00"), ("height-0.72", "height = 0.72"),
    ("radius-0.15", "radius = 0.15"), ("open-room", "rectangle = [-20.0, -20.0, 20.0, 20.0]"),
    ("no-noise", "noise_rel = 0.0"), ("level-deck", "trim_left_deg = 0.0"),
])
def test_each_change_edits_one_field(change, line):
    out = P.CHANGES[change][0](TEXT)
    assert line in out.splitlines()
    assert len({x for x in out.splitlines() if x} - set(TEXT.splitlines())) in (1, 2)  # no-noise: two keys, level-deck: two


def test_a_missing_field_is_an_error():
    with pytest.raises(ValueError, match="no height in the scenario"):
        P._set("x = 1\n", "height", "1")


@pytest.mark.parametrize("argv, match", [
    (["--change", "nope"], r"--change: nope unknown; known: baseline"),
    (["--seeds", "a"], r"--seeds: expected comma-separated integers"),
])
def test_cli_mistakes_are_one_line(tmp_path, capsys, argv, match):
    from catchme.eval.cli import main
    assert main(["flights", "probe", *argv, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and re.search(match, err)


@pytest.mark.slow
@needs_data
def test_probe_records_the_first_decision_and_the_summary(tmp_path):
    from catchme.eval.cli import main
    assert main(["flights", "probe", "--change", "baseline,no-noise", "--runs", "approach1,approach8",
                 "--seeds", "0", "--out", str(tmp_path)]) == 0
    res = json.loads((tmp_path / "probe.json").read_text())
    assert set(res["changes"]) == {"baseline", "no-noise"} and set(res["recorded"]) == {"approach1", "approach8"}
    first = res["changes"]["baseline"]["runs"]["approach1"][0]["first"]
    assert 0 <= first["segment"] < 32 and len(first["smoothed"]) == 32 and -180 <= first["direction_deg"] <= 180
    assert res["recorded"]["approach1"]["first_0.3m_deg"] < 0  # the real drone went to the walker's right
    assert "| baseline |" in (tmp_path / "probe.md").read_text()


@needs_data
def test_the_crashed_avoid_stop_people_walked_on_past_the_drone():
    rows = P.stop_overshoot()
    assert len(rows) == 11
    crashed = [r["past_hover_m"] for r in rows if r["crashed"]]
    others = [r["past_hover_m"] for r in rows if not r["crashed"]]
    assert len(crashed) == 3 and min(crashed) > max(others)
