"""Golden regression of the heuristic's presets: ``as_written``, ``as_flown``
and ``as_python_controller`` in every variant, step by step, on fixed frames.

Recorded before ``HeuristicSettings`` was grouped by stage (issue 20), so the
grouping is proven not to change a preset: every decision (state, command,
segments, maximum PoC, moving sensor) must be identical, floats bit for bit,
and every preset's values field by field.

Frames: the synthetic scenes (catchme.eval.studies.scenes, closed loop), random
frame sets from a fixed seed with NaN zones and bad yaws and times, and
stretches of the real recordings (skipped without them, as the recordings
tests are).

Regenerate (only after an intended change of a preset, and say so in the commit):

    python tests/test_policy_presets_golden.py --regenerate
"""
from __future__ import annotations

import enum
import json
import math
import sys
from dataclasses import fields, is_dataclass
from pathlib import Path

import numpy as np
import pytest

from catchme.eval.studies.scenes import approach_scene, focus_scene
from catchme.policy.heuristic import HeuristicPolicy
from catchme.policy.settings import HeuristicSettings
from catchme.policy.types import State, Variant
from catchme.policy.frames import FRAME_PERIOD

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tests import thesis_c as T  # noqa: E402

GOLDEN = Path(__file__).parent / "golden" / "heuristic_presets.npz"
PRESETS_JSON = Path(__file__).parent / "golden" / "heuristic_presets.json"
PRESETS = ("as_written", "as_flown", "as_python_controller")
#: Per step: state (0 SEARCH, 1 FOCUS), vx, vy, yaw rate, flown segment,
#: minimum segment (-1: no decision), maximum PoC (NaN: none), moving sensor (-1: none).
COLUMNS = ("state", "vx", "vy", "yaw_rate", "segment", "min_segment", "max_poc", "moving_sensor")


class _Recorder:
    """A policy that logs every step's decision; the scenes see the policy."""

    def __init__(self, policy):
        self.policy, self.rows = policy, []

    def __getattr__(self, name):
        return getattr(self.policy, name)

    def step(self, frames, yaw, t):
        cmd = self.policy.step(frames, yaw, t)
        d = self.policy.diagnostics()
        ms = d["moving_sensor"]
        self.rows.append((float(self.policy.state is State.FOCUS), cmd.vx, cmd.vy, cmd.yaw_rate,
                          -1 if d["segment"] is None else d["segment"],
                          -1 if d["min_segment"] is None else d["min_segment"],
                          math.nan if d["max_poc"] is None else d["max_poc"], -1 if ms is None else ms))
        return cmd


def _random_steps(seed=20, n=600):
    """Random frame sets (tests/thesis_c.py's detector sequences) with about 8 %
    of zones NaN, now and then an all-invalid set, a NaN yaw or a repeated time."""
    rng = np.random.default_rng(seed)
    steps, t, yaw = [], 3.0, 0.0
    for seq in T.random_sequences(rng, n):
        for f in seq.astype(float):
            f = np.where(rng.random(f.shape) < 0.08, np.nan, f)
            if rng.random() < 0.02:
                f = np.full_like(f, np.nan)
            yaw = math.remainder(yaw + rng.normal(0.0, 0.05), 2 * math.pi)
            t += FRAME_PERIOD if rng.random() > 0.03 else 0.0
            steps.append((f, math.nan if rng.random() < 0.02 else yaw, t))
    return steps


def _recorded_steps(per_run=300):
    """The first ``per_run`` frames of the first run of each group: the front
    sensor plays the run, the back sensor the same 40 frames late."""
    from catchme.eval.data import recordings as R
    root = R.data_root()
    if root is None:
        return None
    firsts = {}
    for name in R.list_runs(root):
        firsts.setdefault(name[0], name)
    steps = []
    for name in firsts.values():
        rec = R.load_run(name)
        yaw = rec.yaw_at(rec.t)
        for k in range(min(len(rec.t), per_run)):
            f = np.full((4, 8, 8), np.nan)
            f[0] = rec.frames[k]
            f[2] = rec.frames[max(k - 40, 0)]
            steps.append((f, float(yaw[k]), float(rec.t[k])))
    return steps


def _play(policy, steps):
    for f, yaw, t in steps:
        policy.step(f, yaw, t)


#: name -> run(policy); a run returns False when its frames are absent.
SCENES = {
    "approach": lambda p: approach_scene(p, speed=2.0, duration=5.0),
    "approach_side": lambda p: approach_scene(p, speed=1.5, duration=4.0, start=(1.0, 6.0)),
    # slow enough for as_flown's range queue and size gate to see a mover
    "approach_slow": lambda p: approach_scene(p, speed=0.8, duration=6.0, start=(6.0, 4.5)),
    "circle_1m": lambda p: focus_scene(p, 1.0, duration=6.0),
    "circle_2m_translate": lambda p: focus_scene(p, 2.0, duration=6.0, translate=True),
    "random": lambda p: _play(p, _random_steps()),
    "recorded": lambda p: False if (s := _recorded_steps()) is None else _play(p, s),
}


def decisions(preset: str, variant: Variant, scene: str):
    """The (n, 8) decision rows of a preset in a variant on a scene, or None."""
    rec = _Recorder(HeuristicPolicy(getattr(HeuristicSettings, preset)(), variant))
    if SCENES[scene](rec) is False:
        return None
    return np.array(rec.rows, dtype=float)


def _plain(v):
    if isinstance(v, enum.Enum):
        return f"{type(v).__name__}.{v.name}"
    if isinstance(v, (tuple, list)):
        return [_plain(x) for x in v]
    return v


def flat_values(settings) -> dict:
    """Every field of ``settings``, as flat ``name -> value`` (JSON-safe)."""
    out = {}
    for f in fields(settings):
        v = getattr(settings, f.name)
        if is_dataclass(v):
            out.update({f"{f.name}.{k}": x for k, x in flat_values(v).items()})
        else:
            out[f.name] = _plain(v)
    return out


def _key(preset, variant, scene):
    return f"{preset}/{variant.value}/{scene}"


def _all():
    out = {}
    for preset in PRESETS:
        for variant in Variant:
            for scene in SCENES:
                d = decisions(preset, variant, scene)
                if d is not None:
                    out[_key(preset, variant, scene)] = d
    return out


needs_golden = pytest.mark.skipif(not GOLDEN.exists(), reason="golden file missing: run with --regenerate")


@needs_golden
@pytest.mark.parametrize("preset", PRESETS)
def test_preset_values_match_golden(preset):
    gold = json.loads(PRESETS_JSON.read_text())[preset]
    now = flat_values(getattr(HeuristicSettings, preset)())
    assert now == gold


@needs_golden
@pytest.mark.parametrize("scene", list(SCENES))
@pytest.mark.parametrize("preset", PRESETS)
def test_preset_decisions_match_golden(preset, scene):
    gold = np.load(GOLDEN)
    keys = [_key(preset, v, scene) for v in Variant]
    if scene == "recorded" and _recorded_steps(per_run=0) is None:
        pytest.skip("recordings not found (set CATCHME_DATA)")
    for variant, key in zip(Variant, keys):
        assert key in gold.files, key
        now = decisions(preset, variant, scene)
        assert now.shape == gold[key].shape, key
        for j, col in enumerate(COLUMNS):
            np.testing.assert_array_equal(now[:, j], gold[key][:, j], err_msg=f"{key} {col}", strict=True)


if __name__ == "__main__" and "--regenerate" in sys.argv:
    GOLDEN.parent.mkdir(exist_ok=True)
    arrays = _all()
    np.savez_compressed(GOLDEN, **arrays)
    PRESETS_JSON.write_text(json.dumps(
        {p: flat_values(getattr(HeuristicSettings, p)()) for p in PRESETS}, indent=1, sort_keys=True) + "\n")
    print(f"wrote {GOLDEN} ({sum(len(a) for a in arrays.values())} decisions in {len(arrays)} runs) "
          f"and {PRESETS_JSON}")
