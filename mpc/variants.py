"""MPC variants for paired measurements only (``catchme reproduce --policy
LABEL=catchme.mpc.variants:Class``), not shipped as harness names."""
from __future__ import annotations

from catchme.mpc.policy import MpcPolicy
from catchme.mpc.settings import MpcSettings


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
