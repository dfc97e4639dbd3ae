"""How often and by how much the safety layer changes the MPC's command (issue 21, point 6).

The MPC's flown command is the safety layer's output (``catchme.mpc.safety``),
and ``MpcPolicy.diagnostics()["command_before_safety"]`` is the bounded
command the layer was given. A comparison of the MPC should not be one of the
layer, so this measures, per protocol, over every control step:

- the share of steps where the layer changed the command: a velocity
  component changed by more than ``VEL_TOL`` (1e-3 m/s) or the yaw rate by
  more than ``YAW_TOL`` (1e-3 rad/s); split into velocity and yaw-rate
  changes, and by whether the MPC solved or fell back (the heuristic's
  velocity, ``diagnostics()["fallback"]``);
- the size of the change: median / p90 / max of the planar velocity
  difference norm |u_before - u_after| over the steps where the velocity
  changed, and the share of all steps where the layer cut the planar speed to
  less than half (a speed above ``VEL_TOL`` before); median / p90 of the
  yaw-rate change over the steps where the yaw rate changed;
- which of the layer's rules acted (``catchme.mpc.safety.acting_rules``:
  this frame's points, the braking term, the blind segments' virtual
  points, the memory, the look-ahead, the yaw-rate bound at speed), as a
  share of all steps.

Simulated: ``catchme.mpc.MpcPolicy`` (OSQP) flies the harness's cell of each
protocol in :data:`PROTOCOLS` (``catchme.eval.studies.readings_evidence.harness_scenario``:
the full variant in the open space, the avoid variant on avoid-stop,
avoid-through and avoid-wall at 2 m/s, the middle of their 1-3 m/s cells,
and in the maze), seeds 0 to N-1, ending at the first crash as the harness
does (``stop_on_crash``). Recorded (when the VL53L5CX recordings are found):
the same policy on the four-sensor step sequences built from the one-sensor
recordings (``catchme.eval.studies.step_equivalence.recorded_steps``, the
path the C step's equivalence is checked on), full and avoid variants, reset
at each sequence; the drone does not move with the command there, so the
layer sees the recorded scene, not one its command made.

Run::

    python -m catchme.eval.studies.safety_share [--seeds N] [--no-recorded] [--layer-rows] [--out DIR]

(``--layer-rows``: the MPC with ``constraints.layer_rows``, the layer's
bounds as rows of its QP; off by default)

which prints the markdown table and writes ``DIR/safety_share.json`` and
``DIR/safety_share.md`` (default ``out/safety-share``).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

#: (protocol, MPC variant, harness cell or None for the first): what is flown.
PROTOCOLS = (
    ("open-space", "full", None),
    ("avoid-stop", "avoid", "v2.00"),
    ("avoid-through", "avoid", "v2.00"),
    ("avoid-wall", "avoid", "v2.00"),
    ("maze", "avoid", None),
)
#: Recorded frames: the MPC variants replayed on them.
RECORDED_VARIANTS = ("full", "avoid")
#: A velocity component changed by more than this (m/s) is a change.
VEL_TOL = 1e-3
#: A yaw rate changed by more than this (rad/s) is a change.
YAW_TOL = 1e-3


def _default_policy(variant: str, layer_rows: bool = False):
    from catchme.mpc import MpcPolicy, MpcSettings
    pol = MpcPolicy(MpcSettings().replace(constraints={"layer_rows": layer_rows}), variant=variant)
    pol.safety.explain = True  # diagnostics()["safety_rules"]: which rules acted
    return pol


def _share(mask) -> float | None:
    mask = np.asarray(mask, bool)
    return float(mask.mean()) if mask.size else None


def rule_shares(rules) -> dict:
    """Per rule of the layer (``catchme.mpc.safety.RULES``), the share of the
    steps it acted on; ``rules`` is one ``{rule: bool}`` (or None: not
    recorded) per step. None per rule when no step was recorded."""
    from catchme.mpc.safety import RULES
    rec = [r for r in rules if r is not None]
    return {k: (float(np.mean([bool(r.get(k)) for r in rec])) if rec else None) for k in RULES}


def summarise(before, after, fallback) -> dict:
    """The layer's statistics over a set of steps.

    Parameters
    ----------
    before, after : array_like, shape (n, 3)
        Per step the command (vx, vy, yaw rate) given to the layer and the one
        it returned.
    fallback : array_like of bool, shape (n,)
        Per step whether the MPC fell back (its command was the heuristic's).

    Returns
    -------
    dict
        ``steps``, ``fallback_steps``; shares (None when there are no steps
        to take one of): ``changed``, ``velocity_changed``, ``yaw_changed``,
        ``changed_solved``, ``changed_fallback``, ``speed_halved``; and
        ``dv_median``, ``dv_p90``, ``dv_max`` (m/s, over the steps where the
        velocity changed; None without one); ``dr_median``, ``dr_p90``
        (rad/s, |yaw-rate change| over the steps where the yaw rate changed).
    """
    b = np.asarray(before, float).reshape(-1, 3)
    a = np.asarray(after, float).reshape(-1, 3)
    fb = np.asarray(fallback, bool).reshape(-1)
    if not (len(b) == len(a) == len(fb)):
        raise ValueError(f"summarise: {len(b)} before, {len(a)} after, {len(fb)} fallback flags")
    d = np.abs(a - b)
    vel = (d[:, 0] > VEL_TOL) | (d[:, 1] > VEL_TOL)
    yaw = d[:, 2] > YAW_TOL
    changed = vel | yaw
    dv = np.hypot(a[:, 0] - b[:, 0], a[:, 1] - b[:, 1])[vel]
    dr = d[yaw, 2]
    sb, sa = np.hypot(b[:, 0], b[:, 1]), np.hypot(a[:, 0], a[:, 1])
    halved = (sb > VEL_TOL) & (sa < 0.5 * sb)
    return {
        "steps": int(len(b)), "fallback_steps": int(fb.sum()),
        "changed": _share(changed), "velocity_changed": _share(vel), "yaw_changed": _share(yaw),
        "changed_solved": _share(changed[~fb]), "changed_fallback": _share(changed[fb]),
        "speed_halved": _share(halved),
        "dv_median": float(np.median(dv)) if dv.size else None,
        "dv_p90": float(np.percentile(dv, 90)) if dv.size else None,
        "dv_max": float(dv.max()) if dv.size else None,
        "dr_median": float(np.median(dr)) if dr.size else None,
        "dr_p90": float(np.percentile(dr, 90)) if dr.size else None,
    }


def episode_steps(trajectory) -> tuple[np.ndarray, np.ndarray, np.ndarray, list]:
    """(before, after, fallback, rules) per control step of a simulated episode
    (``Trajectory.commands`` and ``.diagnostics`` are one row per step;
    rules: ``diagnostics()["safety_rules"]`` or None); steps without a
    command sent are left out."""
    before, after, fb, rules = [], [], [], []
    for c, d in zip(trajectory.commands, trajectory.diagnostics):
        pre = d.get("command_before_safety")
        if pre is None or not np.all(np.isfinite(c)):
            continue
        before.append(pre)
        after.append(c)
        fb.append(bool(d.get("fallback")))
        rules.append(d.get("safety_rules"))
    return (np.array(before, float).reshape(-1, 3), np.array(after, float).reshape(-1, 3),
            np.array(fb, bool), rules)


def simulated(scenario, variant: str, seeds, make_policy=_default_policy) -> dict:
    """Fly ``scenario`` once per seed with a fresh policy and summarise the layer.

    Parameters
    ----------
    scenario : catchme.eval.sim.Scenario
    variant : str
        The MPC variant (``full``, ``avoid``).
    seeds : iterable of int
    make_policy : callable
        ``make_policy(variant)`` -> a policy with ``diagnostics()["command_before_safety"]``
        and ``["fallback"]`` (default: ``catchme.mpc.MpcPolicy``).

    Returns
    -------
    dict
        :func:`summarise`'s statistics over all the seeds' steps, plus
        ``seeds`` and ``outcomes`` (simulator outcome counts).
    """
    from catchme.eval.sim import run_episode
    parts, outcomes = [], {}
    seeds = list(seeds)
    for s in seeds:
        tr = run_episode(scenario, make_policy(variant), s, log_frames=False, stop_on_crash=True)
        parts.append(episode_steps(tr))
        outcomes[tr.outcome] = outcomes.get(tr.outcome, 0) + 1
    b, a, f = (np.concatenate([p[i] for p in parts]) for i in range(3))
    rules = [r for p in parts for r in p[3]]
    return {**summarise(b, a, f), "rules": rule_shares(rules), "seeds": seeds, "outcomes": outcomes}


def replayed(sequences, variant: str, make_policy=_default_policy) -> dict:
    """The policy stepped through recorded step sequences (reset at each);
    :func:`summarise`'s statistics plus ``sequences``."""
    pol = make_policy(variant)
    before, after, fb, rules = [], [], [], []
    for seq in sequences:
        pol.reset()
        for frames, yaw, t in seq:
            c = pol.step(frames, yaw, t)
            d = pol.diagnostics()
            before.append(d["command_before_safety"])
            after.append((c.vx, c.vy, c.yaw_rate))
            fb.append(bool(d["fallback"]))
            rules.append(d.get("safety_rules"))
    return {**summarise(before, after, fb), "rules": rule_shares(rules), "sequences": len(sequences)}


def _commit() -> str:
    """The checkout's short commit (as the evidence study records it)."""
    from catchme.eval.studies.readings_evidence import _commit as commit

    return commit()


def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:.0f} %"


def _ms(x) -> str:
    return "-" if x is None else f"{x:.2f}"


def _deg(x) -> str:
    return "-" if x is None else f"{np.degrees(x):.0f}"


def markdown(result: dict) -> str:
    """The table of a :func:`main` result."""
    lines = [f"`{result['command']}` (commit {result['commit']}; {result['seeds']} seeds a protocol, "
             f"change: > {VEL_TOL:g} m/s in vx or vy or > {YAW_TOL:g} rad/s in yaw rate)", "",
             "| frames | protocol (cell) | variant | runs: outcomes | steps | changed | velocity / yaw rate changed "
             "| changed when solved / fell back (fallback steps) | velocity change median / p90 / max (m/s) "
             "| speed cut to < half | yaw-rate change median / p90 (deg/s) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in result["rows"]:
        where = r["protocol"] + (f" ({r['cell']})" if r.get("cell") else "")
        runs = (", ".join(f"{k} {v}" for k, v in sorted(r["outcomes"].items()))
                if "outcomes" in r else f"{r['sequences']} sequences")
        lines.append(
            f"| {r['frames']} | {where} | {r['variant']} | {runs} | {r['steps']} | {_pct(r['changed'])} "
            f"| {_pct(r['velocity_changed'])} / {_pct(r['yaw_changed'])} "
            f"| {_pct(r['changed_solved'])} / {_pct(r['changed_fallback'])} ({r['fallback_steps']}) "
            f"| {_ms(r['dv_median'])} / {_ms(r['dv_p90'])} / {_ms(r['dv_max'])} | {_pct(r['speed_halved'])} "
            f"| {_deg(r.get('dr_median'))} / {_deg(r.get('dr_p90'))} |")
    from catchme.mpc.safety import RULES
    lines += ["", "Share of all steps each rule acted on (`catchme.mpc.safety.acting_rules`; several may act on a step):",
              "", "| frames | protocol (cell) | variant | " + " | ".join(RULES) + " |",
              "|---|---|---|" + "---|" * len(RULES)]
    for r in result["rows"]:
        where = r["protocol"] + (f" ({r['cell']})" if r.get("cell") else "")
        ru = r.get("rules") or {}
        lines.append(f"| {r['frames']} | {where} | {r['variant']} | "
                     + " | ".join(_pct(ru.get(k)) for k in RULES) + " |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    """Command line: ``python -m catchme.eval.studies.safety_share [--seeds N] [--no-recorded] [--out DIR]``."""
    ap = argparse.ArgumentParser(prog="python -m catchme.eval.studies.safety_share",
                                 description=__doc__.split("\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=5, help="seeds 0..N-1 per simulated protocol (default 5)")
    ap.add_argument("--no-recorded", action="store_true", help="skip the recorded frames")
    ap.add_argument("--recorded-limit", type=int, default=None,
                    help="the first K recorded sequences only (default: all)")
    ap.add_argument("--layer-rows", action="store_true",
                    help="the MPC with constraints.layer_rows (the layer's bounds as QP rows; off by default)")
    ap.add_argument("--out", type=Path, default=Path("out/safety-share"), help="output folder (default out/safety-share)")
    a = ap.parse_args(argv)
    if a.seeds < 1:
        print("error: --seeds must be >= 1", file=sys.stderr)
        return 2
    from catchme.eval.studies.readings_evidence import harness_scenario
    from catchme.eval.studies.step_equivalence import have_recordings, recorded_steps
    t0 = time.time()

    def make(variant):
        return _default_policy(variant, a.layer_rows)

    def log(msg):
        print(f"[{time.time() - t0:6.1f} s] {msg}", file=sys.stderr, flush=True)

    rows = []
    for proto, variant, cell in PROTOCOLS:
        r = simulated(harness_scenario(proto, variant, cell), variant, range(a.seeds), make_policy=make)
        rows.append({"frames": "simulated", "protocol": proto, "cell": cell, "variant": variant, **r})
        log(f"{proto}: {r['steps']} steps, changed {_pct(r['changed'])}")
    if not a.no_recorded:
        if have_recordings():
            seqs = recorded_steps(limit=a.recorded_limit)
            for variant in RECORDED_VARIANTS:
                r = replayed(seqs, variant, make_policy=make)
                rows.append({"frames": "recorded", "protocol": "VL53L5CX recordings", "cell": None,
                             "variant": variant, **r})
                log(f"recorded {variant}: {r['steps']} steps, changed {_pct(r['changed'])}")
        else:
            log("recordings not found (CATCHME_DATA or the shared folder): no recorded rows")
    cmd = f"python -m catchme.eval.studies.safety_share --seeds {a.seeds}"
    cmd += " --no-recorded" if a.no_recorded else ""
    cmd += f" --recorded-limit {a.recorded_limit}" if a.recorded_limit is not None else ""
    cmd += " --layer-rows" if a.layer_rows else ""
    cmd += f" --out {a.out}"
    result = {"command": cmd, "commit": _commit(), "seeds": a.seeds, "layer_rows": a.layer_rows,
              "vel_tol": VEL_TOL, "yaw_tol": YAW_TOL,
              "rows": rows, "wall_s": round(time.time() - t0, 1)}
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "safety_share.json").write_text(json.dumps(result, indent=1, default=str))
    (a.out / "safety_share.md").write_text(markdown(result))
    print(markdown(result))
    log(f"wrote {a.out}/safety_share.json, safety_share.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
