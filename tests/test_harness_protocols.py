"""The protocol registry matches thesis-notes section 3."""
import pytest

from eval.harness.protocols import PROTOCOLS, Cell, CrashSpeedResult, Metric, all_cells


def test_eight_protocols_with_thesis_policies():
    assert list(PROTOCOLS) == ["detection", "focus", "avoid-stop", "avoid-through", "avoid-wall",
                               "open-space", "maze", "cage"]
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
    assert hash(c) == hash(Cell("focus", "r3.0", "focus", {"radius": 99}))
    m = c.with_policy("mpc")
    assert (m.protocol, m.cell, m.params) == (c.protocol, c.cell, c.params) and m.policy == "mpc"
    with pytest.raises(AttributeError):
        c.policy = "x"


def test_all_cells_rejects_unknown_protocol():
    assert len(all_cells()) == 1 + 4 + 3 * 9 + 3
    assert {c.policy for c in all_cells(["maze"], policy="mpc")} == {"mpc"}
    with pytest.raises(KeyError):
        all_cells(["nope"])
