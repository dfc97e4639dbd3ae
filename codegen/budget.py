"""``catchme codegen --settings FILE``: the solver and the app for an MPC's
settings, and the budget they must fit.

``load_settings`` reads a TOML file of ``MpcSettings``' fields, by part::

    perception_rows = [0, 1, 2, 3, 4, 5, 6]
    [model]
    horizon = 8
    [cost]
    w_poc = 30.0

(every part and field optional; an unknown part or field, a wrong type or an
invalid value is a one-line ``SettingsError``). ``check`` builds the MPC step
for them (perception, packing, the generated solver, the safety layer) under
the firmware's flags at -Os, replays it on QEMU's STM32F405 over recorded
frame sequences and the adversarial ones (``codegen/step_bench.py``), and
sets flash, static RAM, stack and mean and worst instructions against
:data:`BUDGET` (the MPC step's targets, ``step_bench.TARGETS["mpc"]``); it
also reports the safety layer's command at its loops' bounds
(``safety_bench.worst``), which the measured worst does not reach.
"""
from __future__ import annotations

import tomllib
from pathlib import Path

from catchme.codegen import step_bench

BUDGET = step_bench.TARGETS["mpc"]


class SettingsError(ValueError):
    """The settings file cannot be read or does not give valid MpcSettings."""


def load_settings(path: str | Path):
    """``MpcSettings`` from a TOML file (see the module's docstring)."""
    from catchme.mpc import MpcSettings
    from catchme.mpc.settings import PARTS
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise SettingsError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise SettingsError(f"{path}: cannot read it ({e})") from None
    except tomllib.TOMLDecodeError as e:
        raise SettingsError(f"{path}: not TOML ({e})") from None
    allowed = {*PARTS, *MpcSettings.TOP}
    for key, value in data.items():
        if key not in allowed:
            raise SettingsError(f"{path}: unknown key {key!r}; the parts are {', '.join(sorted(allowed))}")
        if key in PARTS and not isinstance(value, dict):
            raise SettingsError(f"{path}: [{key}] must be a table of {PARTS[key].__name__}'s fields")
    try:
        return MpcSettings(**data)
    except TypeError as e:  # an unknown field of a part
        raise SettingsError(f"{path}: {e}") from None
    except ValueError as e:  # the settings' own validation
        raise SettingsError(f"{path}: {str(e).splitlines()[0]}") from None


def object_flash(mpc) -> int:
    """Flash (text + data) of the MPC step's objects and the app's guard,
    compiled for the M4F with the firmware's flags at -Os: the app's share of
    the firmware image as the firmware build counts it (newlib's cosf, sinf,
    atan2f, expf are the firmware's already; the app task adds about 1.9 KB)."""
    import tempfile

    from catchme.codegen import app, build, step
    with tempfile.TemporaryDirectory(prefix="catchme-budget-") as tmp:
        d = Path(tmp)
        step.write_sources(d, step.mpc_heuristic_settings(mpc), "full", mpc)
        (d / "catchme_guard.c").write_text((app.APP_DIR / "catchme_guard.c").read_text())
        (d / "catchme_guard.h").write_text((app.APP_DIR / "catchme_guard.h").read_text())
        (d / "catchme_app_config.h").write_text(app.AppSettings().header("mpc", 0))
        total = 0
        for src in [*step.sources("mpc"), "catchme_guard.c"]:
            o = d / (Path(src).stem + ".o")
            build.run([build.ARM_CC, *build.firmware_flags(), f"-I{d}", "-c", d / src, "-o", o], cwd=d)
            total += build.size(o)["flash"]
    return total


def check(mpc, n_steps: int = 300, recordings=None, workdir=None) -> dict:
    """The MPC step for ``mpc`` against the budget (QEMU, -Os): the bench row
    and, per budget item, (measured, limit, fits)."""
    res = step_bench.run(n_steps=n_steps, opts=("-Os",), workdir=workdir, backend="mpc", mpc=mpc,
                         recordings=recordings)
    row = res["rows"][0]
    worst = max(row["instr_worst"], row["instr_worst_adversarial"])
    items = {"instructions worst": (worst, BUDGET["instr_worst"]),
             "flash B (step, solver and guard objects)": (object_flash(mpc), BUDGET["flash"]),
             "static RAM B": (row["ram"], BUDGET["ram"]), "stack B": (row["stack"], BUDGET["stack"])}
    from catchme.codegen import safety_bench
    return {"row": row, "steps": res["steps"], "recorded_steps": res["recorded_steps"],
            "safety": safety_bench.worst(mpc, workdir=None if workdir is None else Path(workdir) / "safety"),
            "items": {k: (v, lim, v <= lim) for k, (v, lim) in items.items()},
            "fits": all(v <= lim for v, lim in items.values()) and not row["double_helpers"]}


def report(res: dict) -> str:
    """The budget table."""
    r = res["row"]
    lines = [f"MPC step for these settings on QEMU netduinoplus2 (STM32F405), -Os, firmware flags: "
             f"{res['recorded_steps']} recorded + {res['steps'] - res['recorded_steps']} adversarial steps",
             f"instructions mean {r['instr_mean']:.0f}, worst recorded {r['instr_worst']:.0f}, "
             f"worst adversarial {r['instr_worst_adversarial']:.0f}",
             "| budget item | measured | limit | fits |", "|---|---:|---:|---|"]
    for k, (v, lim, ok) in res["items"].items():
        lines.append(f"| {k} | {v:.0f} | {lim} | {'yes' if ok else 'NO'} |")
    sb = res.get("safety")
    if sb:
        lines.append(f"the safety layer's command at its loops' bounds (a full memory, every point in reach): "
                     f"{sb['command_worst']:.0f} instructions alone; the worst above is measured, not a bound "
                     f"(docs/codegen.md, 'A bound, not a sample')")
    if r["double_helpers"]:
        lines.append(f"software double linked: {', '.join(r['double_helpers'])}")
    return "\n".join(lines)
