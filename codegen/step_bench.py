"""Processor in the loop for the whole step: the C step replayed on QEMU's
netduinoplus2 (STM32F405) over recorded frame sequences, checked bit for bit
against the host build, with instructions per step, flash, static RAM and
stack (``catchme codegen bench --step``), for both back-ends: the heuristic
(``thesis``) and the MPC (``mpc``: perception, packing and the generated
solver; its flash and RAM include the solver's).

The inputs are four-sensor sequences built from the one-sensor recordings
(``catchme.eval.data.recordings``, passed in: the front sensor plays a run in order, the other three
stretches of it from random times, as catchme.eval.studies.step_equivalence), followed by
adversarial frame sets: a serpentine cluster (the flood fill's longest
growth), a wall, all-invalid and missing (NULL) frame sets, garbage values.
"""
from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path

import numpy as np

from catchme.codegen import build, step, target
from catchme.codegen.bench import FPU_FRAME
from catchme.codegen.emit import C_DIR
from catchme.policy.frames import FRAME_PERIOD

HARNESS = ("startup.c", "semihost.h", "bench_util.h", "link.ld")
OPTS = ("-Os", "-O2")
TARGETS = {"thesis": {"instr_worst": 60_000, "flash": 64 * 1024, "ram": 16 * 1024, "stack": 2048},
           "mpc": {"instr_worst": 250_000, "flash": 64 * 1024, "ram": 16 * 1024, "stack": 2048}}


def _serpentine() -> np.ndarray:
    """A frame whose near zones form one 4-connected snake (seed at its end)."""
    f = np.full((8, 8), 3.5)
    for r in range(0, 8, 2):
        f[r, :] = 1.0
    for r in range(1, 8, 2):
        f[r, 7 if r % 4 == 1 else 0] = 1.0
    f[0, 0] = 0.99
    return f


def _vertical_snake(d: float) -> np.ndarray:
    """A 35-zone object winding down and up columns 0, 2, 4, 6, seed in
    column 0 (so the edge-wall test runs), column 7 invalid (so it stays an
    object, and the range queue scores it every frame)."""
    f = np.full((8, 8), 3.5)
    f[:, [0, 2, 4, 6]] = d
    f[7, 1], f[0, 3], f[7, 5] = d, d, d
    f[3, 0] = d - 0.01
    f[:, 7] = np.nan
    return f


def adversarial() -> list:
    """Sequences of (frames or None, yaw, t) steps: snake, wall, invalid,
    garbage; then 25 frames of winding objects in all four sensors whose
    range flickers (full queues, scored every frame, never moving); then the
    turning rings of :func:`_ring` (a full safety memory, blind segments)."""
    snake = np.stack([_serpentine()] * 4)
    wall = np.full((4, 8, 8), 1.2)
    junk = np.where(np.indices((4, 8, 8)).sum(axis=0) % 3 == 0, -1.0, np.inf)
    steps = [snake, wall, None, np.full((4, 8, 8), np.nan), junk, snake]
    winding = [np.stack([_vertical_snake(1.0 + 0.3 * (i % 2))] * 4) for i in range(25)]
    return [[(f, 0.0, 100.0 + i * FRAME_PERIOD) for i, f in enumerate(steps)],
            [(f, 0.0, 200.0 + i * FRAME_PERIOD) for i, f in enumerate(winding)],
            *[_ring(turn, blind, near) for near in (0.45, 0.12) for turn in (0.3, 0.7)
              for blind in ((1, 3), (0, 1, 2), (0, 1, 2, 3))]]


def _ring(turn: float, blind: tuple, near: float = 0.45) -> list:
    """The safety layer's and the MPC's worst: 14 frames (more than the
    memory's 12) of walls ``near`` (m; 0.12: inside the margin) in all four sensors while the drone turns by
    ``turn`` rad a frame, so the remembered points cover every segment; then
    10 frames with the sensors ``blind`` invalid while it turns on, so those
    points fall in blind segments within reach and every sweep has points to
    project on; the walls' ranges differ per sensor and frame so the
    obstacle rows, the view rows and the budget change every solve."""
    out, yaw = [], 0.0
    for i in range(24):
        f = np.stack([np.full((8, 8), near + 0.07 * ((i + 3 * k) % 5)) for k in range(4)])
        f[:, :, (i % 8)] = near - 0.1 * near + 0.05 * near * (i % 3)  # a nearer column moving across
        if i >= 14:
            f[list(blind)] = np.nan
        out.append((f, float(np.angle(np.exp(1j * yaw))), 300.0 + 10 * turn + len(blind) + 10 * near + i * FRAME_PERIOD))
        yaw += turn
    return out


def recorded_inputs(recordings, n_steps: int = 300, length: int = 60, seed: int = 3) -> list:
    """Sequences (lists of (frames, yaw, t)) from ``recordings``, ``n_steps`` in all.

    ``recordings`` is an iterable of recorded runs in order (each with
    ``frames`` (n, 8, 8), ``t`` (n,) and ``yaw_at(t)``, as
    ``catchme.eval.data.recordings.load_run`` returns them), read lazily.
    """
    if recordings is None:
        raise ValueError("real recordings not found: set CATCHME_DATA or provide ../shared/data/matrix-tof-flights")
    rng = np.random.default_rng(seed)
    out, total = [], 0
    for rec in recordings:
        fr = np.asarray(rec.frames, dtype=np.float32)
        if len(fr) <= length:
            continue
        yaw = rec.yaw_at(rec.t)
        k = int(rng.integers(0, len(fr) - length))
        starts = rng.integers(0, len(fr) - length, 4)
        starts[0] = k
        sets = np.stack([fr[s:s + length] for s in starts], axis=1)
        out.append([(sets[i], float(yaw[k + i]), float(rec.t[k + i])) for i in range(length)])
        total += length
        if total >= n_steps:
            break
    return out


def host_outputs(sequences, settings, variant: str = "full", mpc=None) -> tuple[np.ndarray, np.ndarray]:
    """(float32 bits (n, 3) of vx, vy, yaw_rate; status (n,)) of the host build
    (the MPC back-end's for ``mpc``, an ``MpcSettings``)."""
    pol = step.CStepPolicy(settings, variant) if mpc is None else step.CMpcStepPolicy(mpc, variant, settings)
    out, st = [], []
    for seq in sequences:
        pol.reset()
        for f, yaw, t in seq:
            c = pol.step(f, yaw, t)
            out.append(np.array([c.vx, c.vy, c.yaw_rate], dtype=np.float32).view(np.uint32))
            st.append(pol.status)
    return np.array(out), np.array(st)


def _lit(v: float) -> str:
    return target._lit(float(np.float32(v)))


def write_inputs(folder: Path, sequences, expect_bits, expect_status) -> int:
    """``step_inputs.h``: the steps, a reset flag per step, the host's results."""
    frames, null, reset, yaw, t = [], [], [], [], []
    for seq in sequences:
        for i, (f, y, tt) in enumerate(seq):
            a = None if f is None else np.asarray(f, dtype=np.float32)
            null.append(int(a is None))
            frames.append(np.zeros((4, 8, 8), np.float32) if a is None else a)
            reset.append(int(i == 0))
            yaw.append(y)
            t.append(tt)
    n = len(frames)
    def nest(f):  # {{{8 values} x 8 rows} x 4 sensors}: -Wmissing-braces wants every level
        return "{" + ",".join("{" + ",".join("{" + ",".join(_lit(v) for v in row) + "}" for row in sensor) + "}"
                              for sensor in f) + "}"
    rows = ",\n".join(nest(f) for f in frames)
    lines = ["/* Generated by codegen/step_bench.py: replayed steps. */", "#ifndef STEP_INPUTS_H",
             "#define STEP_INPUTS_H", f"#define IN_COUNT {n}",
             f"static const float in_frames[{n}][4][8][8] = {{\n{rows}}};",
             f"static const unsigned char in_null[{n}] = {{{','.join(map(str, null))}}};",
             f"static const unsigned char in_reset[{n}] = {{{','.join(map(str, reset))}}};",
             f"static const float in_yaw[{n}] = {{{','.join(_lit(v) for v in yaw)}}};",
             f"static const float in_t[{n}] = {{{','.join(_lit(v) for v in t)}}};",
             f"static const unsigned int expect_bits[{n}][3] = {{"
             + ",".join("{" + ",".join(f"{int(b)}u" for b in r) + "}" for r in expect_bits) + "};",
             f"static const unsigned int expect_status[{n}] = {{{','.join(f'{int(s)}u' for s in expect_status)}}};",
             "#endif", ""]
    (folder / "step_inputs.h").write_text("\n".join(lines))
    return n


def build_images(folder: Path, settings, variant: str = "full", opt: str = "-Os", mpc=None) -> tuple[Path, Path]:
    """``step.elf`` (the step) and ``null.elf`` (the hover stub), same harness and inputs."""
    step.write_sources(folder, settings, variant, mpc)
    for name in ("step_bench_main.c", "catchme_step_null.c"):
        shutil.copyfile(step.STEP_DIR / name, folder / name)
    for name in HARNESS:
        shutil.copyfile(C_DIR / name, folder / name)
    main = ["startup.c", "step_bench_main.c"]
    srcs = list(step.sources("thesis" if mpc is None else "mpc"))
    elf = build.arm_image(folder, [*main, *srcs], folder / "step.elf", folder / "link.ld", opt)
    null = build.arm_image(folder, [*main, "catchme_step_null.c"], folder / "null.elf", folder / "link.ld", opt)
    return elf, null


def parse(out: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """(bits (n, 3), status (n,), instructions (n,), stack peak) from the image's lines."""
    bits, st, ticks, peak = [], [], [], 0
    for line in out.splitlines():
        f = line.split()
        if len(f) == 7 and f[0] == "c":
            st.append(int(f[2]))
            ticks.append(int(f[3]))
            bits.append([int(h, 16) for h in f[4:]])
        elif len(f) == 3 and f[0] == "s":
            peak = int(f[1])
    return np.array(bits), np.array(st), np.array(ticks) / target.TICKS_PER_INSTRUCTION, peak


def run(settings=None, variant: str = "full", n_steps: int = 300, opts=("-Os", "-O2"), workdir=None,
        backend: str = "thesis", mpc=None, recordings=None, seed: int = 3) -> dict:
    """Build, replay on QEMU, compare with the host build; one row per
    optimisation level, on ``recordings`` (see :func:`recorded_inputs`) and
    the adversarial sequences. ``backend="mpc"``: ``settings`` is the perception's
    (default :func:`catchme.codegen.step.mpc_heuristic_settings`), ``mpc`` the
    ``MpcSettings`` (default ``MpcSettings()``)."""
    from catchme.policy.settings import HeuristicSettings
    if backend not in step.BACKENDS:
        raise ValueError(f"back-end {backend!r}: expected one of {', '.join(step.BACKENDS)}")
    if backend == "mpc":
        from catchme.mpc import MpcSettings
        mpc = mpc or MpcSettings()
        settings = settings or step.mpc_heuristic_settings(mpc)
    else:
        mpc = None
        settings = settings or HeuristicSettings.as_flown()
    rec = recorded_inputs(recordings, n_steps, seed=seed)
    seqs = [*rec, *adversarial()]
    bits, status = host_outputs(seqs, settings, variant, mpc)
    tmp = None
    if workdir is None:
        tmp = tempfile.TemporaryDirectory(prefix="catchme-step-bench-")
        workdir = tmp.name
    rows = []
    try:
        for opt in opts:
            folder = Path(workdir) / f"{backend}-{opt.lstrip('-')}"
            folder.mkdir(parents=True, exist_ok=True)
            n = write_inputs(folder, seqs, bits, status)
            elf, null = build_images(folder, settings, variant, opt, mpc)
            r = target.run_qemu(elf, timeout=1200)
            qbits, qst, instr, peak = parse(r.output)
            if len(qbits) != n:
                raise RuntimeError(f"QEMU printed {len(qbits)} of {n} steps:\n{r.output[-2000:]}")
            mem = target.solver_memory(elf, null)
            n_rec = sum(len(x) for x in rec)
            diff = np.abs(qbits.astype(np.uint32).view(np.float32).astype(float)
                          - bits.astype(np.uint32).view(np.float32).astype(float)).max(axis=1)
            rows.append({
                "opt": opt, "steps": n, "equal_to_host": int(((qbits == bits).all(axis=1) & (qst == status)).sum()),
                # newlib's and glibc's cosf/sinf/atan2f may round apart: how far apart the commands get
                "within_1e4": int((diff <= 1e-4).sum()), "max_diff": float(diff.max()),
                "instr_mean": float(instr[:n_rec].mean()), "instr_worst": float(instr[:n_rec].max()),
                "instr_worst_adversarial": float(instr[n_rec:].max()),
                "flash": mem["flash"], "ram": mem["ram"], "stack_peak": peak, "stack": peak + FPU_FRAME,
                "double_helpers": build.check_no_double(elf), "exit": r.returncode})
    finally:
        if tmp is not None:
            tmp.cleanup()
    return {"backend": backend, "variant": variant, "steps": n, "recorded_steps": sum(len(x) for x in rec),
            "rows": rows, "targets": TARGETS[backend], "fpu_frame": FPU_FRAME, "qemu": target.run_image_cmd(Path("step.elf")),
            "flags": " ".join(build.firmware_flags("OPT"))}


def table(res: dict) -> str:
    """The step table, one row per optimisation level, targets last."""
    head = ("| build | steps equal to host | within 1e-4 (largest difference) | instr mean | instr worst (recorded) "
            "| worst (adversarial) | flash B | static RAM B | stack B (peak + FPU frame) |")
    lines = [f"Whole step, {res.get('backend', 'thesis')} back-end ({res['variant']} variant) on QEMU "
             f"netduinoplus2, {res['steps']} steps "
             f"({res['recorded_steps']} recorded + adversarial), firmware flags.", "", head,
             "|" + "---|" * 9]
    for r in res["rows"]:
        lines.append(f"| {r['opt']} | {r['equal_to_host']}/{r['steps']} | {r['within_1e4']} ({r['max_diff']:.1e}) | "
                     f"{r['instr_mean']:.0f} | "
                     f"{r['instr_worst']:.0f} | {r['instr_worst_adversarial']:.0f} | {r['flash']} | {r['ram']} | "
                     f"{r['stack']} ({r['stack_peak']} + {res['fpu_frame']}) |")
    t = res["targets"]
    lines += ["", f"Targets: worst <= {t['instr_worst']} instructions, flash <= {t['flash']} B, "
              f"RAM <= {t['ram']} B, stack <= {t['stack']} B."]
    return "\n".join(lines)


def main(json_path: str | None = None, n_steps: int = 300, workdir=None, opts=("-Os", "-O2"),
         backends=step.BACKENDS, recordings=None, seed: int = 3) -> int:
    """``catchme codegen bench --step``: print each back-end's table, write
    JSON (one entry per back-end); 1 if any step differs."""
    if not build.have_arm():
        raise ValueError(f"{build.ARM_CC} and {build.QEMU} are needed; install them (scripts/test does with apt-get)")
    results = {}
    for b in backends:
        results[b] = run(n_steps=n_steps, opts=opts, workdir=workdir, backend=b,
                         recordings=None if recordings is None else recordings(), seed=seed)
        print(table(results[b]) + "\n", flush=True)
    if json_path:
        Path(json_path).write_text(json.dumps(results, indent=2))
    # the MPC back-end within 1e-4 (libm rounding, see run), the heuristic bit for bit
    return 0 if all((r["equal_to_host"] == r["steps"] and r["exit"] == 0) if b == "thesis" else
                    r["within_1e4"] == r["steps"] for b, res in results.items() for r in res["rows"]) else 1
