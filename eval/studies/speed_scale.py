"""How much the thesis's speed script overstates a chase log's speed.

The thesis's speed script (``plotter/main.py``) divides each Vicon step by
20 ms; the logs' samples come 25 ms apart at their start and farther apart
the longer a log runs (shared/data/thesis-flights/README.md). So its bias
depends on the stretch it measured: on the avoid-stop approach windows (the
first seconds of short logs) the corrected / script ratio is 0.793
(``protocols.SPEED_FACTOR``, docs/thesis-flights.md); over a whole chase
log it is this study's. Per chase log (general1, test1, test2, maze1): the
helmet's script-style mean speed (every step over 20 ms, steps across a
tracking gap above :data:`MAX_GAP` s left out), its logged-time mean speed
over the same steps, their ratio and the mean sample interval; then each
log's speed predicted from its script-style speed and the other logs'
median ratio (leave one out). The cage has no log; its thesis figures
(2.5 m/s mean, 3.0 m/s peaks over 60 s flights) on this scale are the
cage's ``chase-scale`` cell (``protocols.CHASE_SPEED_FACTOR``).

``python -m catchme.eval.studies.speed_scale``
"""
from __future__ import annotations

import argparse

import numpy as np

LOGS = ("general1", "test1", "test2", "maze1")
#: The script's assumed sample interval (s).
SCRIPT_DT = 0.02
#: Steps across a tracking gap longer than this (s) are left out.
MAX_GAP = 0.3


def log_speeds(name: str, root=None) -> dict:
    """Script-style and logged-time mean helmet speed (m/s), their ratio,
    the mean sample interval (s) and the log's length (s)."""
    from catchme.eval.data import flights

    h = flights.load_run(name, root).helmet
    ok = np.isfinite(h.pos).all(axis=1)
    t, p = h.t[ok], h.pos[ok, :2]
    d = np.hypot(*np.diff(p, axis=0).T)
    dt = np.diff(t)
    m = (dt > 0) & (dt < MAX_GAP)
    script = float(np.mean(d[m] / SCRIPT_DT))
    logged = float(d[m].sum() / dt[m].sum())
    return {"log": name, "script": script, "logged": logged, "ratio": logged / script,
            "mean_dt": float(dt[m].mean()), "length": float(t[-1] - t[0])}


def leave_one_out(rows) -> list[dict]:
    """Each log's logged-time speed predicted from its script-style speed and
    the other logs' median ratio, with the relative error."""
    out = []
    for r in rows:
        others = float(np.median([o["ratio"] for o in rows if o is not r]))
        pred = r["script"] * others
        out.append({"log": r["log"], "others_ratio": others, "predicted": pred,
                    "error": (pred - r["logged"]) / r["logged"]})
    return out


def main(argv=None) -> int:
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args(argv)
    from catchme.eval.data import flights
    from catchme.eval.harness.protocols import CHASE_SPEED_FACTOR, SPEED_FACTOR

    if flights.data_root() is None:
        raise SystemExit("speed_scale: the thesis's Vicon logs are absent (shared/data/thesis-flights or CATCHME_SHARED)")
    rows = [log_speeds(n) for n in LOGS]
    loo = {r["log"]: r for r in leave_one_out(rows)}
    print("| log | length (s) | mean sample interval (ms) | script-style mean (m/s) | logged-time mean (m/s) | "
          "ratio | predicted from the others' median ratio (m/s) | error |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        o = loo[r["log"]]
        print(f"| {r['log']} | {r['length']:.0f} | {1000 * r['mean_dt']:.1f} | {r['script']:.2f} | {r['logged']:.2f} | "
              f"{r['ratio']:.3f} | {o['predicted']:.2f} | {o['error']:+.0%} |")
    med = float(np.median([r["ratio"] for r in rows]))
    print(f"\nMedian ratio {med:.3f} (protocols.CHASE_SPEED_FACTOR = {CHASE_SPEED_FACTOR}; the approach windows' "
          f"{SPEED_FACTOR}). The cage's 2.5 / 3.0 m/s on it: {2.5 * CHASE_SPEED_FACTOR:.2f} / "
          f"{3.0 * CHASE_SPEED_FACTOR:.2f} m/s (on the approach scale {2.5 * SPEED_FACTOR:.2f} / "
          f"{3.0 * SPEED_FACTOR:.2f}).")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
