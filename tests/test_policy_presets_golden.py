"""The heuristic's presets against their golden decisions and values
(:mod:`catchme.eval.studies.presets_golden`, recorded before
``HeuristicSettings`` was grouped by stage): every decision (state, command,
segments, maximum PoC, moving sensor) identical, floats bit for bit, and every
preset's values field by field (the values file keeps the flat names they had
then; ``RECORDED_AS`` maps them). The recorded frames skip without the
recordings, as the recordings tests do."""
from __future__ import annotations

import json

import numpy as np
import pytest

from catchme.eval.studies.presets_golden import (COLUMNS, GOLDEN, PRESETS, PRESETS_JSON, RECORDED_AS, SCENES,
                                                 decisions, flat_values, key, recorded_steps)
from catchme.policy.settings import HeuristicSettings
from catchme.policy.types import Variant

needs_golden = pytest.mark.skipif(not GOLDEN.exists(), reason="golden file missing (recorded once, before the grouping)")


@needs_golden
@pytest.mark.parametrize("preset", PRESETS)
def test_preset_values_match_golden(preset):
    gold = json.loads(PRESETS_JSON.read_text())[preset]
    now = flat_values(getattr(HeuristicSettings, preset)())
    assert sorted(RECORDED_AS.values()) == sorted(now)  # every field mapped, none added
    assert sorted(RECORDED_AS) == sorted(gold)
    for old, path in RECORDED_AS.items():
        assert now[path] == gold[old], (old, path)
        assert type(now[path]) is type(gold[old]), (old, path)  # 1 is not 1.0


@pytest.mark.slow
@needs_golden
@pytest.mark.parametrize("scene", list(SCENES))
@pytest.mark.parametrize("preset", PRESETS)
def test_preset_decisions_match_golden(preset, scene):
    gold = np.load(GOLDEN)
    keys = [key(preset, v, scene) for v in Variant]
    if scene == "recorded" and recorded_steps(per_run=0) is None:
        pytest.skip("recordings not found (set CATCHME_DATA)")
    for variant, k in zip(Variant, keys):
        assert k in gold.files, k
        now = decisions(preset, variant, scene)
        assert now.shape == gold[k].shape, k
        for j, col in enumerate(COLUMNS):
            np.testing.assert_array_equal(now[:, j], gold[k][:, j], err_msg=f"{k} {col}", strict=True)
