"""The whole step in C against the Python policy, step by step: the
equivalence figures of docs/codegen.md ("The whole step in C"), for both
back-ends, on random, recorded and simulated frame sequences::

    python -m catchme.eval.studies.step_equivalence                    # heuristic: random, recorded, simulated
    python -m catchme.eval.studies.step_equivalence --sets random recorded
    python -m catchme.eval.studies.step_equivalence --sim              # heuristic shadow flights only
    python -m catchme.eval.studies.step_equivalence --mpc              # MPC: C solver, then against OSQP
    python -m catchme.eval.studies.step_equivalence --mpc --sim        # MPC shadow flights only
    python -m catchme.eval.studies.step_equivalence --reading as_python_controller   # the focus protocol's reading

Heuristic: ``catchme.codegen.step.CStepPolicy`` against
``HeuristicPolicy(as_flown)``, or (``--reading``) the Python controller's
reading, in its own float64 (``as_python_controller``) or in the C's float32
(``as_python_controller_f32``: the rules alone). MPC: ``CMpcStepPolicy`` against the live
``MpcPolicy`` with the same perception settings
(``catchme.codegen.step.mpc_heuristic_settings``) and the same generated C
solver (``CSolverAdapter``; or OSQP), so a difference is the C glue's.
Simulated sequences are shadow flights: the Python policy flies, the C steps
on the very same (float32) inputs each frame (``Shadow``).

The tests (tests/test_codegen_step*.py) run small versions of these through
the same functions.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys

import numpy as np

from catchme.codegen import step
from catchme.eval.studies.synthetic import random_sequences
from catchme.policy import HeuristicPolicy, HeuristicSettings, Variant
from catchme.policy.frames import FRAME_PERIOD

#: Command agreement (m/s, rad/s): a step is within when its largest error is at most this.
TOL = 1e-3
AS_FLOWN = HeuristicSettings.as_flown()
#: ``--reading``: the heuristic's settings the C twin is set against.
READINGS = {"as_flown": AS_FLOWN, "as_python_controller": HeuristicSettings.as_python_controller(),
            "as_python_controller_f32": HeuristicSettings.as_python_controller(single_precision=True)}
#: The protocols of the shadow flights (each one's first cell).
PROTOCOLS = ("detection", "focus", "avoid-stop", "avoid-through", "avoid-wall", "open-space", "maze", "cage")
SETS = ("random", "recorded", "sim")


# --- inputs ----------------------------------------------------------------------------

def random_steps(seed: int = 1, n: int = 3000) -> list[list[tuple]]:
    """Random step sequences: ``synthetic.random_sequences`` with a yaw and a time.

    Parameters
    ----------
    seed : int
        Seed of ``numpy.random.default_rng``.
    n : int
        At least this many steps in all.

    Returns
    -------
    list of list of (frames, yaw, t)
        Per sequence its steps: frames (4, 8, 8) (float32 values, as the
        drone's: both sides see the same), yaw 0.05 rad per step, time from
        3 s at 15 Hz.
    """
    out = []
    for seq in random_sequences(np.random.default_rng(seed), n):
        f32 = seq.astype(np.float32).astype(float)  # the drone's inputs are float32: both see the same
        out.append([(f, 0.05 * i, 3.0 + i * FRAME_PERIOD) for i, f in enumerate(f32)])
    return out


def have_recordings() -> bool:
    """Whether the VL53L5CX recordings are found (``CATCHME_DATA`` or the shared folder)."""
    from catchme.eval.data.recordings import data_root
    return data_root() is not None


def recorded_steps(length: int = 90, limit: int | None = None) -> list[list[tuple]]:
    """Four-sensor step sequences built from the one-sensor recordings.

    The front sensor plays a run in order, the other three stretches of it
    from random times (seed 3).

    Parameters
    ----------
    length : int
        Steps per sequence; runs not longer than this are left out.
    limit : int or None
        The first ``limit`` sequences only (the same as without a limit),
        loading only the runs they need; None: all.

    Returns
    -------
    list of list of (frames, yaw, t)
        Per sequence its steps, with the run's yaw and time; empty without
        the recordings.
    """
    from catchme.eval.data.recordings import list_runs, load_run
    runs = list_runs() if have_recordings() else []
    rng = np.random.default_rng(3)
    out = []
    for name in runs:
        if limit is not None and len(out) >= limit:
            break
        rec = load_run(name)
        fr = np.asarray(rec.frames, dtype=np.float32).astype(float)
        if len(fr) <= length:
            continue
        yaw = rec.yaw_at(rec.t)
        for k in range(0, len(fr) - length, length):
            starts = rng.integers(0, len(fr) - length, 4)
            starts[0] = k  # the front sensor plays the run in order, the others stretches of it
            sets = np.stack([fr[s:s + length] for s in starts], axis=1)
            out.append([(sets[i], yaw[k + i], rec.t[k + i]) for i in range(length)])
    return out[:limit]


# --- replays -----------------------------------------------------------------------------

def heuristic_replay(sequences, variant: str = "full", settings: HeuristicSettings = AS_FLOWN):
    """The heuristic C step against ``HeuristicPolicy`` over step sequences.

    Parameters
    ----------
    sequences : list of list of (frames, yaw, t)
        As ``random_steps`` or ``recorded_steps`` give; both policies are reset
        at the start of each.
    variant : str
        ``full``, ``search``, ``focus`` or ``avoid``.
    settings : HeuristicSettings
        A reading the C step implements (as flown, the Python controller's; it refuses others).

    Returns
    -------
    err : numpy.ndarray
        Absolute errors (n, 3) of vx, vy and yaw rate, one row per step.
    states : list of (str, str)
        Per step the Python and the C state.
    """
    py, c = HeuristicPolicy(settings, Variant(variant)), step.CStepPolicy(settings, variant)
    err, states = [], []
    for seq in sequences:
        py.reset()
        c.reset()
        for frames, yaw, t in seq:
            a, b = py.step(frames, yaw, t), c.step(frames, yaw, t)
            err.append([a.vx - b.vx, a.vy - b.vy, a.yaw_rate - b.yaw_rate])
            states.append((py.state.value, c.diagnostics()["state"]))
    return np.abs(np.array(err)), states


def python_mpc(settings, variant: str, solver: str = "c"):
    """The Python reference of the MPC back-end.

    Parameters
    ----------
    settings : catchme.mpc.MpcSettings
        The MPC's settings; the perception's are ``step.mpc_heuristic_settings`` of them.
    variant : str
        ``full``, ``avoid`` or ``focus``.
    solver : str
        ``c``: the generated C solver (``CSolverAdapter``), as the C step's;
        ``osqp``: OSQP.

    Returns
    -------
    catchme.mpc.MpcPolicy
    """
    from catchme.codegen.policy_solver import CSolverAdapter
    from catchme.mpc import MpcPolicy
    sol = CSolverAdapter(settings) if solver == "c" else "osqp"
    return MpcPolicy(settings, variant, heuristic_settings=step.mpc_heuristic_settings(settings), solver=sol)


def mpc_replay(sequences, variant: str = "full", solver: str = "c", settings=None) -> list[tuple]:
    """The MPC C step against the Python ``MpcPolicy`` over step sequences.

    Parameters
    ----------
    sequences : list of list of (frames, yaw, t)
        As ``random_steps`` or ``recorded_steps`` give; both policies (and
        the Python one's solver) are reset at the start of each.
    variant : str
        ``full``, ``avoid`` or ``focus``.
    solver : str
        The Python side's solver (``python_mpc``).
    settings : catchme.mpc.MpcSettings or None
        None: the defaults.

    Returns
    -------
    list of tuple
        Per step: command error (max over vx, vy, yaw rate), parameter-vector
        error, Python state, C state, Python fallback, C fallback.
    """
    from catchme.mpc import MpcSettings
    s = settings or MpcSettings()
    py, c = python_mpc(s, variant, solver), step.CMpcStepPolicy(s, variant)
    rows = []
    for seq in sequences:
        py.reset()
        c.reset()
        if hasattr(py.solver, "reset"):
            py.solver.reset()
        for frames, yaw, t in seq:
            a, b = py.step(frames, yaw, t), c.step(frames, yaw, t)
            e = max(abs(a.vx - b.vx), abs(a.vy - b.vy), abs(a.yaw_rate - b.yaw_rate))
            rows.append((e, float(np.abs(py.params - c.params).max()), py.state.value,
                         c.diagnostics()["state"], py.used_fallback, bool(c.status & 64)))
    return rows


# --- shadow flights ------------------------------------------------------------------------

class Shadow:
    """A policy that flies ``main`` and steps ``other`` alongside on the same inputs.

    Both get the frames rounded to float32 (the drone's inputs).

    Parameters
    ----------
    main, other
        Policies (``reset()``, ``step(frames, yaw, t)``); ``main``'s commands fly.

    Attributes
    ----------
    errors : list of float
        Per step the largest command difference (vx, vy, yaw rate).
    """

    def __init__(self, main, other):
        self.main, self.other, self.errors = main, other, []

    def reset(self):
        self.main.reset()
        self.other.reset()

    def step(self, frames, yaw, t):
        f = None if frames is None else np.asarray(frames, dtype=np.float32).astype(float)
        a, b = self.main.step(f, yaw, t), self.other.step(f, yaw, t)
        self.errors.append(max(abs(a.vx - b.vx), abs(a.vy - b.vy), abs(a.yaw_rate - b.yaw_rate)))
        return a

    def diagnostics(self):
        return self.main.diagnostics()


class Float32Yaw:
    """A policy given its yaw rounded to float32.

    The control of the MPC's shadow figures: how far the Python policy itself
    moves on a float32 input.

    Parameters
    ----------
    policy
        The wrapped policy.
    """

    def __init__(self, policy):
        self.policy = policy

    def reset(self):
        self.policy.reset()

    def step(self, frames, yaw, t):
        return self.policy.step(frames, float(np.float32(yaw)), t)


def _first_cell_scenario(protocol: str, variant: str, duration: float):
    from catchme.eval.harness import PROTOCOLS as P
    from catchme.eval.harness.simhook import scenario_for
    sc = scenario_for(P[protocol].make_cells(variant)[0])
    return dataclasses.replace(sc, duration=min(sc.duration, duration))


def heuristic_shadow_errors(protocol: str, seeds=range(2), duration: float = 40.0,
                            settings: HeuristicSettings = AS_FLOWN) -> np.ndarray:
    """Per-step command differences, heuristic C step vs Python, in shadow flights.

    Parameters
    ----------
    protocol : str
        A harness protocol; its first cell is flown, with the protocol's first
        thesis variant (else ``full``).
    seeds : iterable of int
        One episode per seed.
    duration : float
        At most this many seconds per episode.
    settings : HeuristicSettings
        Both sides' (a reading the C implements).

    Returns
    -------
    numpy.ndarray
        The largest command difference of each step of every episode.
    """
    from catchme.eval.harness import PROTOCOLS as P
    from catchme.eval.sim.runner import run_episode

    p = P[protocol]
    variant = p.policies[0] if p.policies else "full"
    sc = _first_cell_scenario(protocol, variant, duration)
    errors = []
    for seed in seeds:
        sh = Shadow(HeuristicPolicy(settings, Variant(variant)), step.CStepPolicy(settings, variant))
        run_episode(sc, sh, seed, log_frames=False, stop_on_crash=False)
        errors += sh.errors
    return np.array(errors)


def mpc_shadow_errors(protocol: str, seeds=range(1), duration: float = 15.0, control: bool = False) -> np.ndarray:
    """Per-step command differences, MPC C step vs Python, in shadow flights.

    Parameters
    ----------
    protocol : str
        A harness protocol; its first cell is flown by the Python ``MpcPolicy``
        (C solver) in the variant of the protocol's first thesis policy
        (``avoid``, ``focus``, else ``full``).
    seeds : iterable of int
        One episode per seed.
    duration : float
        At most this many seconds per episode.
    control : bool
        Step a second Python policy given its yaw rounded to float32
        (``Float32Yaw``) instead of the C.

    Returns
    -------
    numpy.ndarray
        The largest command difference of each step of every episode.
    """
    from catchme.eval.harness import PROTOCOLS as P
    from catchme.eval.sim.runner import run_episode
    from catchme.mpc import MpcSettings

    p = P[protocol]
    thesis = p.policies[0] if p.policies else "full"
    variant = {"avoid": "avoid", "focus": "focus"}.get(thesis, "full")
    sc = _first_cell_scenario(protocol, thesis, duration)
    s = MpcSettings()
    errors = []
    for seed in seeds:
        other = Float32Yaw(python_mpc(s, variant)) if control else step.CMpcStepPolicy(s, variant)
        sh = Shadow(python_mpc(s, variant), other)
        run_episode(sc, sh, seed, log_frames=False, stop_on_crash=False)
        errors += sh.errors
    return np.array(errors)


# --- figures ---------------------------------------------------------------------------------

def _sequences(sets, n, limit):
    seqs = {}
    if "random" in sets:
        seqs["random"] = random_steps(n=n)
    if "recorded" in sets:
        seqs["recorded"] = recorded_steps(limit=limit) if have_recordings() else []
    return seqs


def heuristic_figures(sets=SETS, n: int = 3000, limit: int | None = None, protocols=PROTOCOLS,
                      seeds=range(5), duration: float = 60.0, settings: HeuristicSettings = AS_FLOWN):
    """The heuristic back-end's equivalence figures, line by line.

    Parameters
    ----------
    sets : iterable of str
        Which of ``random``, ``recorded`` (empty without the recordings) and
        ``sim`` (shadow flights) to replay, in that order.
    n : int
        Random steps (``random_steps``).
    limit : int or None
        Recorded sequences (``recorded_steps``); None: all.
    protocols, seeds, duration
        The shadow flights (``heuristic_shadow_errors``).
    settings : HeuristicSettings
        The reading both sides fly.

    Yields
    ------
    str
        Per set and variant (random, recorded) or protocol (sim): steps, the
        fraction within ``TOL``, the steps beyond, the largest error; for the
        replays also the FOCUS share and the steps whose states differ.
    """
    for name, seqs in _sequences(sets, n, limit).items():
        for v in ("full", "search", "focus", "avoid"):
            if not seqs:
                continue
            err, states = heuristic_replay(seqs, v, settings)
            e = err.max(axis=1)
            yield (f"{name:8s} {v:6s} steps {len(e):6d}  within 1e-3 {(e <= TOL).mean():.5f}  "
                   f"beyond {(e > TOL).sum()}  max {e.max():.2e}  "
                   f"FOCUS {np.mean([p == 'focus' for p, _ in states]):.2f}  "
                   f"state differs {sum(p != c for p, c in states)}")
    if "sim" in sets:
        for proto in protocols:
            e = heuristic_shadow_errors(proto, seeds, duration, settings)
            yield (f"{proto:14s} steps {len(e):6d}  within 1e-3 {(e <= TOL).mean():.5f}  beyond {(e > TOL).sum()}  "
                   f"max {e.max():.2e}")


def mpc_figures(sets=SETS, n: int = 3000, limit: int | None = None, protocols=PROTOCOLS,
                seeds=range(2), duration: float = 40.0):
    """The MPC back-end's equivalence figures, line by line.

    C solver (random, recorded, then the shadow flights with their float32-yaw
    control), then the random and recorded replays against OSQP (``full``).

    Parameters
    ----------
    sets : iterable of str
        Which of ``random``, ``recorded`` (empty without the recordings) and
        ``sim`` to run.
    n : int
        Random steps (``random_steps``).
    limit : int or None
        Recorded sequences (``recorded_steps``); None: all.
    protocols, seeds, duration
        The shadow flights (``mpc_shadow_errors``).

    Yields
    ------
    str
        As ``heuristic_figures``, with the parameter-vector error and the
        fallbacks (Python/C) of the replays.
    """
    seqs = _sequences(sets, n, limit)
    for solver, variants in (("c", ("full", "avoid", "focus")),) + ((("osqp", ("full",)),) if seqs else ()):
        for name, ss in seqs.items():
            for v in variants if ss else ():
                rows = mpc_replay(ss, v, solver)
                e = np.array([r[0] for r in rows])
                pe = np.array([r[1] for r in rows])
                yield (f"{solver:4s} {name:8s} {v:6s} steps {len(e):6d}  within 1e-3 {(e <= TOL).mean():.5f}  "
                       f"beyond {(e > TOL).sum()}  max {e.max():.2e}  params max {pe.max():.2e}  "
                       f"FOCUS {np.mean([r[2] == 'focus' for r in rows]):.2f}  "
                       f"state differs {sum(r[2] != r[3] for r in rows)}  "
                       f"fallbacks {sum(r[4] for r in rows)}/{sum(r[5] for r in rows)}")
        if solver == "c" and "sim" in sets:
            for proto in protocols:
                for control in (False, True):
                    e = mpc_shadow_errors(proto, seeds, duration, control)
                    yield (f"sim  {proto:14s} {'py-f32yaw' if control else 'c':9s} steps {len(e):6d}  "
                           f"within 1e-3 {(e <= TOL).mean():.5f}  beyond {(e > TOL).sum()}  max {e.max():.2e}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m catchme.eval.studies.step_equivalence",
        description="The C step against the Python policy, step by step (docs/codegen.md figures).")
    ap.add_argument("--mpc", action="store_true", help="the MPC back-end (default: the heuristic)")
    ap.add_argument("--reading", choices=READINGS, default="as_flown",
                    help="the heuristic's reading on both sides (default as_flown; as_python_controller is the "
                         "focus protocol's, as_python_controller_f32 its rules in the C's float32)")
    ap.add_argument("--sets", nargs="+", choices=SETS, default=list(SETS),
                    help="which sequences (default: all; recorded is empty without the recordings)")
    ap.add_argument("--sim", action="store_true", help="the simulated sequences only (--sets sim)")
    ap.add_argument("--n", type=int, default=3000, help="random steps (default 3000)")
    ap.add_argument("--limit", type=int, default=None, metavar="K",
                    help="the first K recorded sequences (default: all)")
    ap.add_argument("--protocols", nargs="+", choices=PROTOCOLS, default=list(PROTOCOLS), metavar="P",
                    help="shadow-flight protocols (default: all eight: %(choices)s)")
    ap.add_argument("--seeds", type=int, default=None,
                    help="shadow flights per protocol (default 5, MPC 2)")
    ap.add_argument("--duration", type=float, default=None,
                    help="seconds per shadow flight at most (default 60, MPC 40)")
    a = ap.parse_args(argv)
    sets = [s for s in SETS if s in (["sim"] if a.sim else a.sets)]
    if "recorded" in sets and not have_recordings():
        print("recordings not found (set CATCHME_DATA or provide ../shared/data/matrix-tof-flights): "
              "no recorded lines", file=sys.stderr)
    seeds = range((2 if a.mpc else 5) if a.seeds is None else a.seeds)
    duration = (40.0 if a.mpc else 60.0) if a.duration is None else a.duration
    if a.mpc:
        lines = mpc_figures(sets, a.n, a.limit, a.protocols, seeds, duration)
    else:
        lines = heuristic_figures(sets, a.n, a.limit, a.protocols, seeds, duration, READINGS[a.reading])
    for line in lines:
        print(line, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
