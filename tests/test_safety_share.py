"""The safety-layer share study (catchme.eval.studies.safety_share) and the
MPC's ``command_before_safety`` diagnostic it reads."""
import json
from dataclasses import replace

import numpy as np
import pytest

from catchme.eval.studies import safety_share as S
from catchme.mpc import MpcPolicy, MpcSettings

SHARES = ("changed", "velocity_changed", "yaw_changed", "changed_solved", "changed_fallback", "speed_halved")


def _without_layer(variant):
    return MpcPolicy(MpcSettings().replace(safety={"enabled": False}), variant=variant)


# --- summarise on hand-made steps ------------------------------------------------------

@pytest.mark.parametrize("before, after, fallback, expect", [
    # unchanged (within the tolerances) -> 0
    ([[1, 0, 0]], [[1 + 0.9e-3, 0, 0.9e-3]], [False],
     {"changed": 0.0, "velocity_changed": 0.0, "yaw_changed": 0.0, "speed_halved": 0.0, "dv_median": None}),
    # a velocity change just above the tolerance
    ([[1, 0, 0]], [[1, 1.1e-3, 0]], [False], {"changed": 1.0, "velocity_changed": 1.0, "yaw_changed": 0.0}),
    # a yaw-rate change only
    ([[0, 0, 3.0]], [[0, 0, 1.5]], [False],
     {"changed": 1.0, "velocity_changed": 0.0, "yaw_changed": 1.0, "dv_median": None}),
    # speed 1 -> 0.4: cut to less than half; |dv| = 0.6
    ([[1, 0, 0], [1, 0, 0]], [[0.4, 0, 0], [1, 0, 0]], [False, False],
     {"changed": 0.5, "speed_halved": 0.5, "dv_median": 0.6, "dv_max": 0.6}),
    # speed 1 -> 0.6: changed, not halved
    ([[1, 0, 0]], [[0.6, 0, 0]], [False], {"changed": 1.0, "speed_halved": 0.0}),
    # a hover command cannot be halved
    ([[0, 0, 0]], [[0, 0, 0]], [False], {"speed_halved": 0.0, "changed": 0.0}),
    # split by solved / fell back
    ([[1, 0, 0]] * 4, [[0, 0, 0], [1, 0, 0], [0, 0, 0], [0, 0, 0]], [False, False, True, True],
     {"changed": 0.75, "changed_solved": 0.5, "changed_fallback": 1.0, "fallback_steps": 2}),
    # no fallback: its share is None
    ([[1, 0, 0]], [[1, 0, 0]], [False], {"changed_fallback": None, "changed_solved": 0.0}),
])
def test_summarise(before, after, fallback, expect):
    r = S.summarise(before, after, fallback)
    assert r["steps"] == len(before)
    for k, v in expect.items():
        assert r[k] == (pytest.approx(v) if isinstance(v, float) else v), k


def test_summarise_rejects_unequal_lengths():
    with pytest.raises(ValueError):
        S.summarise([[0, 0, 0]], [[0, 0, 0], [0, 0, 0]], [False])


@pytest.mark.parametrize("seed", [0, 1])
def test_summarise_random_shares_in_unit_interval(seed):
    rng = np.random.default_rng(seed)
    b, a = rng.normal(size=(50, 3)), rng.normal(size=(50, 3))
    r = S.summarise(b, a, rng.random(50) < 0.3)
    for k in SHARES:
        assert r[k] is None or 0.0 <= r[k] <= 1.0
    assert r["dv_median"] <= r["dv_p90"] <= r["dv_max"]


# --- the diagnostic ------------------------------------------------------------------

def test_diagnostics_command_before_safety():
    pol = MpcPolicy(variant="avoid")
    assert "command_before_safety" in pol.diagnostics() and pol.diagnostics()["command_before_safety"] is None
    frames = np.full((4, 8, 8), 0.4)  # a wall all round at 0.4 m
    for k in range(5):
        pol.step(frames, 0.0, k / 15)
        pre = pol.diagnostics()["command_before_safety"]
        assert len(pre) == 3 and all(np.isfinite(pre))
    nol = _without_layer("avoid")
    for k in range(5):
        c = nol.step(frames, 0.0, k / 15)
        assert nol.diagnostics()["command_before_safety"] == (c.vx, c.vy, c.yaw_rate)


# --- tiny simulated runs -------------------------------------------------------------

def _cell(protocol="avoid-wall", variant="avoid", cell="v2.00"):
    from catchme.eval.studies.readings_evidence import harness_scenario
    return harness_scenario(protocol, variant, cell)


@pytest.mark.parametrize("make_policy, acts", [(S._default_policy, True), (_without_layer, False)])
def test_simulated_with_and_without_layer(make_policy, acts):
    r = S.simulated(_cell(), "avoid", [0], make_policy=make_policy)
    assert r["steps"] > 50 and sum(r["outcomes"].values()) == 1
    for k in SHARES:
        assert r[k] is None or 0.0 <= r[k] <= 1.0
    assert (r["changed"] > 0) is acts  # the avoid-wall cell's wall makes the layer act
    if not acts:
        assert r["changed"] == 0.0 and r["speed_halved"] == 0.0 and r["dv_max"] is None


def test_simulated_empty_room_layer_never_acts():
    from catchme.eval.sim.world import World
    empty = World(seg=np.zeros((0, 2, 2)), zlo=np.zeros(0), zhi=np.zeros(0), reflectance=np.zeros(0))
    sc = replace(_cell(), world=empty, people=(), duration=3.0)
    r = S.simulated(sc, "avoid", [0])
    assert r["steps"] > 30 and r["changed"] == 0.0


def test_replayed_sequences():
    rng = np.random.default_rng(0)
    seqs = [[(rng.uniform(0.3, 3.0, (4, 8, 8)), 0.0, k / 15) for k in range(10)] for _ in range(2)]
    r = S.replayed(seqs, "full")
    assert r["steps"] == 20 and r["sequences"] == 2
    assert all(r[k] is None or 0.0 <= r[k] <= 1.0 for k in SHARES)
    assert S.replayed(seqs, "full", make_policy=_without_layer)["changed"] == 0.0


def test_main_writes_json_and_markdown(tmp_path, monkeypatch):
    monkeypatch.setattr(S, "PROTOCOLS", (("avoid-stop", "avoid", "v2.00"),))
    assert S.main(["--seeds", "1", "--no-recorded", "--out", str(tmp_path)]) == 0
    res = json.loads((tmp_path / "safety_share.json").read_text())
    assert [r["protocol"] for r in res["rows"]] == ["avoid-stop"]
    assert "--no-recorded" in res["command"]
    md = (tmp_path / "safety_share.md").read_text()
    assert "| simulated | avoid-stop (v2.00) | avoid |" in md


# --- which rules act -----------------------------------------------------------------

def test_summarise_yaw_change_size():
    r = S.summarise([[0, 0, 3.0], [0, 0, 1.0], [0, 0, 0]], [[0, 0, 1.0], [0, 0, 0.5], [0, 0, 0]], [False] * 3)
    assert r["dr_median"] == pytest.approx(1.25) and r["dr_p90"] == pytest.approx(1.85)
    assert S.summarise([[0, 0, 1.0]], [[0, 0, 1.0]], [False])["dr_median"] is None


def test_rule_shares():
    from catchme.mpc.safety import RULES
    rows = [dict.fromkeys(RULES, False), {**dict.fromkeys(RULES, False), "yaw": True, "frame": True}, None]
    r = S.rule_shares(rows)
    assert r["yaw"] == 0.5 and r["frame"] == 0.5 and r["memory"] == 0.0
    assert S.rule_shares([None])["yaw"] is None


def test_replayed_records_rules():
    rng = np.random.default_rng(1)
    seqs = [[(rng.uniform(0.3, 1.0, (4, 8, 8)), 0.0, k / 15) for k in range(8)]]
    r = S.replayed(seqs, "avoid")
    from catchme.mpc.safety import RULES
    assert set(r["rules"]) == set(RULES) and all(0.0 <= v <= 1.0 for v in r["rules"].values())
    assert r["changed"] == 0.0 or any(v > 0 for v in r["rules"].values())


def test_layer_rows_make_the_layer_act_less():
    """The avoid-wall cell (a wall behind the drone): the layer changes the
    MPC's command on some steps; with its bounds as QP rows, on fewer."""
    off = S.simulated(_cell(), "avoid", [0])
    on = S.simulated(_cell(), "avoid", [0], make_policy=lambda v: S._default_policy(v, True))
    assert off["changed"] > 0.05
    assert on["changed"] < 0.5 * off["changed"]
