"""The MPC's closed-loop golden run: ``MpcPolicy`` (full and avoid) against a
person walking at the drone at 2.5 m/s in the synthetic 7 x 7 m room
(``catchme.eval.studies.scenes.approach_scene``); tests/test_mpc_golden.py
compares a fresh run with tests/golden/mpc_approach.npz.

Regenerate (after an intended change of the MPC, and say so in the commit)::

    python -m catchme.eval.studies.mpc_golden --regenerate [--out FILE]
    python -m catchme.eval.studies.mpc_golden --summary [FILE]   # separation, peak speed, fallbacks

Nothing is written without ``--regenerate``.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

#: The committed golden file (in the source tree: tests/ is not installed).
GOLDEN = Path(__file__).resolve().parents[2] / "tests" / "golden" / "mpc_approach.npz"
#: The approach: speed (m/s), duration (s), the person's start (m).
SCENE = {"speed": 2.5, "duration": 4.0, "start": (6.0, 4.0)}
VARIANTS = ("full", "avoid")


def run(variant: str) -> dict:
    """One closed-loop approach of ``MpcPolicy(variant=variant)``.

    Parameters
    ----------
    variant : str
        ``full`` or ``avoid``.

    Returns
    -------
    dict of str to numpy.ndarray
        ``approach_scene``'s arrays (``sep``: separation, ``cmds``: commands,
        ...) and ``fallbacks``, the solver's fallback count.
    """
    from catchme.eval.studies.scenes import approach_scene
    from catchme.mpc import MpcPolicy
    pol = MpcPolicy(variant=variant)
    out = approach_scene(pol, **SCENE)
    out["fallbacks"] = np.array(pol.fallbacks)
    return out


def arrays() -> dict:
    """Every array of the golden file, keyed ``VARIANT_NAME`` (``run`` of each variant).

    Returns
    -------
    dict of str to numpy.ndarray
    """
    out = {}
    for variant in VARIANTS:
        for k, v in run(variant).items():
            out[f"{variant}_{k}"] = v
    return out


def summary(path=GOLDEN) -> str:
    """Per variant: minimum separation (m), peak commanded planar speed (m/s), fallbacks.

    Parameters
    ----------
    path : path-like
        A golden file (``arrays`` saved with ``numpy.savez_compressed``).

    Returns
    -------
    str
        One line per variant.
    """
    g = np.load(path)
    return "\n".join(f"{v}: min separation {g[v + '_sep'].min():.3f} m, peak speed "
                     f"{np.hypot(*g[v + '_cmds'][:, :2].T).max():.3f} m/s, fallbacks {int(g[v + '_fallbacks'])}"
                     for v in VARIANTS)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m catchme.eval.studies.mpc_golden",
                                 description="The MPC's closed-loop golden run (tests/golden/mpc_approach.npz).")
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--regenerate", action="store_true", help="run both variants and write the golden file")
    g.add_argument("--summary", nargs="?", const=str(GOLDEN), metavar="FILE",
                   help="print separation, peak speed and fallbacks of FILE (default: the golden file)")
    ap.add_argument("--out", type=Path, default=GOLDEN, help="with --regenerate: where to write (default: %(default)s)")
    a = ap.parse_args(argv)
    if a.regenerate:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(a.out, **arrays())
        print(f"wrote {a.out}")
    else:
        print(summary(a.summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
