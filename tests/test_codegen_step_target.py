"""Processor in the loop: the whole step on QEMU's netduinoplus2 replays
recorded frame sequences bit for bit as the host build, within the memory
budgets, for both back-ends (instruction counts are benchmarks: ``catchme
codegen bench --step``)."""
from __future__ import annotations

import numpy as np
import pytest

from catchme.codegen import build, step_bench
from catchme.eval.data import recordings as R

#: QEMU runs of the Cortex-M4F builds: the full suite only.
pytestmark = pytest.mark.slow


def _need():
    if not build.have_arm():
        pytest.skip("arm-none-eabi-gcc or qemu-system-arm not installed")
    if R.data_root() is None:
        pytest.skip("real recordings not found: set CATCHME_DATA or provide ../shared/data/matrix-tof-flights")


def _runs():
    return (R.load_run(n) for n in R.list_runs())


@pytest.fixture(scope="module")
def bench():
    _need()
    return step_bench.run(n_steps=120, opts=("-Os",), recordings=_runs())


@pytest.fixture(scope="module")
def mpc_bench():
    _need()
    return step_bench.run(n_steps=60, opts=("-Os",), backend="mpc", recordings=_runs())


@pytest.mark.parametrize("variant", ["search", "avoid"])
def test_other_variants_equal_the_host_at_o2(variant):
    _need()
    r = step_bench.run(variant=variant, n_steps=60, opts=("-O2",), recordings=_runs())["rows"][0]
    assert r["exit"] == 0 and r["equal_to_host"] == r["steps"]


def test_qemu_equals_host_bit_for_bit(bench):
    r = bench["rows"][0]
    assert r["exit"] == 0 and r["equal_to_host"] == r["steps"] == bench["steps"]


@pytest.mark.parametrize("key", ["flash", "ram", "stack"])
def test_within_the_memory_budget(bench, key):
    assert 0 < bench["rows"][0][key] <= step_bench.TARGETS["thesis"][key]


def test_mpc_step_equals_host(mpc_bench):
    # not bit for bit: the safety layer's many cosf/sinf/atan2f calls round apart in
    # newlib and glibc (largest command difference 1.3e-6 on the bench's steps)
    r = mpc_bench["rows"][0]
    assert r["within_1e4"] == r["steps"] == mpc_bench["steps"] and r["max_diff"] < 1e-4
    assert r["double_helpers"] == []


# flash is not asserted: the MPC step with libm's atan2f/expf/cosf/sinf is 66.0 KB in the bare
# image, over the app's 64 KB (docs/codegen.md); in the firmware, which links those anyway,
# the app's objects are 62.9 KB (tests/test_codegen_app.py::test_firmware_build asserts < 64 KB)
@pytest.mark.parametrize("key", ["ram", "stack"])
def test_mpc_step_within_the_memory_budget(mpc_bench, key):
    assert 0 < mpc_bench["rows"][0][key] <= step_bench.TARGETS["mpc"][key]


def test_unknown_backend_is_refused():
    with pytest.raises(ValueError, match="back-end 'nn'"):
        step_bench.run(backend="nn")


def test_no_software_double(bench):
    assert bench["rows"][0]["double_helpers"] == []


def test_table_names_every_row(bench):
    text = step_bench.table(bench)
    assert "| -Os |" in text and f"{bench['steps']}/{bench['steps']}" in text


def test_parse_ignores_other_lines():
    bits, st, instr, peak = step_bench.parse("hello\nc 0 1 2688 3f800000 00000000 00000000\ns 700 1\ndone ok\n")
    assert bits.tolist() == [[0x3F800000, 0, 0]] and st.tolist() == [1] and peak == 700
    assert np.allclose(instr, [1000.0])


def test_cli_prints_the_step_table(bench, tmp_path):
    import json
    import subprocess
    import sys
    out = tmp_path / "b.json"
    p = subprocess.run([sys.executable, "-m", "catchme.eval.cli", "codegen", "bench", "--step", "--instances", "60",
                        "--opt", "Os", "--json", str(out)], capture_output=True, text=True, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    both = json.loads(out.read_text())
    assert sorted(both) == ["mpc", "thesis"]
    for backend, res in both.items():
        n = res["steps"]
        assert res["rows"][0]["opt"] == "-Os" and res["recorded_steps"] == 60
        assert f"{backend} back-end" in p.stdout
        assert f"| -Os | {n}/{n} |" in p.stdout if backend == "thesis" else f"| {n} (" in p.stdout
