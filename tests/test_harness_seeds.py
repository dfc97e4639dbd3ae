"""Run seeds: reproducible, independent of policy, cell set and order."""
import numpy as np
from hypothesis import given, settings, strategies as st

from catchme.eval.harness.protocols import Cell, all_cells
from catchme.eval.harness.seeds import run_seed, seed_sequence
from catchme.eval.harness.runner import SweepSettings, plan


def test_reproducible_and_policy_independent():
    a = Cell("maze", "default", "avoid")
    assert run_seed(7, a, 3) == run_seed(7, a, 3)
    assert run_seed(7, a, 3) == run_seed(7, a.with_policy("mpc"), 3)
    assert run_seed(7, a, 3) != run_seed(8, a, 3)
    assert 0 <= run_seed(7, a, 3) < 2**63


def test_distinct_across_cells_and_runs():
    seeds = [run_seed(1, c, i) for c in all_cells(extended=True) for i in range(50)]
    assert len(set(seeds)) == len(seeds)


def test_is_a_seedsequence_spawn_child():
    # same entropy and spawn-key mechanism as SeedSequence.spawn
    ss = seed_sequence(5, "focus", "r1.0", 2)
    assert ss.entropy == 5 and len(ss.spawn_key) == 5 and ss.spawn_key[-1] == 2


@settings(deadline=None)  # timing is not what this checks; a loaded CI machine is slow
@given(st.permutations(list(range(12))))
def test_independent_of_order_and_of_the_other_cells(order):
    cells = all_cells(["focus", "avoid-wall"])
    chosen = [cells[i] for i in order]
    full = {(s.cell.key, s.run_index): s.seed for s in plan(cells, SweepSettings(runs=3), "toy", "v")}
    sub = {(s.cell.key, s.run_index): s.seed for s in plan(chosen[:4], SweepSettings(runs=3), "toy", "v")}
    assert all(full[k] == v for k, v in sub.items())


def test_seed_streams_look_independent():
    c = Cell("cage", "default", "avoid")
    draws = np.array([np.random.default_rng(run_seed(0, c, i)).random(2) for i in range(2000)])
    assert abs(np.corrcoef(draws[:-1, 0], draws[1:, 0])[0, 1]) < 0.1
    assert abs(draws.mean() - 0.5) < 0.02
