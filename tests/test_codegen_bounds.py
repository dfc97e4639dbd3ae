"""The MPC step's work is bounded by construction: every loop of the C the
app runs per step (the step, the MPC glue, the safety layer, the solver, the
guard, and the generated solver code) has a compile-time bound.

A loop passes when its header is ``for (init; i OP BOUND; i++ / i--)`` with
BOUND a compile-time constant (literals and upper-case macros) and the body
never writes ``i``; every other loop is listed in :data:`DATA_DEPENDENT` with
the argument for its bound, and the list must stay exact (a new loop, or one
whose header changed, fails until its bound is argued here). Bounded is not
within budget: the last tests measure the safety layer at its loops' bounds
(``codegen.safety_bench``; its sweeps capped by ``SafetySettings.projections``)
and hold the sum of the step's parts to 250 k instructions (docs/codegen.md,
"A bound, not a sample").
"""
import re
from pathlib import Path

import pytest

from catchme.codegen import emit, step

C_DIR = Path(step.__file__).resolve().parent / "c"
FILES = [C_DIR / "step" / "catchme_step.c", C_DIR / "step" / "catchme_mpc.c", C_DIR / "step" / "catchme_safety.c",
         C_DIR / "cmqp.c", C_DIR / "app" / "catchme_guard.c"]

#: (file, loop header) -> why it ends within a compile-time number of rounds
DATA_DEPENDENT = {
    ("catchme_step.c", "while (b)"):
        "popcount64: each round clears the lowest set bit of a 64-bit word: at most 64 rounds",
    ("catchme_step.c", "for (uint32_t bits = (uint32_t)(valid[k] >> (8 * r)) & 0xFFu; bits != 0u; bits &= bits - 1u)"):
        "the set bits of an 8-bit row mask, one cleared a round: at most 8 rounds",
    ("catchme_safety.c", "for (uint32_t bits = mem->seen[k] & LOOKED; bits != 0u; bits &= bits - 1u)"):
        "the set bits of a slot's mask within CATCHME_SAFETY_LOOKED, one cleared a round: at most "
        "CATCHME_SAFETY_LOOKED_COUNT (16) rounds, so at most that many table entries a slot",
    ("catchme_safety.c", "for (int i = 0; i < n0 && *left > 0; i++, (*left)--)"):
        "n0 <= NSEG (one entry a segment: this frame's point or the virtual one); *left, the projections "
        "cap, falls by one a round",
    ("catchme_safety.c", "for (int i = NSEG; i < NSEG + nm && *left > 0; i++, (*left)--)"):
        "nm <= nk * CATCHME_SAFETY_LOOKED_COUNT (one entry a remembered point, see above); *left falls by one a round",
    ("catchme_safety.c", "for (int i = 0; i < n0; i++)"):
        "n0 <= NSEG, as above: the final scaling visits every entry once",
    ("catchme_safety.c", "for (int i = NSEG; i < NSEG + nm; i++)"):
        "nm <= nk * CATCHME_SAFETY_LOOKED_COUNT, as above",
    ("catchme_safety.c", "for (int step = q / 2; step > 0; step /= 2)"):
        "halving from q / 2 (q = NSEG / 4): log2(NSEG / 4) rounds",
    ("catchme_safety.c", "for (int side = 1; side >= -1; side -= 2)"):
        "side 1 then -1: 2 rounds",
    ("catchme_safety.c", "for (int k = 0; k < nk; k++)"):
        "nk = frames_of(cfg), clamped to 1..CATCHME_SAFETY_MAX_FRAMES",
    ("catchme_safety.c", "for (int s = 0; s < sweeps && moved && left > 0; s++)"):
        "sweeps is cfg->sweeps clamped to 1..16 (the settings' sweeps, generated); in all the sweeps visit "
        "at most left = cfg->projections clamped to 1..CATCHME_SAFETY_MAX_PROJECTIONS entries",
    ("cmqp.c", "for (k = 0; k < n_iters; ++k)"):
        "n_iters is CMQP_ITERS or what cmqp_set_iters allows, clamped to 1..CMQP_MAX_ITERS "
        "(= CMQP_ITERS unless the build defines it; the firmware's and QEMU's builds do not); "
        "the early exit only shortens it",
    ("catchme_guard.c", "while (the controller cuts thrust)"): "a comment, not a loop",
}
#: loops whose body changes the counter, and why that keeps the bound
COUNTER_WRITTEN = {("cmqp.c", "for (k = 0; k < n_iters; ++k)"): "++k then break (the early exit's count)"}

CONST = r"[A-Z0-9_+\-*/() ]+"
SIMPLE = re.compile(rf"for \((?:int |unsigned |uint8_t )?(\w+) = {CONST}; \1 (<|<=|>|>=) {CONST}; "
                    rf"(?:\1(?:\+\+|--)|(?:\+\+|--)\1)\)$")


def _group(src: str, i: int, open_: str, close: str) -> int:
    depth = 1
    while depth:
        depth += (src[i] == open_) - (src[i] == close)
        i += 1
    return i


def _body(src: str, i: int) -> str:
    while src[i].isspace():
        i += 1
    if src[i] == "{":
        return src[i:_group(src, i + 1, "{", "}")]
    j = i
    while src[j] != ";":  # one statement, perhaps itself a loop or an if with a parenthesised head
        j = _group(src, j + 1, "(", ")") if src[j] == "(" else j + 1
    return src[i:j + 1]


def loops(path: Path):
    """(header, body) of every for/while loop in a C file, comments stripped
    except the guard's one (kept as a check that the scan sees comments)."""
    src = path.read_text()
    if path.name != "catchme_guard.c":
        src = re.sub(r"/\*.*?\*/", " ", src, flags=re.S)
    src = re.sub(r"//[^\n]*", " ", src)
    for m in re.finditer(r"\b(for|while|do)\b\s*[({]", src):
        if m.group(1) == "do":
            yield "do", ""
            continue
        end = _group(src, m.end(), "(", ")")
        yield " ".join(src[m.start():end].split()), _body(src, end)


def _scan():
    found, bad = set(), []
    for path in FILES:
        for head, body in loops(path):
            key = (path.name, head)
            m = SIMPLE.match(head)
            if m:
                var = m.group(1)
                writes = re.search(rf"(?<![\w.>])({var}\s*([-+*/]?=(?!=)|\+\+|--)|(\+\+|--)\s*{var}\b)", body)
                if writes and key not in COUNTER_WRITTEN:
                    bad.append(f"{path.name}: {head}: the body writes {var}")
                if key in COUNTER_WRITTEN:
                    found.add(key)
                continue
            if key in DATA_DEPENDENT:
                found.add(key)
            else:
                bad.append(f"{path.name}: {head}: no compile-time bound and none argued in DATA_DEPENDENT")
    return found, bad


def test_every_loop_has_a_compile_time_bound():
    found, bad = _scan()
    assert not bad, "\n".join(bad)
    stale = (set(DATA_DEPENDENT) | set(COUNTER_WRITTEN)) - found
    assert not stale, f"argued loops no longer in the sources: {sorted(stale)}"


def test_the_scan_catches_an_unbounded_loop(tmp_path):
    p = tmp_path / "x.c"
    p.write_text("void f(int n) { int i; for (i = 0; i < n; i++) g(); for (i = 0; i < NSEG; i++) { i += 2; } "
                 "for (i = 0; i < 4; i++) h(); while (n) n--; }")
    heads = [(h, b) for h, b in loops(p)]
    assert [bool(SIMPLE.match(h)) for h, _ in heads] == [False, True, True, False]
    assert re.search(r"(?<![\w.>])(i\s*([-+*/]?=(?!=)|\+\+|--))", heads[1][1])
    assert not re.search(r"(?<![\w.>])(i\s*([-+*/]?=(?!=)|\+\+|--))", heads[2][1])


def test_the_solver_is_straight_line_and_its_iterations_capped(tmp_path):
    """The generated solver code has no loop at all, and cmqp_set_iters
    cannot raise the iteration count above CMQP_ITERS in a build that does not
    define CMQP_MAX_ITERS (the firmware's, QEMU's)."""
    import ctypes

    import numpy as np

    from catchme.codegen import build
    from catchme.codegen.problem import sample_problem
    spec = emit.SolverSpec(sample_problem(), iters=7)
    emit.generate(spec, tmp_path)
    gen = (tmp_path / "cmqp_gen.c").read_text()
    assert not re.search(r"\b(for|while|do)\b\s*[({]", re.sub(r"/\*.*?\*/", " ", gen, flags=re.S))
    assert "#define CMQP_MAX_ITERS CMQP_ITERS" in (tmp_path / "cmqp_data.h").read_text()
    lib = build.host_library(tmp_path, list(emit.SOLVER_SOURCES), tmp_path / "libfirm.so")
    c = ctypes.CDLL(str(lib))
    pr = spec.problem
    q, l, u = (np.ascontiguousarray(v[0], dtype=np.float32) for v in pr.vectors(pr.sample(np.random.default_rng(0), 1)))
    x = np.zeros(pr.n, dtype=np.float32)
    ptr = lambda a: a.ctypes.data_as(ctypes.POINTER(ctypes.c_float))  # noqa: E731
    for asked, ran in ((1000000, 7), (3, 3), (0, 1)):
        c.cmqp_set_iters(asked)
        c.cmqp_solve(ptr(q), ptr(l), ptr(u), ptr(x))
        assert c.cmqp_last_iters() == ran


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_no_goto_or_heap(path):
    src = re.sub(r"/\*.*?\*/", " ", path.read_text(), flags=re.S)
    assert not re.search(r"\bgoto\b|\bsetjmp\b|\balloca\b|\bmalloc\b", src)


@pytest.mark.slow
def test_the_safety_layers_worst_case_is_set_by_its_cap():
    """codegen.safety_bench runs the layer at its loops' bounds on QEMU: a
    full memory (16 points a slot, where the zones look), every point in
    reach in a blind segment, sweeps that all move. The cap on the sweeps'
    projections (SafetySettings.projections) sets what the sweeps cost: half
    the cap saves about 24 instructions a visit, no cap (the sweeps' full
    4 x 224 visits) costs more; a memory out of reach costs least."""
    from catchme.codegen import build, safety_bench
    from catchme.mpc import MpcSettings
    if not build.have_arm():
        pytest.skip("arm-none-eabi-gcc or qemu-system-arm missing")
    near, far = (0.15, 0.45, 1.5, 1.5), (3.9, 0.45, 0.0, 0.0)  # in reach of everything / of nothing
    cap = MpcSettings().safety.projections

    def cost(case, projections=cap):
        return safety_bench.worst(MpcSettings().replace(safety={"projections": projections}), cases=(case,))
    r, r_far = cost(near), cost(far)
    assert r["case"] == near and r["update_worst"] < 5_000
    half, uncapped = cost(near, cap // 2)["command_worst"], cost(near, 4 * 224)["command_worst"]
    per_visit = (r["command_worst"] - half) / (cap - cap // 2)
    assert 10 < per_visit < 40  # measured 24
    assert r_far["command_worst"] < half < r["command_worst"] < uncapped - 4_000


@pytest.mark.slow
def test_the_steps_bound_fits_the_budget():
    """The step bound by its parts (python -m catchme.eval.studies.step_bound):
    the step's worst without the layer's command on the bench's recorded and
    adversarial steps, plus the layer's command at its loops' bounds, is at
    most 250 k instructions at -Os."""
    from catchme.codegen import build
    from catchme.eval.data import recordings as R
    from catchme.eval.studies import step_bound
    from catchme.mpc import MpcSettings
    if not build.have_arm():
        pytest.skip("arm-none-eabi-gcc or qemu-system-arm missing")
    if R.data_root() is None:
        pytest.skip("the recordings are needed")
    p = step_bound.parts(MpcSettings(), 300, log=lambda _: None)
    assert p["extra"] == 0.0 and p["total"] <= step_bound.BUDGET, p["total"]


def test_reset_forgets_everything_the_step_carries():
    """catchme_reset (the app calls it at every take-off and after any mode
    that did not fly) leaves no trace of earlier steps: the solver's warm
    start, its cold-restart flag, the observer, the escape and yaw filters,
    the safety memory. After a turning ring near walls (full memory, not
    converged and flagged solves) and a reset, a sequence gives bit for bit
    what a fresh step gives."""
    from catchme.codegen import step_bench
    from catchme.codegen.step import CMpcStepPolicy
    ring, other = step_bench._ring(0.7, (0, 1, 2), 0.12), step_bench._ring(0.3, (1, 3), 0.45)

    def run(pol, seq):
        out = []
        for f, yaw, t in seq:
            c = pol.step(f, yaw, t)
            out.append((c.vx, c.vy, c.yaw_rate, pol.status))
        return out
    used = CMpcStepPolicy()
    run(used, ring)
    without = run(used, other)  # no reset: the earlier steps show
    used.reset()
    fresh = CMpcStepPolicy()
    again, first = run(used, other), run(fresh, other)
    assert again == first and without != first
