"""The protocol registry matches thesis-notes section 3."""
import pytest

from catchme.eval.harness.protocols import PROTOCOLS, Cell, CrashSpeedResult, Metric, all_cells, thesis_protocols


def test_eight_protocols_with_thesis_policies():
    assert thesis_protocols() == ["detection", "focus", "avoid-stop", "avoid-through", "avoid-wall",
                                  "open-space", "maze", "cage"]
    assert {c.protocol for c in all_cells()} == set(thesis_protocols())
    policy = {k: p.policies for k, p in PROTOCOLS.items()}
    assert policy["detection"] == ("search",) and policy["focus"] == ("focus",)
    assert policy["open-space"] == ("full",)
    assert all(policy[k] == ("avoid",) for k in ("avoid-stop", "avoid-through", "avoid-wall", "maze", "cage"))


def test_thesis_numbers():
    det = PROTOCOLS["detection"].thesis["default"]
    assert (det.successes, det.trials) == (8, 10)
    focus = PROTOCOLS["focus"]
    assert [c.params["radius"] for c in focus.make_cells()] == [3.0, 2.0, 1.0, 0.5]
    assert [(r.successes, r.trials) for r in focus.thesis.values()] == [(0, 5), (5, 5), (5, 5), (1, 5)]
    ratios = {k: PROTOCOLS[k].thesis["default"].ratio for k in ("open-space", "maze", "cage")}
    assert ratios == pytest.approx({"open-space": 0.975, "maze": 0.5467, "cage": 0.815}, abs=1e-3)
    assert PROTOCOLS["avoid-stop"].thesis["*"].threshold_range == (2.2, 2.5)
    assert isinstance(PROTOCOLS["avoid-wall"].thesis["*"], CrashSpeedResult)
    assert PROTOCOLS["avoid-wall"].metric is Metric.CRASH_SPEED


def test_speed_sweep_and_extended_cells():
    avoid = PROTOCOLS["avoid-through"]
    speeds = [c.params["approach_speed"] for c in avoid.make_cells()]
    assert speeds == [1.0 + 0.25 * i for i in range(9)]
    assert max(c.params["approach_speed"] for c in avoid.make_cells(extended=True)) == 4.0


def test_cell_is_frozen_hashable_and_pairs_policies():
    c = PROTOCOLS["focus"].make_cells()[0]
    assert c.policy == "focus-python"  # the focus protocol's reading (Protocol.reading)
    assert hash(c) == hash(Cell("focus", "r3.0", "focus-python", {"radius": 99}))
    m = c.with_policy("mpc")
    assert (m.protocol, m.cell, m.params) == (c.protocol, c.cell, c.params) and m.policy == "mpc"
    with pytest.raises(AttributeError):
        c.policy = "x"


def test_all_cells_rejects_unknown_protocol():
    assert len(all_cells()) == 1 + 4 + 3 * 9 + 3
    assert {c.policy for c in all_cells(["maze"], policy="mpc")} == {"mpc"}
    with pytest.raises(KeyError):
        all_cells(["nope"])


@pytest.mark.parametrize("base, gap", [("open-space", 0.32), ("maze", 0.24), ("cage", 0.40)])
def test_chase_speed_sweeps(base, gap):
    """Issue 13 item 5: the long chases with the pursuer's mean speed as the crash-speed axis."""
    p = PROTOCOLS[f"chase-{base}"]
    assert p.metric is Metric.CRASH_SPEED and p.speed_param == "pursuer_speed" and p.thesis == {}
    assert p.policies == PROTOCOLS[base].policies and p.score_rule == "survival"
    cells = p.make_cells()
    speeds = [c.params["pursuer_speed"] for c in cells]
    assert speeds == pytest.approx([0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0, 2.25, 2.5])
    assert all(c.params["pursuer_peak_speed"] == pytest.approx(c.params["pursuer_speed"] + gap) for c in cells)
    assert all(c.params["duration"] == 30.0 for c in cells)
    assert {k: v for k, v in cells[0].params.items() if k not in ("pursuer_speed", "pursuer_peak_speed",
            "duration")} == {k: v for k, v in PROTOCOLS[base].cells["default"].items()
                             if k not in ("pursuer_speed", "pursuer_peak_speed", "duration")}
    assert all(c.scenario == base for c in cells)


def _caught_above_1_6(cell, seed):
    caught = cell.params["pursuer_speed"] > 1.6
    return {"outcome": "caught" if caught else "success", "success": not caught,
            "min_separation": 0.5, "compute_time_per_step": 1e-4}


def test_chase_sweep_analysis_reads_the_pursuer_speed(tmp_path):
    from catchme.eval.harness import analysis
    from catchme.eval.harness.runner import SweepSettings, run_sweep

    cells = PROTOCOLS["chase-cage"].make_cells("mpc")
    res = run_sweep(cells, _caught_above_1_6, tmp_path, SweepSettings(runs=3, progress=False), executor="serial")
    (entry,) = analysis.summarise(res.table)
    assert entry["protocol"] == "chase-cage" and entry["verdict"] == analysis.NO_REFERENCE
    assert [c["approach_speed"] for c in entry["cells"]] == pytest.approx(
        [0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0, 2.25, 2.5])
    assert [c["crashes"] for c in entry["cells"]] == [0] * 6 + [3] * 4
    assert entry["pattern"]["kind"] == "separated"  # no crash up to 1.5, every run from 1.75
