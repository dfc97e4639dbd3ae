"""Issue 14 item 2: every generated and hand-written C file compiles without a
single warning under the Crazyflie firmware's own flag set (``build.firmware_flags``:
-Os -Werror -Wdouble-promotion -std=gnu11 and its W=1 warnings, no
-fsingle-precision-constant), on the host gcc and on arm-none-eabi-gcc for the
Cortex-M4F. The ARM half skips, saying so, without the toolchain (CI installs it)."""
import re
import shutil
import subprocess

import numpy as np
import pytest

from catchme.codegen import build, peer, target
from catchme.codegen.emit import C_DIR, SOLVER_SOURCES, SolverSpec, generate
from catchme.codegen.problem import get_problem

HARNESS = ("startup.c", "bench_main.c", "adapter_cmqp.c", "adapter_none.c")
COMPILERS = ("gcc", build.ARM_CC)
# (compiler, file): all of them; on the host, startup.c (Cortex-M register
# variables) is left out and bench_main.c (inline asm) compiled, not assembled
CASES = [(cc, f) for cc in COMPILERS for f in (*SOLVER_SOURCES, *HARNESS, "adapter_osqp.c")
         if not (cc == "gcc" and f == "startup.c")]


def _compiler(cc: str) -> list:
    if cc == build.ARM_CC and shutil.which(cc) is None:
        pytest.skip(f"{cc} missing: the firmware-flags build for the Cortex-M4F is not checked here "
                    "(apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi; CI installs it)")
    return [cc, *build.firmware_flags(arm=cc == build.ARM_CC)]


def _compile(cmd: list, cwd) -> str:
    """Compiler output (empty when clean); fails the test on a non-zero exit."""
    p = subprocess.run([str(c) for c in cmd], cwd=cwd, capture_output=True, text=True)
    out = p.stdout + p.stderr
    assert p.returncode == 0, f"{' '.join(map(str, cmd))}:\n{out}"
    return out


@pytest.fixture(scope="module", params=("test", "mpc"))
def folder(request, tmp_path_factory):
    """A generated solver folder with the test harness and OSQP's peer code."""
    pr = get_problem(request.param)
    f = tmp_path_factory.mktemp(f"fw_{request.param}")
    generate(SolverSpec(pr), f)
    q, l, u = (np.atleast_2d(a) for a in pr.vectors(pr.sample(np.random.default_rng(0), 2)))
    params = pr.sample(np.random.default_rng(1), 2)
    target.write_instances(f, q, l, u, np.zeros_like(q), 1e30, params=params, expect_p=np.zeros_like(q))
    for name in (*HARNESS, "semihost.h", "bench_util.h", "adapter_osqp.c"):
        shutil.copy(C_DIR / name, f / name)
    peer.generate(pr.P, pr.A, q[0], l[0], u[0], f / "osqp")
    return f


@pytest.mark.slow
@pytest.mark.parametrize("cc, source", CASES)
def test_compiles_without_a_warning_under_the_firmware_flags(folder, cc, source):
    cmd = _compiler(cc)
    if source == "adapter_osqp.c":  # OSQP's own headers are not ours: system includes
        o = folder / "osqp"
        n = re.search(r"#define INST_N (\d+)", (folder / "instances.h").read_text()).group(1)
        cmd += [f"-isystem{d}" for d in (o, o / "inc" / "public", o / "inc" / "private")] + [f"-DOSQP_N={n}"]
    step = "-S" if cc == "gcc" and source == "bench_main.c" else "-c"
    out = _compile([*cmd, step, source, "-o", f"{source}.{cc}.o"], folder)
    assert out == "", f"{cc} {source}: compiler output under the firmware flags:\n{out}"


@pytest.mark.parametrize("snippet, warning", [
    ("float f(float a);\nfloat f(float a) { return 2. * a; }\n", "double-promotion"),
    ("int g(void) { return 1; }\n", "missing-prototypes"),
    ("static const float unused_table[2] = {1.0f, 2.0f};\n", "unused-const-variable"),
    ("int h();\nint h() { return 0; }\n", "old-style-definition"),
])
@pytest.mark.parametrize("cc", COMPILERS)
def test_the_flags_reject_what_the_firmware_rejects(tmp_path, cc, snippet, warning):
    """What failed before issue 14 (cmqp_gen.c's ``2.*a55``, its 45 missing
    prototypes, a dead array) fails under these flags: the test above can fail."""
    (tmp_path / "bad.c").write_text(snippet)
    p = subprocess.run([*_compiler(cc), "-c", "bad.c", "-o", "bad.o"], cwd=tmp_path, capture_output=True, text=True)
    assert p.returncode != 0 and f"-Werror={warning}" in p.stderr, p.stderr


def test_flag_set_is_the_firmwares():
    flags = build.firmware_flags()
    for f in ("-Os", "-Werror", "-Wdouble-promotion", "-std=gnu11", "-Wmissing-prototypes", "-Wextra",
              "-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16", "-fno-strict-aliasing"):
        assert f in flags
    assert "-fsingle-precision-constant" not in flags
    assert build.firmware_flags("-O2").count("-O2") == 1 and "-Os" not in build.firmware_flags("-O2")
    assert not {"-mcpu=cortex-m4", "-mthumb"} & set(build.firmware_flags(arm=False))


def test_no_dead_work_array(folder):
    """The work array is what the generated code uses: cmqp_iter's two
    n-vectors (the SX functions keep their work in locals), not CasADi's
    ``sz_w`` (549 floats for the MPC's QP before issue 14)."""
    data = (folder / "cmqp_data.h").read_text()
    n = int(re.search(r"#define CMQP_N (\d+)", data).group(1))
    sz_w = int(re.search(r"#define CMQP_SZ_W (\d+)", data).group(1))
    gen_w = [int(v) for v in re.findall(r"#define \w+_SZ_W (\d+)", (folder / "cmqp_gen.h").read_text())]
    assert max(gen_w) == 0 and sz_w == 2 * n
    src = (folder / "cmqp_gen.c").read_text()
    assert '#include "cmqp_gen.h"' in src
    code = re.sub(r"/\*.*?\*/", "", src, flags=re.S)
    assert not re.search(r"(?<![\w.])(\d+\.\d*|\.\d+)([eE][-+]?\d+)?(?![\w.])", code), "unsuffixed float literal"


@pytest.mark.slow
def test_linked_image_has_no_software_double(folder):
    if not build.have_arm():
        pytest.skip("arm-none-eabi-gcc or qemu-system-arm missing (CI installs them)")
    elf = target.build_cmqp_image(folder)
    assert build.check_no_double(elf) == []
