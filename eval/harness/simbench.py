"""Simulator speed of this tree against another git revision, in one run.

``catchme bench sim --against REV`` calls :func:`compare`: REV is exported
clean (``git archive``: the committed files only, nothing of the working
tree) into a temporary folder, removed afterwards; one worker process per
side (this tree, REV) imports its own ``catchme`` and flies the same episodes
in turn, this tree's seed 0, REV's seed 0, this tree's seed 1, ... (ABAB), so
that a change of the machine's load hits both sides alike. Each side's figure
is simulated seconds per CPU second of its worker (``time.process_time``
around ``run_episode`` alone); the comparison is the median of the per-seed
ratios (this tree over REV: above 1, this tree is faster), with its
interquartile range and a bootstrap interval of the median.

Each run also reports a digest of its trajectory (poses and commands), so the
comparison says whether both sides flew the very same episodes.

The worker is a short script (:data:`WORKER`) that only uses what every
revision with a simulator has (``catchme.eval.sim.load``, ``run_episode``,
``catchme.eval.cli.sim.make_policy``), run with ``PYTHONPATH`` set to its
side's folder; it checks that ``catchme`` came from there.
"""
from __future__ import annotations

import io
import json
import os
import shutil
import subprocess
import sys
import tarfile
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable

import numpy as np

from catchme.eval.errors import UserError

#: The package folder of this tree (its parent goes on ``PYTHONPATH``).
HERE = Path(__file__).resolve().parents[2]


class RevisionError(UserError):
    """A revision that cannot be compared against (unknown, no simulator, its worker failed)."""


# ------------------------------------------------------------ the revision


def _git(args: list[str], cwd: Path, **kw) -> subprocess.CompletedProcess:
    try:
        return subprocess.run(["git", *args], cwd=cwd, capture_output=True, timeout=120, **kw)
    except FileNotFoundError:
        raise RevisionError("--against needs git, which is not on PATH") from None
    except subprocess.TimeoutExpired:
        raise RevisionError(f"git {args[0]} took over 120 s in {cwd}") from None


def resolve_revision(rev: str, repo: Path = HERE) -> str:
    """The full commit hash ``rev`` names in ``repo``'s git repository.

    Raises
    ------
    RevisionError
        One line: ``repo`` is not in a git repository, or ``rev`` names no commit there.
    """
    if not rev or rev.startswith("-") or any(c.isspace() for c in rev):
        raise RevisionError(f"--against {rev!r}: not a git revision")
    r = _git(["rev-parse", "--is-inside-work-tree"], repo, text=True)
    if r.returncode != 0:
        raise RevisionError(f"--against {rev}: {repo} is not in a git repository (a clean checkout has one)")
    r = _git(["rev-parse", "--verify", "--quiet", f"{rev}^{{commit}}"], repo, text=True)
    if r.returncode != 0 or not r.stdout.strip():
        raise RevisionError(f"--against {rev}: no such commit in {repo} (try a hash, a branch or HEAD~1)")
    return r.stdout.strip()


@contextmanager
def checkout(rev: str, repo: Path = HERE):
    """REV's committed files in a temporary folder, removed on exit.

    Yields the folder to put on ``PYTHONPATH`` (the package is its
    ``catchme/``). ``git archive`` writes nothing into the repository (no
    worktree entry, no ref), so a killed run leaves at most a temporary folder.
    """
    sha = resolve_revision(rev, repo)
    top = Path(_git(["rev-parse", "--show-toplevel"], repo, text=True).stdout.strip())
    sub = repo.resolve().relative_to(top.resolve()).as_posix() if repo.resolve() != top.resolve() else ""
    r = _git(["archive", "--format=tar", sha, *([sub] if sub else [])], top)
    if r.returncode != 0:
        raise RevisionError(f"--against {rev}: git archive failed: "
                            f"{r.stderr.decode(errors='replace').strip().splitlines()[-1:]}")
    tmp = Path(tempfile.mkdtemp(prefix=f"catchme-against-{sha[:7]}-"))
    try:
        pkg = tmp / "catchme"
        with tarfile.open(fileobj=io.BytesIO(r.stdout)) as tar:
            try:
                tar.extractall(pkg, filter="data")
            except TypeError:  # a Python before extraction filters (3.11.4, 3.10.12)
                tar.extractall(pkg)
        if sub:  # the package sat in a folder of the repository
            inner = pkg / sub
            moved = tmp / "inner"
            inner.rename(moved)
            shutil.rmtree(pkg)
            moved.rename(pkg)
        if not (pkg / "__init__.py").is_file() or not (pkg / "eval" / "sim").is_dir():
            raise RevisionError(f"--against {rev}: {sha[:7]} has no simulator (eval/sim) to benchmark")
        yield tmp, sha
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


# ------------------------------------------------------------- the workers

#: The worker each side runs (``python -c WORKER JSON``): reads seeds on
#: stdin, one a line, and answers each with a JSON line.
WORKER = r'''
import hashlib, json, sys, time
from dataclasses import replace
opt = json.loads(sys.argv[1])
import catchme
from pathlib import Path
if not Path(catchme.__file__).resolve().is_relative_to(Path(opt["root"]).resolve()):
    sys.exit(f"imported catchme from {catchme.__file__}, not from {opt['root']}")
from catchme.eval.sim import load, run_episode
from catchme.eval.cli.sim import make_policy
sc = load(opt["scenario"])
if opt["subrays"]:
    sc = replace(sc, sensor=replace(sc.sensor, subrays=opt["subrays"]))
if opt["duration"] is not None:
    sc = replace(sc, duration=opt["duration"])
variant = opt["variant"] or sc.variant
def build():
    if opt["policy"] == "thesis-c":  # the C step, also where make_policy does not name it
        from catchme.codegen.step import CStepPolicy
        from catchme.policy import HeuristicSettings
        try:  # as the harness flies it; a revision before as_sent flies the step's own rad/s
            return CStepPolicy(getattr(HeuristicSettings, opt["preset"])(), variant, as_sent=True)
        except TypeError as e:
            if "as_sent" not in str(e):
                raise
            return CStepPolicy(getattr(HeuristicSettings, opt["preset"])(), variant)
    if opt["policy"] == "mpc-c-step":
        from catchme import mpc
        from catchme.codegen.step import CMpcStepPolicy
        return CMpcStepPolicy(mpc.MpcSettings(), "avoid" if variant == "avoid" else "full")
    try:
        return make_policy(opt["policy"], variant, opt["preset"])
    except TypeError:  # a revision before presets
        return make_policy(opt["policy"], variant)
run_episode(replace(sc, duration=min(1.0, sc.duration)), build(), 0, stop_on_crash=False)  # warm-up
print(json.dumps({"ready": True, "catchme": catchme.__file__}), flush=True)
for line in sys.stdin:
    seed = int(line)
    pol = build()
    t0, c0 = time.perf_counter(), time.process_time()
    tr = run_episode(sc, pol, seed, stop_on_crash=False)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    h = hashlib.sha256()
    for a in (tr.pose, tr.commands):
        h.update(a.tobytes())
    print(json.dumps({"seed": seed, "wall_s": wall, "cpu_s": cpu, "duration_s": sc.duration,
                      "frames": len(tr.frame_t), "outcome": tr.outcome, "digest": h.hexdigest()[:16],
                      "sensor_cast": getattr(tr, "sensor_cast", "numpy"),
                      "flight_loop": getattr(tr, "flight_loop", "python"),
                      "people_loop": getattr(tr, "people_loop", "python")}),
          flush=True)
'''


@dataclass(frozen=True)
class SimOptions:
    """What both sides fly: ``catchme bench sim``'s options.

    ``policy`` and ``preset`` are ``catchme sim``'s (``heuristic``, ``hover``,
    ``mpc``, ``thesis-c``, ``mpc-c-step``; ``as_flown``, ``as_written``);
    ``variant`` None is the scenario's. The worker builds ``thesis-c`` and
    ``mpc-c-step`` (``codegen.step.CStepPolicy``, ``CMpcStepPolicy``) itself,
    so a revision whose ``make_policy`` lacks the names flies them too.
    """

    scenario: str = "open-space"
    policy: str = "heuristic"
    preset: str = "as_flown"
    variant: str | None = None
    duration: float | None = None
    subrays: int | None = None


#: ``catchme bench policy --against``'s worker: one ``HeuristicPolicy`` pass
#: over the frames of ``opt["scene"]`` (an .npz both sides read) per line; its
#: digest covers every step's command, state, perception (arrays bit for bit,
#: the tracked object) and decision.
POLICY_WORKER = r'''
import hashlib, json, sys, time
opt = json.loads(sys.argv[1])
import catchme
from pathlib import Path
if not Path(catchme.__file__).resolve().is_relative_to(Path(opt["root"]).resolve()):
    sys.exit(f"imported catchme from {catchme.__file__}, not from {opt['root']}")
import numpy as np
from catchme.policy import FRAME_PERIOD, HeuristicPolicy, HeuristicSettings
scene = np.load(opt["scene"])
frames, yaws = list(scene["frames"]), scene["yaws"].tolist()
settings = getattr(HeuristicSettings, opt["preset"])()
def one_pass(n):
    pol, per, h = HeuristicPolicy(settings, variant=opt["variant"]), [], hashlib.sha256()
    for k in range(n):
        t0 = time.perf_counter()
        cmd = pol.step(frames[k], yaws[k], k * FRAME_PERIOD)
        per.append(time.perf_counter() - t0)
        h.update(np.array([cmd.vx, cmd.vy, cmd.yaw_rate]).tobytes())
        h.update(pol.state.value.encode())
        for part in (pol.perception, pol.perception.tracked, pol.decision):
            h.update(b"|")
            for name, v in (vars(part) if part is not None else {}).items():
                h.update(name.encode() + (np.asarray(v).tobytes() if isinstance(v, np.ndarray) else repr(v).encode()))
    return per, h.hexdigest()[:16]
one_pass(min(50, len(frames)))  # warm-up
print(json.dumps({"ready": True, "catchme": catchme.__file__}), flush=True)
for line in sys.stdin:
    per, digest = one_pass(len(frames))
    us = np.array(per) * 1e6
    print(json.dumps({"pass": int(line), "steps": len(per), "median_us": float(np.median(us)),
                      "p99_us": float(np.percentile(us, 99)), "digest": digest}), flush=True)
'''


class Worker:
    """One side's worker process: ``run(seed) -> dict``.

    ``opts`` (a dataclass or a dict) goes to ``script`` (default :data:`WORKER`)
    as JSON, with ``root`` added."""

    def __init__(self, label: str, root: Path, opts, script: str = WORKER):
        self.label, self.root = label, Path(root)
        keep = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep)
                if p and Path(p).resolve() != HERE.parent]  # never this tree's package on the other side
        env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(self.root), *keep]),
               "PYTHONDONTWRITEBYTECODE": "1", "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
        opt = {**(opts if isinstance(opts, dict) else vars(opts)), "root": str(self.root)}
        self.proc = subprocess.Popen([sys.executable, "-c", script, json.dumps(opt)], cwd=self.root,
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     text=True, env=env)
        hello = self._read()
        self.catchme = hello.get("catchme")

    def _read(self) -> dict:
        line = self.proc.stdout.readline()
        if not line:
            self.proc.wait(timeout=30)
            err = [x for x in self.proc.stderr.read().strip().splitlines() if x.strip()]
            raise RevisionError(f"{self.label}: the benchmark worker failed: "
                                f"{err[-1].strip() if err else f'exit status {self.proc.returncode}'}")
        return json.loads(line)

    def run(self, seed: int) -> dict:
        self.proc.stdin.write(f"{seed}\n")
        self.proc.stdin.flush()
        return self._read()

    def close(self) -> None:
        if self.proc.poll() is None:
            try:
                self.proc.stdin.close()
                self.proc.wait(timeout=10)
            except (OSError, subprocess.TimeoutExpired):
                self.proc.kill()
                self.proc.wait()
        for f in (self.proc.stdout, self.proc.stderr):
            f.close()


# --------------------------------------------------------------- pairing


def alternate(run_a: Callable[[int], dict], run_b: Callable[[int], dict], seeds: Iterable[int],
              on_pair: Callable[[int, dict, dict], None] | None = None) -> list[tuple[dict, dict]]:
    """Run ``a(seed)``, then ``b(seed)``, for each seed in turn (ABAB...):
    the list of ``(a's result, b's result)`` pairs, in seed order."""
    pairs = []
    for seed in seeds:
        a = run_a(seed)
        b = run_b(seed)
        pairs.append((a, b))
        if on_pair is not None:
            on_pair(seed, a, b)
    return pairs


def per_cpu(r: dict) -> float:
    """A run's simulated seconds per CPU second."""
    return r["duration_s"] / r["cpu_s"]


def ratio_summary(ratios, boot: int = 2000, seed: int = 0, level: float = 0.95) -> dict:
    """Median of paired ratios with its spread.

    Parameters
    ----------
    ratios : array_like of float
        One ratio per pair (this tree over REV).
    boot : int
        Bootstrap resamples for the interval of the median (fixed ``seed``:
        the same ratios give the same interval).
    level : float
        Coverage of the percentile interval.

    Returns
    -------
    dict
        ``pairs``, ``ratio_median``, ``ratio_q25``, ``ratio_q75`` (the
        interquartile range of the ratios), ``ratio_ci_low``, ``ratio_ci_high``
        (bootstrap percentile interval of the median; equal to the median for
        one pair), ``ratio_min``, ``ratio_max``.
    """
    r = np.asarray(list(ratios), dtype=float)
    if r.size == 0 or not np.all(np.isfinite(r)) or np.any(r <= 0):
        raise ValueError(f"ratios must be finite and positive, at least one, got {r.tolist()}")
    med = float(np.median(r))
    if r.size > 1:
        rng = np.random.default_rng(seed)
        meds = np.median(r[rng.integers(0, r.size, size=(boot, r.size))], axis=1)
        lo, hi = np.percentile(meds, [50 * (1 - level), 50 * (1 + level)])
    else:
        lo = hi = med
    q25, q75 = np.percentile(r, [25, 75])
    return {"pairs": int(r.size), "ratio_median": med, "ratio_q25": float(q25), "ratio_q75": float(q75),
            "ratio_ci_low": float(lo), "ratio_ci_high": float(hi),
            "ratio_min": float(r.min()), "ratio_max": float(r.max())}


def summarise(pairs: list[tuple[dict, dict]]) -> dict:
    """Each side's median simulated seconds per CPU second, the paired ratio
    statistics (:func:`ratio_summary`), the deck's cast each side ran
    (``sensor_cast``, ``against_sensor_cast``: ``native`` or ``numpy``), the
    flight loop (``flight_loop``, ``against_flight_loop``: ``native`` or
    ``python``), the people's steps (``people_loop``, ``against_people_loop``)
    and how many pairs flew identically."""
    a = [per_cpu(x) for x, _ in pairs]
    b = [per_cpu(y) for _, y in pairs]
    out = {"realtime_per_cpu_median": float(np.median(a)), "against_realtime_per_cpu_median": float(np.median(b)),
           "realtime_median": float(np.median([x["duration_s"] / x["wall_s"] for x, _ in pairs])),
           "against_realtime_median": float(np.median([y["duration_s"] / y["wall_s"] for _, y in pairs]))}
    out.update(ratio_summary([p / q for p, q in zip(a, b)]))
    for key, side in (("sensor_cast", 0), ("against_sensor_cast", 1)):  # the deck's cast each side ran
        out[key] = ",".join(sorted({p[side].get("sensor_cast", "numpy") for p in pairs}))
    for key, side in (("flight_loop", 0), ("against_flight_loop", 1)):  # and the flight loop
        out[key] = ",".join(sorted({p[side].get("flight_loop", "python") for p in pairs}))
    for key, side in (("people_loop", 0), ("against_people_loop", 1)):  # and the people's steps
        out[key] = ",".join(sorted({p[side].get("people_loop", "python") for p in pairs}))
    out["identical_runs"] = sum(x.get("digest") == y.get("digest") and x.get("outcome") == y.get("outcome")
                                for x, y in pairs)
    return out


def compare(rev: str, runs: int = 5, opts: SimOptions = SimOptions(), repo: Path = HERE,
            progress: Callable[[str], None] | None = print) -> dict:
    """This tree against ``rev`` on seeds ``0..runs-1``, alternating.

    Parameters
    ----------
    rev : str
        A git revision of ``repo`` (hash, branch, tag, ``HEAD~1``).
    runs : int
        Pairs (seeds).
    opts : SimOptions
        What both sides fly.
    progress : callable, optional
        Gets one line per pair.

    Returns
    -------
    dict
        :func:`summarise`'s figures, plus ``against`` (REV's full hash),
        ``this_catchme`` and ``against_catchme`` (the package each worker
        imported; the second is gone by now) and ``per_pair`` (both sides' runs).

    Raises
    ------
    RevisionError
        Bad REV, or a side's worker failed (one line, its last error line).
    """
    if runs < 1:
        raise ValueError(f"runs must be >= 1, got {runs}")
    with checkout(rev, repo) as (root, sha):
        a = b = None
        try:
            a = Worker("this tree", HERE.parent, opts)
            b = Worker(f"--against {rev} ({sha[:7]})", root, opts)

            def show(seed, x, y):
                if progress is not None:
                    same = "same run" if x["digest"] == y["digest"] else "runs differ"
                    progress(f"seed {seed}: this tree {per_cpu(x):.0f}x, {sha[:7]} {per_cpu(y):.0f}x "
                             f"per CPU second, ratio {per_cpu(x) / per_cpu(y):.3f} ({same}; "
                             f"{x['frames']} frames, first outcome {x['outcome']})")

            pairs = alternate(a.run, b.run, range(runs), show)
            where = {"this_catchme": a.catchme, "against_catchme": b.catchme}
        finally:
            for w in (a, b):
                if w is not None:
                    w.close()
    return {"against": sha, **summarise(pairs), **where,
            "per_pair": [{"seed": x["seed"], "this": x, "against": y} for x, y in pairs]}


def compare_policy(rev: str, frames, yaws, passes: int = 5, variant: str = "full", preset: str = "as_flown",
                   repo: Path = HERE, progress: Callable[[str], None] | None = print) -> dict:
    """``HeuristicPolicy.step`` of this tree against ``rev``'s on the same frames, alternating passes.

    Parameters
    ----------
    rev : str
        A git revision of ``repo``.
    frames, yaws : sequences
        The scene, (n, 4, 8, 8) and (n,) (``catchme bench policy``'s); both
        sides read the very same arrays.
    passes : int
        Pairs of passes (a pass: a fresh policy over every frame).

    Returns
    -------
    dict
        ``median_us`` and ``against_median_us`` (median over passes of each
        pass's median per step), :func:`ratio_summary` of REV's over this
        tree's per pass (above 1: this tree is faster), ``identical_passes``
        (the same commands, states, perceptions and decisions on both sides:
        the worker's digest), ``against`` and ``per_pair``.
    """
    if passes < 1:
        raise ValueError(f"passes must be >= 1, got {passes}")
    with checkout(rev, repo) as (root, sha):
        scene = root / "scene.npz"
        np.savez(scene, frames=np.asarray(frames, dtype=float), yaws=np.asarray(yaws, dtype=float))
        opts = {"scene": str(scene), "variant": variant, "preset": preset}
        a = b = None
        try:
            a = Worker("this tree", HERE.parent, opts, POLICY_WORKER)
            b = Worker(f"--against {rev} ({sha[:7]})", root, opts, POLICY_WORKER)

            def show(k, x, y):
                if progress is not None:
                    progress(f"pass {k}: this tree {x['median_us']:.1f} us, {sha[:7]} {y['median_us']:.1f} us "
                             f"per step (median), ratio {y['median_us'] / x['median_us']:.3f} "
                             f"({'same outputs' if x['digest'] == y['digest'] else 'outputs differ'})")

            pairs = alternate(a.run, b.run, range(passes), show)
        finally:
            for w in (a, b):
                if w is not None:
                    w.close()
    out = {"against": sha, "median_us": float(np.median([x["median_us"] for x, _ in pairs])),
           "against_median_us": float(np.median([y["median_us"] for _, y in pairs])),
           **ratio_summary([y["median_us"] / x["median_us"] for x, y in pairs]),
           "identical_passes": sum(x["digest"] == y["digest"] for x, y in pairs)}
    out["per_pair"] = [{"pass": k, "this": x, "against": y} for k, (x, y) in enumerate(pairs)]
    return out
