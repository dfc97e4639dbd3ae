"""The MPC back-end of the C step (codegen/c/step/catchme_mpc.c,
``catchme.codegen.step.CMpcStepPolicy``): generated constants, warning-free builds,
bounded output, and step-by-step equivalence with the live Python
``mpc.MpcPolicy`` on random, recorded and simulated frame sequences.

The Python reference runs the same perception settings
(``catchme.codegen.step.mpc_heuristic_settings``) and the same generated C solver
(``CSolverAdapter``), so a difference is the C glue's: observer, yaw
reference, closing speeds, escape weights, packing, fallback, bounds.
The replays are ``catchme.eval.studies.step_equivalence``'s; ``python -m
catchme.eval.studies.step_equivalence --mpc`` prints the figures of
docs/codegen.md, also against OSQP.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from catchme.codegen import build, step
from catchme.policy.avoidance import N_SEGMENTS
from catchme.eval.studies.step_equivalence import (TOL, have_recordings, mpc_replay, mpc_shadow_errors,
                                                   random_steps, recorded_steps)


def _mpc():
    from catchme.mpc import MpcSettings
    return MpcSettings()



# --- generated constants -------------------------------------------------------

@pytest.mark.parametrize("flat, define, value, text", [
    ("tau_v", "CATCHME_MPC_TAU_V", 0.3, "0.3"),
    ("escape_width", "CATCHME_MPC_ESC_WIDTH", 6, "6"),
    ("closing_min", "CATCHME_MPC_CLOSING_MIN", 0.75, "0.75f"),
    ("max_speed", "CATCHME_MPC_MAX_SPEED", 1.25, "1.25f"),
    ("escape_tie", "CATCHME_MPC_ESC_TIE", 1e-3, "0.001"),
])
def test_mpc_config_follows_the_settings(flat, define, value, text):
    s = _mpc()
    part, field = step._MPC_FIELDS[flat]
    if hasattr(s, part) and hasattr(getattr(s, part), field):
        s = dataclasses.replace(s, **{part: dataclasses.replace(getattr(s, part), **{field: value})})
    else:
        s = dataclasses.replace(s, **{flat: value})
    h = step.mpc_config_header(s, step.mpc_heuristic_settings(s))
    line = next(x for x in h.splitlines() if x.startswith(f"#define {define} "))
    assert line.split()[2].startswith(text)


@pytest.mark.slow
@pytest.mark.parametrize("frames", [12, 3])
def test_safety_memory_is_sized_by_the_settings(tmp_path, frames):
    s = _mpc()
    s = dataclasses.replace(s, safety=dataclasses.replace(s.safety, memory_frames=frames))
    step.write_sources(tmp_path, step.mpc_heuristic_settings(s), "full", s)
    h = (tmp_path / "catchme_safety.h").read_text()
    assert h.count("#define CATCHME_SAFETY_MAX_FRAMES") == 1
    assert f"#define CATCHME_SAFETY_MAX_FRAMES {frames} " in h
    assert h.count("#define CATCHME_SAFETY_SEGMENTS") == 1
    assert f"#define CATCHME_SAFETY_SEGMENTS {N_SEGMENTS} " in h  # catchme.policy.avoidance's
    assert f".memory_frames = {frames}" in (tmp_path / step.MPC_CONFIG).read_text()


def test_safety_header_without_its_line_is_refused():
    with pytest.raises(ValueError, match="no CATCHME_SAFETY_MAX_FRAMES line"):
        step.safety_header("#define OTHER 1\n", _mpc())


def test_mpc_perception_rows_reach_the_perception():
    h = step.config_header(step.mpc_heuristic_settings(_mpc()), "full", _mpc())
    rows = sum(1 << r for r in _mpc().perception_rows)
    assert f"#define CATCHME_AVOID_ROWS {rows}u" in h and "#define CATCHME_BACKEND_MPC 1" in h


@pytest.mark.parametrize("variant", ["search", "hover"])
def test_mpc_variants_are_checked(variant):
    with pytest.raises(ValueError, match=f"variant must be one of .*got '{variant}'"):
        step.CMpcStepPolicy(_mpc(), variant)
    with pytest.raises(ValueError, match=f"variant '{variant}'"):
        step.mpc_config_header(_mpc(), step.mpc_heuristic_settings(_mpc()), variant)


# --- builds ---------------------------------------------------------------------

@pytest.mark.slow
def test_mpc_step_compiles_warning_free_with_firmware_flags(tmp_path):
    # the host build is CMpcStepPolicy's own library (firmware flags, -Werror); here the M4F's
    if not build.have_arm():
        pytest.skip("arm-none-eabi-gcc not installed")
    s = _mpc()
    step.write_sources(tmp_path, step.mpc_heuristic_settings(s), "full", s)
    for src in (*step.SOURCES, *step.MPC_SOURCES):
        out = build.run([build.ARM_CC, *build.firmware_flags(), "-c", src, "-o", src + ".o"], cwd=tmp_path)
        assert "warning" not in out


# --- bounded output ------------------------------------------------------------------

@pytest.mark.parametrize("frames", [np.full((4, 8, 8), np.nan), None, np.full((4, 8, 8), 1e30),
                                    np.full((4, 8, 8), 0.05)], ids=["nan", "none", "huge", "touching"])
@pytest.mark.parametrize("yaw, t", [(0.0, 1.0), (math.nan, math.inf)])
def test_mpc_bad_inputs_give_finite_bounded_commands(frames, yaw, t):
    s = _mpc()
    c = step.CMpcStepPolicy(s)
    rng = np.random.default_rng(0)
    for i in range(30):
        cmd = c.step(frames if i % 2 else rng.uniform(0.2, 3.0, (4, 8, 8)), yaw, t)
        assert all(math.isfinite(x) for x in (cmd.vx, cmd.vy, cmd.yaw_rate))
        assert max(abs(cmd.vx), abs(cmd.vy)) <= step.mpc_field(s, "max_speed") + 1e-6
        assert abs(cmd.yaw_rate) <= step.mpc_field(s, "max_yaw_rate") + 1e-6
    assert c.diagnostics()["fallbacks"] == c.fallbacks


# --- equivalence with the Python MpcPolicy ----------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("variant, n", [("full", 600), ("avoid", 600), ("focus", 600)])
def test_mpc_random_sequences_match_python(variant, n):
    rows = mpc_replay(random_steps(n=n), variant)
    e = np.array([r[0] for r in rows])
    assert (e <= TOL).mean() >= 0.99, f"{(e <= TOL).mean():.4f} within {TOL}"
    assert sum(r[2] != r[3] for r in rows) <= 0.01 * len(rows)
    if variant == "full":  # the sequences reach FOCUS and the view rows
        assert 0.05 < np.mean([r[2] == "focus" for r in rows]) < 0.95


@pytest.mark.slow
def test_mpc_recorded_sequences_match_python():
    # the first 12 of the 161 sequences (all of them: python -m catchme.eval.studies.step_equivalence --mpc);
    # 100 % since the escape tie rule, 97.4 % without it (docs/codegen.md)
    if not have_recordings():
        pytest.skip("real recordings not found: set CATCHME_DATA or provide ../shared/data/matrix-tof-flights")
    rows = mpc_replay(recorded_steps(limit=12))
    e = np.array([r[0] for r in rows])
    assert len(e) > 1000
    assert (e <= TOL).mean() >= 0.99, f"{(e <= TOL).mean():.4f} within {TOL}"
    assert sum(r[2] != r[3] for r in rows) == 0



@pytest.mark.slow
@pytest.mark.parametrize("protocol", ["focus", "maze"])
def test_mpc_simulated_sequences_match_python(protocol):
    e = mpc_shadow_errors(protocol)
    assert len(e) > 100
    assert (e <= TOL).mean() >= 0.99, f"{(e <= TOL).mean():.4f} within 1e-3 over {len(e)} steps"


@pytest.mark.parametrize("protocol, variant", [("focus", "focus"), ("avoid-stop", "avoid"), ("open-space", "full")])
def test_mpc_c_step_is_registered_per_protocol_variant(protocol, variant):
    from catchme.eval.harness import PROTOCOLS
    from catchme.eval.harness.policies import build_policy

    pol = build_policy(PROTOCOLS[protocol].make_cells("mpc-c-step")[0])
    assert isinstance(pol, step.CMpcStepPolicy) and pol.variant == variant
    cmd = pol.step(np.full((4, 8, 8), math.nan), 0.0, 0.1)
    assert math.isfinite(cmd.vx) and pol.diagnostics()["fallbacks"] == 0


@pytest.mark.slow
def test_float32_yaw_control_moves_the_python_policy_only_slightly():
    e = mpc_shadow_errors("maze", control=True)
    assert len(e) > 100 and e.max() < 1e-3



# --- the layer's bounds as QP rows (constraints.layer_rows) -----------------------------

def _layer_rows():
    from catchme.mpc import MpcSettings
    return MpcSettings().replace(constraints={"layer_rows": True})


def test_layer_rows_config_reaches_the_c():
    from catchme.codegen.step import mpc_config_values, mpc_heuristic_settings
    on, off = _layer_rows(), _mpc()
    assert mpc_config_values(on, mpc_heuristic_settings(on))["CATCHME_MPC_LAYER_ROWS"] == "1"
    assert mpc_config_values(off, mpc_heuristic_settings(off))["CATCHME_MPC_LAYER_ROWS"] == "0"


@pytest.mark.parametrize("variant", ["full", "avoid"])
def test_layer_rows_random_sequences_match_python(variant):
    """With the rows on, the C computes the same bounds (catchme_safety_qp_bounds against
    mpc.safety.qp_bounds: the parameter vector) and the same command as the Python policy."""
    from catchme.mpc.packing import VEL_BOUND_CAP
    from catchme.mpc.qp import param_slices
    s = _layer_rows()
    rows = mpc_replay(random_steps(n=200), variant, settings=s)
    e = np.array([r[0] for r in rows])
    pe = np.array([r[1] for r in rows])
    assert (e <= TOL).mean() >= 0.99 and np.percentile(pe, 99) <= TOL
    assert sum(r[2] != r[3] for r in rows) == 0
    # the rows bind somewhere: some bound below the cap (else the test would check nothing)
    c = step.CMpcStepPolicy(s, variant)
    seq = random_steps(n=40)[0]
    low = 0
    for frames, yaw, t in seq:
        c.step(frames, yaw, t)
        low += int(np.any(c.params[param_slices()["vel_bound"]] < VEL_BOUND_CAP - 0.5))
    assert low > 0


def test_layer_rows_recorded_sequences_match_python():
    if not have_recordings():
        pytest.skip("real recordings not found: set CATCHME_DATA or provide ../shared/data/matrix-tof-flights")
    rows = mpc_replay(recorded_steps(limit=3), "avoid", settings=_layer_rows())
    e = np.array([r[0] for r in rows])
    assert len(e) > 200 and (e <= TOL).mean() >= 0.99
    assert sum(r[2] != r[3] for r in rows) == 0
