"""``MpcSettings``: the parts, their validation, ``replace`` and ``to_dict``."""
import math

import pytest

from catchme.mpc.settings import CostSettings, EscapeSettings, MpcSettings, ModelSettings


@pytest.mark.parametrize("kwargs, match", [
    ({"cost": {"w_v": math.nan}}, r"^MpcSettings\.cost\.w_v: must be finite"),
    ({"cost": {"w_poc": -1.0}}, r"^MpcSettings\.cost\.w_poc: must be >= 0"),
    ({"cost": {"w_x": 1.0}}, r"^MpcSettings\.cost: no field 'w_x'"),
    ({"model": {"horizon": 1}}, r"^MpcSettings\.model\.horizon"),
    ({"model": {"budget_steps": (0, 10)}}, r"^MpcSettings\.model\.budget_steps: steps in 0\.\.N-1"),
    ({"model": {"obstacle_steps": (0,)}}, r"^MpcSettings\.model\.obstacle_steps: steps in 1\.\.N"),
    ({"model": {"n_directions": 5}}, r"^MpcSettings\.model\.n_directions"),
    ({"model": {"max_speed": 0.0}}, r"^MpcSettings\.model\.max_speed: must be positive"),
    ({"constraints": {"margin": -0.1}}, r"^MpcSettings\.constraints\.margin"),
    ({"yaw": {"bearing_alpha": 1.5}}, r"^MpcSettings\.yaw\.bearing_alpha: in \[0, 1\]"),
    ({"yaw": {"omega_max": "fast"}}, r"^MpcSettings\.yaw\.omega_max: must be float"),
    ({"escape": {"threshold": 1.0}}, r"^MpcSettings\.escape\.threshold: in \[0, 1\)"),
    ({"escape": {"width": 0}}, r"^MpcSettings\.escape\.width"),
    ({"escape": {"closing_filter": 0.0}}, r"^MpcSettings\.escape\.closing_filter"),
    ({"escape": {"ttc_head_on": 1}}, r"^MpcSettings\.escape\.ttc_head_on: must be bool"),
    ({"solver": {"osqp_max_iter": 0}}, r"^MpcSettings\.solver\.osqp_max_iter"),
    ({"perception_rows": (8,)}, r"^MpcSettings\.perception_rows"),
])
def test_invalid_settings_name_the_field(kwargs, match):
    with pytest.raises(ValueError, match=match):
        MpcSettings(**kwargs)


def test_a_part_of_the_wrong_type_is_refused():
    with pytest.raises(TypeError, match="MpcSettings.cost: a CostSettings or a dict"):
        MpcSettings(cost=ModelSettings())


@pytest.mark.parametrize("changes, check", [
    ({"cost": {"w_poc": 30}}, lambda s: s.cost.w_poc == 30.0 and isinstance(s.cost.w_poc, float)),
    ({"cost": {"w_poc": 30.0}}, lambda s: s.cost.w_du == CostSettings().w_du),  # the others kept
    ({"escape": EscapeSettings(turn=0.6)}, lambda s: s.escape.turn == 0.6),
    ({"perception_rows": [0, 1, 2]}, lambda s: s.perception_rows == (0, 1, 2)),
    ({"model": {"obstacle_steps": [5]}}, lambda s: s.model.obstacle_steps == (5,)),
])
def test_replace(changes, check):
    base = MpcSettings()
    s = base.replace(**changes)
    assert check(s) and s != base and base == MpcSettings()
    hash(s)  # cache keys (catchme.mpc.solver.qp_function) need hashable settings


def test_replace_unknown_part():
    with pytest.raises(ValueError, match="no part or field 'w_poc'"):
        MpcSettings().replace(w_poc=30.0)


def test_to_dict_is_nested_and_round_trips():
    s = MpcSettings().replace(cost={"w_poc": 30.0}, model={"view_steps": (2, 4)})
    d = s.to_dict()
    assert d["cost"]["w_poc"] == 30.0 and d["model"]["view_steps"] == [2, 4]
    assert isinstance(d["perception_rows"], list)
    assert MpcSettings(**d) == s
