"""Read-only adapters for the external data sets: the thesis's Vicon flight logs
(shared/data/thesis-flights) and the VL53L5CX recordings with motion capture
(shared/data/matrix-tof-flights)."""

import os
from pathlib import Path


def shared_root() -> Path:
    """The shared folder: ``$CATCHME_SHARED``, else ``<repo root>/../shared``."""
    env = os.environ.get("CATCHME_SHARED")
    return Path(env) if env else Path(__file__).resolve().parents[2].parent / "shared"
