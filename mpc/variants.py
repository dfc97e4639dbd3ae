"""MPC variants for paired measurements only (``catchme reproduce --policy
LABEL=catchme.mpc.variants:Class``), not shipped as harness names."""
from __future__ import annotations

from catchme.mpc.policy import MpcPolicy
from catchme.mpc.settings import MpcSettings
from catchme.mpc.wedges import WedgeSettings


class _WithoutLayer:
    """``catchme.mpc.MpcPolicy`` with the layer off, for paired measurements only:
    ``catchme reproduce --policy mpc-nolayer=catchme.mpc.variants:FullWithoutLayer``
    (``AvoidWithoutLayer`` for the protocols the MPC flies in its avoid variant)."""

    variant = "full"

    def __new__(cls):
        return MpcPolicy(MpcSettings().replace(safety={"enabled": False}), variant=cls.variant)


class FullWithoutLayer(_WithoutLayer):
    """The full-variant MPC without the safety layer."""


class AvoidWithoutLayer(_WithoutLayer):
    """The avoid-variant MPC without the safety layer."""

    variant = "avoid"


#: The blind-wedge keeper on (docs/mpc.md "Blind gaps").
WEDGES_ON = WedgeSettings(enabled=True)


class AvoidWedges(MpcPolicy):
    """The avoid-variant MPC with the blind-wedge keeper on
    (``--policy mpc-wedges=catchme.mpc.variants:AvoidWedges``)."""

    def __init__(self):
        super().__init__(variant="avoid", wedges=WEDGES_ON)


class FullWedges(MpcPolicy):
    """The full-variant MPC with the blind-wedge keeper on."""

    def __init__(self):
        super().__init__(variant="full", wedges=WEDGES_ON)
