"""The MPC with the blind-wedge keeper on, as plug-in policies for the harness.

``catchme reproduce`` builds a ``module:Class`` policy without its cell, so
the variant is fixed per class (docs/mpc.md "Blind gaps")::

    PYTHONPATH=. catchme reproduce --protocol blind-gap --policy thesis --policy mpc \\
        --policy mpc-wedges=scripts.blind_gap_policies:AvoidWedges --runs 30 --workers 2 --out out/bg-avoid
    catchme compare out/bg-avoid --a mpc --b mpc-wedges
"""
from catchme.mpc import MpcPolicy
from catchme.mpc.wedges import WedgeSettings

ON = WedgeSettings(enabled=True)


class AvoidWedges(MpcPolicy):
    """``mpc`` in the avoid variant with ``WedgeSettings(enabled=True)``."""

    def __init__(self):
        super().__init__(variant="avoid", wedges=ON)


class FullWedges(MpcPolicy):
    """``mpc`` in the full variant with ``WedgeSettings(enabled=True)``."""

    def __init__(self):
        super().__init__(variant="full", wedges=ON)
