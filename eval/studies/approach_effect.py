"""What the approach walker's two fitted parts do to the avoidance tests' crashes.

The avoid-stop and avoid-wall walkers carry two parts fitted to the thesis's
avoid-stop runs (docs/simulator.md, "Approach walkers"): the cell's speed as
the thesis's run-in measure (``run_in``) and a stop point that grows with the
speed (``stop_offset``, ``stop_slope``, ``stop_sd``). Here each protocol's
harness cells are flown, as ``catchme reproduce`` flies them (the same run
seeds, the thesis's as-flown avoid variant), with both parts, with one, and
with neither (the walker stopping 0.04 m short of the drone's start, the
former fit's median, its speed taken as its peak), and the crashes per speed
step are counted.

Run ``python -m catchme.eval.studies.approach_effect`` (``--runs N``,
``--protocol avoid-stop,avoid-wall``).
"""
from __future__ import annotations

import argparse
import sys

#: The walker options of each variant (the shipped scenario's where absent).
VARIANTS = {
    "both (shipped)": {},
    "run-in speed only": {"stop_sd": 0.0, "stop_slope": 0.0, "stop_offset": -0.04},
    "stop point only": {"run_in": None},
    "neither": {"stop_sd": 0.0, "stop_slope": 0.0, "stop_offset": -0.04, "run_in": None},
}
SPEEDS = (1.25, 1.5, 1.75, 2.0, 2.25)
MASTER_SEED = 20230601


def crash_counts(protocol: str, runs: int = 20, speeds=SPEEDS, variants=None) -> dict:
    """``{variant: {speed: crashes}}`` over ``runs`` harness runs per speed step."""
    from catchme.eval.harness import simhook
    from catchme.eval.harness.protocols import PROTOCOLS
    from catchme.eval.harness.seeds import run_seed
    from catchme.eval.sim.runner import run_episode

    variants = VARIANTS if variants is None else variants
    cells = [c for c in PROTOCOLS[protocol].make_cells(policy="avoid") if c.params["approach_speed"] in speeds]
    out = {}
    for name, opts in variants.items():
        row = {}
        for c in cells:
            n = 0
            for i in range(runs):
                sc = simhook._set_person(simhook.scenario_for(c), 0, opts)
                tr = run_episode(sc, simhook.policy_for(c), run_seed(MASTER_SEED, c, i), log_frames=False)
                n += tr.outcome != "survived"
            row[c.params["approach_speed"]] = n
        out[name] = row
    return out


def markdown(protocol: str, counts: dict, runs: int) -> str:
    speeds = sorted(next(iter(counts.values())))
    lines = [f"| {protocol}: walker | " + " | ".join(f"{v:.2f} m/s" for v in speeds) + " |",
             "|---|" + "---|" * len(speeds)]
    for name, row in counts.items():
        lines.append(f"| {name} | " + " | ".join(f"{row[v]}/{runs}" for v in speeds) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m catchme.eval.studies.approach_effect",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=20, help="runs per speed step (default 20, the harness's)")
    ap.add_argument("--protocol", default="avoid-stop,avoid-wall", help="comma-separated (default avoid-stop,avoid-wall)")
    a = ap.parse_args(argv)
    protos = [p.strip() for p in a.protocol.split(",") if p.strip()]
    bad = [p for p in protos if p not in ("avoid-stop", "avoid-wall", "avoid-through")]
    if a.runs < 1 or bad or not protos:
        print(f"approach_effect: give --runs >= 1 and protocols of avoid-stop, avoid-wall, avoid-through"
              f"{' (not ' + ', '.join(bad) + ')' if bad else ''}", file=sys.stderr)
        return 2
    for p in protos:
        print(markdown(p, crash_counts(p, a.runs), a.runs) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
