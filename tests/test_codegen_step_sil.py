"""Software in the loop: the C step (``thesis-c``) against the Python policy on
simulated frame sequences, and its harness registration.

A shadow policy flies the Python ``HeuristicPolicy(as_flown)`` through the
simulator and steps the C on the very same (float32) inputs each frame, so the
two see one frame sequence (closed-loop outcomes: ``catchme reproduce --policy
thesis --policy thesis-c``, docs/codegen.md). The shadow flights are
``catchme.eval.studies.step_equivalence``'s (``--sim`` prints the figures)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from catchme.codegen.step import CStepPolicy
from catchme.eval.studies.step_equivalence import heuristic_shadow_errors


@pytest.mark.slow
@pytest.mark.parametrize("protocol", ["detection", "focus", "avoid-stop", "open-space", "maze"])
def test_simulated_sequences_match_python(protocol):
    e = heuristic_shadow_errors(protocol)
    assert len(e) > 100
    assert (e <= 1e-3).mean() >= 0.99, f"{(e <= 1e-3).mean():.4f} within 1e-3 over {len(e)} steps"


@pytest.mark.parametrize("protocol, variant, reading", [("focus", "focus", "as_python_controller"),
                                                         ("avoid-stop", "avoid", "as_flown"),
                                                         ("open-space", "full", "as_flown")])
def test_thesis_c_is_registered_per_protocol_variant(protocol, variant, reading):
    """``thesis-c`` flies what the ``thesis`` label flies: the protocol's variant in its reading."""
    from catchme.eval.harness import PROTOCOLS
    from catchme.eval.harness.policies import build_policy
    from catchme.policy import HeuristicSettings

    cell = PROTOCOLS[protocol].make_cells("thesis-c")[0]
    pol = build_policy(cell)
    assert isinstance(pol, CStepPolicy) and pol.variant == variant
    assert PROTOCOLS[protocol].reading == reading and pol.settings == getattr(HeuristicSettings, reading)()
    cmd = pol.step(np.full((4, 8, 8), math.nan), 0.0, 0.1)
    assert (cmd.vx, cmd.vy) == (0.0, 0.0)


@pytest.mark.parametrize("c_outcomes, differs", [
    (["survived", "crashed"], 0),
    (["crashed", "crashed"], 1),
    (["crashed", "survived"], 2),
])
def test_paired_outcomes_counts_differences(tmp_path, c_outcomes, differs):
    import pandas as pd

    from catchme.codegen.step import paired_outcomes
    py = ["survived", "crashed"]
    rows = [{"protocol": "maze", "cell": "default", "seed": s, "policy": pol, "outcome": o,
             "success": o == "survived", "flight_time": 60.0 if o == "survived" else 10.0}
            for pol, outs in (("avoid", py), ("thesis-c", c_outcomes)) for s, o in enumerate(outs)]
    (tmp_path / "chunks").mkdir()
    pd.DataFrame(rows).to_parquet(tmp_path / "chunks" / "part.parquet")
    res = paired_outcomes(tmp_path)["maze"]
    assert res["pairs"] == 2 and res["outcome_differs"] == differs == len(res["differing"])
    assert res["mcnemar_p"] == 1.0  # at most one discordant pair
    assert 0.0 < res["flight_time_p"] <= 1.0 and (differs or res["flight_time_p"] == 1.0)  # two pairs: no power


def test_paired_outcomes_tests_flag_a_systematic_difference(tmp_path):
    import pandas as pd

    from catchme.codegen.step import paired_outcomes
    rows = [{"protocol": "maze", "cell": "default", "seed": s, "policy": pol, "outcome": o,
             "success": o == "survived", "flight_time": 60.0 if o == "survived" else 10.0 + s % 7}
            for s in range(40) for pol, o in (("avoid", "survived"), ("thesis-c", "crashed" if s < 30 else "survived"))]
    (tmp_path / "chunks").mkdir()
    pd.DataFrame(rows).to_parquet(tmp_path / "chunks" / "part.parquet")
    res = paired_outcomes(tmp_path)["maze"]
    assert (res["python_only"], res["c_only"]) == (30, 0)
    assert res["mcnemar_p"] < 1e-6 and res["flight_time_p"] < 1e-4


def test_paired_outcomes_needs_rows(tmp_path):
    from catchme.codegen.step import paired_outcomes
    with pytest.raises(ValueError, match="no result rows"):
        paired_outcomes(tmp_path)



@pytest.mark.slow
def test_c_step_sweep_gives_the_python_rows_outcomes(tmp_path):
    """Issue 22 point 3 on a small sweep: ``thesis-c`` (the step in C) and
    ``thesis`` (Python) fly the short protocols' cells, on the same seeds, to
    the same outcome and flight time; the full check is ``catchme reproduce
    --policy thesis --policy thesis-c`` with ``python -m catchme.codegen.step``."""
    from catchme.codegen.step import paired_outcomes
    from catchme.eval.harness import PROTOCOLS, SweepSettings, run_sweep
    from catchme.eval.harness.protocols import Cell

    def short(cell, duration):
        return Cell(cell.protocol, cell.cell, cell.policy, {**cell.params, "duration": duration},
                    scenario=cell.scenario, score=cell.score, variant=cell.variant)

    cells = []
    for proto, ids, duration in (("focus", ("r1.0", "r2.0"), 8.0), ("avoid-stop", ("v1.50", "v2.50"), 8.0),
                                 ("detection", ("default",), None)):
        for policy in (None, "thesis-c"):
            cells += [c if duration is None else short(c, duration)
                      for c in PROTOCOLS[proto].make_cells(policy) if c.cell in ids]
    res = run_sweep(cells, "sim", tmp_path, SweepSettings(runs=3, progress=False), executor="serial")
    assert res.computed == 3 * len(cells)
    pairs = paired_outcomes(tmp_path)
    assert set(pairs) == {"focus", "avoid-stop", "detection"}
    for proto, r in pairs.items():
        assert r["pairs"] > 0 and r["errored"] == 0, (proto, r)
        assert r["outcome_differs"] == 0 and r["max_flight_time_diff"] == 0.0, (proto, r["differing"])
