"""The committed full reproduction as the yardstick of any other sweep.

``docs/reproduction/summary.json`` holds the verdicts of the full
reproduction (100 runs per cell, 20 per approach-speed step; docs/reproduction.md).
A quick or partial sweep's verdict against the thesis means little alone:
"inconsistent" is the full reproduction's finding on most protocols. So the
report says, per (protocol, policy), whether its verdict is the full
reproduction's (:func:`annotate`), and in quick mode how small its cells are
(:func:`cell_sizes`).
"""
from __future__ import annotations

import json
from pathlib import Path

#: The committed full reproduction's summary (written by ``catchme reproduce --out docs/reproduction``).
FULL = Path(__file__).resolve().parents[2] / "docs" / "reproduction" / "summary.json"
#: Where the report points for it.
FULL_NAME = "docs/reproduction/report.md"


def committed(path=FULL) -> dict:
    """``{(protocol, policy): {"verdict", "runs"}}`` of the committed full
    reproduction; empty when the file is absent or unreadable (an installed
    copy without docs/)."""
    try:
        doc = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return {}
    return {(s["protocol"], s["policy"]): {"verdict": s["verdict"], "runs": s["runs"]}
            for s in doc.get("protocols", []) if "verdict" in s}


#: The episode function of the committed full reproduction: only its sweeps compare with it.
EPISODE = "simulator_episode"


def annotate(summaries: list[dict], episode: str = EPISODE, path=FULL) -> list[dict]:
    """Add ``full_reproduction`` to each summary: ``{"verdict", "runs",
    "matches", "python_twin"}`` of the same (protocol, policy) in the
    committed full reproduction (for ``thesis-c``, the C twin, the Python
    ``thesis`` rows': ``python_twin`` True), or None when it has no such row
    or the sweep ran another episode function than the simulator
    (``episode``, as the manifest names it). Returns ``summaries``."""
    ref = committed(path) if str(episode).endswith(EPISODE) else {}
    for s in summaries:
        twin = s["policy"] == C_TWIN
        r = ref.get((s["protocol"], _reference_policy(s["protocol"]) if twin else s["policy"]))
        s["full_reproduction"] = (None if r is None else
                                  {**r, "matches": r["verdict"] == s["verdict"], "python_twin": twin})
    return summaries


#: The C twin of the ``thesis`` label (registered name): its rows are set beside the Python reference's.
C_TWIN = "thesis-c"


def _reference_policy(protocol: str) -> str | None:
    """The registered name the ``thesis`` label flies in ``protocol`` (its
    first variant in its reading), None outside the registry."""
    from .protocols import PROTOCOLS

    if protocol not in PROTOCOLS:
        return None
    names = PROTOCOLS[protocol].thesis_policies
    return names[0] if names else None


def cell_sizes(s: dict) -> list[int]:
    """The valid runs of each cell of one summary (flight-time protocols: one cell, its flights)."""
    cells = [c.get("n", 0) for c in s.get("cells", [])]
    if not cells and "times" in s:
        cells = [len(s["times"])]
    return cells


def sizes_in_words(s: dict) -> str:
    """``"4 cells of 20 runs"``, ``"9 cells of 5 runs"``, ``"1 cell of 3 to 5 runs"``."""
    n = cell_sizes(s)
    if not n:
        return "no valid run"
    lo, hi = min(n), max(n)
    runs = f"{lo} runs" if lo == hi else f"{lo} to {hi} runs"
    return f"{len(n)} cell{'s' if len(n) != 1 else ''} of {runs}"
