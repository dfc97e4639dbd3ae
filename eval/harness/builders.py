"""The shipped policies' factories (registered by name in
:mod:`catchme.eval.harness.policies`): each a :class:`PolicyEntry` that builds
a fresh controller for one run of a cell and names the modules it runs.

The imports of the policies sit inside the build functions, so listing the
shipped names does not import the MPC or the C step; which of our files a
row is keyed on is each entry's ``modules``, not this file's imports.
"""
from __future__ import annotations

import dataclasses
import math

from catchme.eval.sources import ROOT

from .policies import PolicyEntry, _plain
from .protocols import Cell, variant_of

HEURISTIC = ("catchme.policy.heuristic",)
MPC = ("catchme.mpc.policy",)
#: The C the embedded solver and the C step compile at run time.
C_SOURCES = (str(ROOT / "codegen" / "c"),)



def _heuristic_settings(cell: Cell, preset: str = "as_flown"):
    """The preset's settings, with the detection protocol's ``yaw_rate_deg``
    (the SEARCH rotation) when the cell sets one."""
    from catchme.policy import HeuristicSettings

    s = getattr(HeuristicSettings, preset)()
    if "yaw_rate_deg" in cell.params:
        s = s.replace(machine={"search_yaw_rate": math.radians(float(cell.params["yaw_rate_deg"]))})
    return s


def _heuristic(variant: str, preset: str = "as_flown") -> PolicyEntry:
    def build(cell: Cell):
        from catchme.policy import HeuristicPolicy, Variant

        return HeuristicPolicy(_heuristic_settings(cell, preset), Variant(variant))

    how = {"as_flown": "as flown (the C app)", "as_python_controller": "as the Python controller flew it",
           "as_written": "as the prose reads"}[preset]
    return PolicyEntry(build, HEURISTIC, f"the thesis's heuristic {how}, {variant} variant")


def _thesis_variant(cell: Cell) -> str:
    if cell.variant:
        return variant_of(cell.variant)
    from .protocols import PROTOCOLS  # a cell built by hand: its registered protocol's

    return PROTOCOLS[cell.protocol].policies[0] if cell.protocol in PROTOCOLS else "full"


#: The MPC variant nearest the thesis's policy of a protocol.
_MPC_FOR_THESIS = {"avoid": "avoid", "focus": "focus"}


def _protocol_reading(cell: Cell) -> str:
    """The heuristic reading the ``thesis`` label flies in the cell's protocol
    (as flown for a cell outside the registry)."""
    from .protocols import PROTOCOLS

    return PROTOCOLS[cell.protocol].reading if cell.protocol in PROTOCOLS else "as_flown"


def _mpc(variant: str | None, solver: str = "osqp", perception: str | None = None,
         layer_rows: bool = False) -> PolicyEntry:
    """``perception`` None: the protocol's reading (:func:`_protocol_reading`),
    so the MPC's perception and FOCUS exit are the ``thesis`` policy's there."""
    def _settings():
        from catchme.mpc import MpcSettings

        s = MpcSettings()
        return s.replace(constraints={"layer_rows": True}) if layer_rows else s

    def build(cell: Cell):
        from catchme import mpc

        v = variant or _MPC_FOR_THESIS.get(_thesis_variant(cell), "full")
        reading = perception or _protocol_reading(cell)
        if solver == "c":  # eval drives codegen: build the C solver here and pass it in
            from catchme.codegen.policy_solver import CSolverAdapter

            settings = _settings()
            return mpc.MpcPolicy(settings, variant=v, solver=CSolverAdapter(settings), perception=reading)
        return mpc.MpcPolicy(_settings(), variant=v, perception=reading)

    def settings(cell: Cell) -> dict:  # building the QP takes a second: state what it would hold
        return {"settings": _plain(dataclasses.asdict(_settings())), "solver": solver,
                "perception": perception or _protocol_reading(cell),
                "variant": variant or _MPC_FOR_THESIS.get(_thesis_variant(cell), "full")}

    mods = MPC + (("catchme.codegen.policy_solver",) if solver == "c" else ())
    what = f"{variant} variant" if variant else "the variant matching the thesis's policy"
    extra = ((", embedded C solver" if solver == "c" else "")
             + {"as_written": ", prose perception", "as_flown": ", as-flown perception",
                None: ", the protocol's perception reading"}.get(perception, f", {perception} perception")
             + (", the safety layer's rules as QP constraints (constraints.layer_rows)" if layer_rows else ""))
    return PolicyEntry(build, mods, f"the PoC-histogram MPC, {what}" + extra, settings=settings,
                       sources=C_SOURCES if solver == "c" else ())


search, focus, avoid, full = (_heuristic(v) for v in ("search", "focus", "avoid", "full"))
search_python, focus_python, avoid_python, full_python = (
    _heuristic(v, "as_python_controller") for v in ("search", "focus", "avoid", "full"))
search_written, focus_written, avoid_written, full_written = (
    _heuristic(v, "as_written") for v in ("search", "focus", "avoid", "full"))
mpc = _mpc(None)
mpc_full, mpc_avoid, mpc_focus = (_mpc(v) for v in ("full", "avoid", "focus"))
mpc_c = _mpc(None, solver="c", perception="as_flown")  # the C step's perception: mpc-c-step's companion
mpc_written = _mpc(None, perception="as_written")
mpc_rows = _mpc(None, layer_rows=True)


def _thesis_c() -> PolicyEntry:
    def build(cell: Cell):
        from catchme.codegen.step import CStepPolicy

        # the yaw rate as the app sends it (the hover setpoint's deg/s): the search turn the Python flies
        return CStepPolicy(_heuristic_settings(cell, _protocol_reading(cell)), _thesis_variant(cell), as_sent=True)

    return PolicyEntry(build, HEURISTIC + ("catchme.codegen.step",), "the thesis's heuristic, the whole step in C "
                       "(codegen/c/step through ctypes): the variant and reading the thesis label flies per "
                       "protocol (as flown; the Python controller's in focus, in float32)", sources=C_SOURCES)


thesis_c = _thesis_c()


def _mpc_c_step() -> PolicyEntry:
    def build(cell: Cell):
        from catchme import mpc
        from catchme.codegen.step import CMpcStepPolicy

        return CMpcStepPolicy(mpc.MpcSettings(), _MPC_FOR_THESIS.get(_thesis_variant(cell), "full"))

    return PolicyEntry(build, MPC + ("catchme.codegen.step",), "the PoC-histogram MPC, the whole step in C "
                       "(as-flown perception, packing and the generated solver; codegen/c/step through ctypes), "
                       "the variant matching the thesis's policy", sources=C_SOURCES)


mpc_c_step = _mpc_c_step()
