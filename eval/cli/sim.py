"""``catchme sim``: fly one simulated episode and write its log and pictures.

Writes into ``--out``: ``trajectory.npz`` (the arrays of the Trajectory),
``summary.json`` (outcome, flight time, per-run draws, and what produced it:
scenario file, policy, seed, calibration file and values, git commit),
``topdown.png`` and ``episode.gif``.

Every input is checked before the episode starts (bad values are one line
and exit 2); nothing is written until the episode has been flown.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from catchme.eval.cli.validators import duration, nonneg_int, out_dir
from catchme.eval.errors import UserError

#: ``catchme.eval.sim.scenario.DEFAULT_SCENARIO``, spelt out so that ``--help`` need
#: not import the simulator (numpy); tests/test_sim_cli.py checks they agree.
DEFAULT_SCENARIO = "open-space"

POLICIES = ("heuristic", "hover", "mpc", "thesis-c", "mpc-c-step")


class HoverPolicy:
    """Hover still: the reference without any avoidance."""

    def step(self, frames, yaw, t):
        from catchme.policy import HOVER
        return HOVER


#: Readings of the heuristic (``HeuristicSettings`` presets, docs/perception.md).
PRESETS = ("as_flown", "as_written")


def make_policy(name: str, variant: str, preset: str = "as_flown"):
    """The policy called ``name``: ``heuristic`` in the scenario's variant with
    the ``preset`` settings (the C app as flown, or the prose reading),
    ``hover``, ``mpc`` (``mpc.MpcPolicy``, variant ``avoid`` for the avoid
    variant, else ``full``), ``thesis-c`` (the heuristic's whole step in C,
    ``codegen.step.CStepPolicy``, built for the host: as flown only) or
    ``mpc-c-step`` (the MPC's whole step in C with the generated solver,
    ``codegen.step.CMpcStepPolicy``, in ``mpc``'s variant)."""
    if name == "hover":
        return HoverPolicy()
    if name == "thesis-c":
        import catchme.policy as policy
        from catchme.codegen.step import CStepPolicy
        try:
            return CStepPolicy(getattr(policy.HeuristicSettings, preset)(), variant, as_sent=True)
        except ValueError as e:  # a reading the C lacks
            raise UserError(f"--policy thesis-c --preset {preset}: {e}") from None
    if name == "mpc-c-step":
        import catchme.mpc as mpc
        from catchme.codegen.step import CMpcStepPolicy
        return CMpcStepPolicy(mpc.MpcSettings(), "avoid" if variant == "avoid" else "full")
    if name == "mpc":
        import catchme.mpc as mpc
        return mpc.MpcPolicy(variant="avoid" if variant == "avoid" else "full")
    import catchme.policy as policy
    return policy.HeuristicPolicy(getattr(policy.HeuristicSettings, preset)(), variant=policy.Variant(variant))


def _git_commit():
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                              cwd=Path(__file__).resolve().parent, timeout=5).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return ""


def register(subparsers):
    """Add the ``sim`` subcommand."""
    p = subparsers.add_parser("sim", help="fly one simulated episode; write log, plot, animation")
    p.add_argument("--scenario", default=DEFAULT_SCENARIO,
                   help=f"scenario file or shipped name (default {DEFAULT_SCENARIO})")
    p.add_argument("--policy", default="heuristic", choices=POLICIES)
    p.add_argument("--preset", default="as_flown", choices=PRESETS,
                   help="the heuristic's reading: the C app as flown (default) or the thesis's prose")
    p.add_argument("--variant", default=None, choices=("full", "search", "focus", "avoid"),
                   help="policy variant (default: the scenario's)")
    p.add_argument("--seed", type=nonneg_int, default=0, help="episode seed, >= 0 (default 0)")
    p.add_argument("--duration", type=duration, default=None,
                   help="override the scenario's (s, > 0)")
    p.add_argument("--out", type=out_dir, default=Path("sim-out"),
                   help="output folder, made if missing (default sim-out)")
    p.add_argument("--no-gif", action="store_true", help="skip the animation")
    cal = p.add_mutually_exclusive_group()
    cal.add_argument("--calibration", metavar="FILE", type=Path, default=None,
                     help="person parameters from this calibration file (eval/sim/calibration.toml's "
                          "format; default: that packaged file, as the harness uses)")
    cal.add_argument("--no-calibration", action="store_true",
                     help="fly the scenario as written, without calibrated person parameters")
    p.set_defaults(func=run)


def run(args) -> int:
    from dataclasses import replace

    import numpy as np

    from catchme.eval.sim import calibration as cal
    from catchme.eval.sim import load, run_episode
    from catchme.eval.studies.episode_plots import animate, plot_topdown
    from catchme.eval.sim.scenario import ScenarioError

    try:
        sc = load(args.scenario)
    except ScenarioError as e:
        msg = str(e) if str(e).startswith(str(args.scenario)) else f"{args.scenario}: {e}"
        raise UserError(f"--scenario {msg}") from None
    # The same person parameters as the harness's cells, so a seed here and
    # in `catchme reproduce` fly the same episode. A bad file raises
    # CalibrationError, a UserError naming the key.
    cal_file = None if args.no_calibration else Path(args.calibration or cal.PATH)
    calibration = {} if cal_file is None else cal.values(cal_file)
    sc = cal.apply(sc, calibration)
    if args.duration is not None:
        sc = replace(sc, duration=args.duration)
    variant = args.variant or sc.variant
    pol = make_policy(args.policy, variant, args.preset)
    traj = run_episode(sc, pol, args.seed, progress=sys.stderr.isatty())
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:  # e.g. read-only for root too, which os.access cannot tell
        raise UserError(f"cannot make {out}: {e.strerror}; give another --out") from None
    diag_keys = sorted({k for d in traj.diagnostics for k in d})
    diag = {f"diag_{k}": [_num(d.get(k)) for d in traj.diagnostics] for k in diag_keys}
    np.savez_compressed(out / "trajectory.npz", t=traj.t, pose=traj.pose, velocity=traj.velocity,
                        people=traj.people, frame_t=traj.frame_t, frames=traj.frames,
                        commands=traj.commands, **{k: _stack(v) for k, v in diag.items()})
    summary = traj.summary()
    summary["produced_by"] = {
        "command": "catchme sim " + " ".join(sys.argv[2:]) if len(sys.argv) > 1 else "catchme sim",
        "scenario_file": sc.source, "policy": args.policy, "variant": variant,
        "preset": args.preset if args.policy == "heuristic" else None,
        "seed": args.seed, "duration": sc.duration, "calibration": calibration,
        "calibration_file": None if cal_file is None else str(cal_file.resolve()),
        "git_commit": _git_commit(),
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=_json))
    plot_topdown(traj, sc, out / "topdown.png")
    if not args.no_gif:
        animate(traj, sc, out / "episode.gif")
    print(f"{sc.name} seed {args.seed}: {traj.outcome} after {traj.flight_time:.1f} s "
          f"(min separation {traj.min_separation:.2f} m) -> {out}/")
    return 0


def _num(v):
    import numpy as np

    if v is None:
        return np.nan
    if hasattr(v, "value"):
        return v.value
    return v


def _stack(col):
    """A diagnostics column as a plain array (npz without pickle): arrays are
    stacked with NaN where missing, numbers as floats, anything else as text."""
    import numpy as np

    shapes = {np.shape(v) for v in col if isinstance(v, np.ndarray)}
    if len(shapes) == 1:
        shape = shapes.pop()
        return np.stack([np.asarray(v, float) if isinstance(v, np.ndarray)
                         else np.full(shape, np.nan) for v in col])
    try:
        return np.array(col, dtype=float)
    except (TypeError, ValueError):
        return np.array([str(x) for x in col])


def _json(o):
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, float):
        return o
    return str(o)
