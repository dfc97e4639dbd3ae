"""The policies a sweep can fly, by name: a registry of factories.

A policy is anything with ``step(frames, yaw, t) -> Command`` (``reset()`` and
``diagnostics()`` are used when present). The harness builds a fresh one per
run from its cell, so no state leaks between runs. Shipped names:

``search``, ``focus``, ``avoid``, ``full``
    ``policy.HeuristicPolicy`` in that variant with the settings of the C app
    as flown (``HeuristicSettings.as_flown()``; detection's ``yaw_rate_deg``
    sets the SEARCH rotation);
``search-written``, ``focus-written``, ``avoid-written``, ``full-written``
    the same with the reading of the thesis's prose (``as_written()``);
``mpc-full``, ``mpc-avoid``, ``mpc-focus``
    ``mpc.MpcPolicy`` in that variant; ``mpc`` picks the variant nearest the
    thesis's policy of the protocol (``cell.variant``);
``mpc-c``
    ``mpc`` with the generated embedded C solver (``codegen``), passed in.
    The MPC's perception and decision stages are the C app's as flown, like
    the heuristic's above;
``mpc-written``
    ``mpc`` with the prose reading's perception (``perception="as_written"``).
``thesis-c``
    the thesis's variant of each protocol, as flown, the whole step in C
    (``codegen.step.CStepPolicy``: codegen/c/step built for the host).
``mpc-c-step``
    ``mpc-c``'s variant, the whole step in C with the MPC back-end
    (``codegen.step.CMpcStepPolicy``).

Add one with :func:`register_policy` (or an entry point in the group
``catchme.policies`` naming a :class:`PolicyEntry` or a policy class); a
class named ``module:Class`` on the command line needs no registration.
"""
from __future__ import annotations

import dataclasses
import enum
import math
from dataclasses import dataclass
from typing import Callable

from eval.registry import Registry, import_ref, source_files

from .protocols import Cell

#: Our packages whose sources every simulated run executes anyway (the
#: perception of the heuristic is shared by every shipped policy).
BASE_PACKAGES = ("policy",)


@dataclass(frozen=True)
class PolicyEntry:
    """How to build one named policy.

    Attributes
    ----------
    build : callable
        ``build(cell) -> policy``: a fresh controller for one run of ``cell``.
    packages : tuple of str
        Our packages (``policy``, ``mpc``, ``codegen``) whose sources the
        policy runs; their bytes are part of every row's tree.
    description : str
        One line for ``catchme reproduce --help`` and the report.
    sources : tuple of str
        Further files or folders (a plug-in's own) whose bytes the tree holds.
    settings : callable, optional
        ``settings(cell) -> dict``: the settings the built policy would have,
        without building it (for policies that are slow to build). Default:
        build one and read :func:`settings_of`.
    """

    build: Callable[[Cell], object]
    packages: tuple[str, ...] = BASE_PACKAGES
    description: str = ""
    sources: tuple[str, ...] = ()
    settings: Callable[[Cell], dict] | None = None

    def settings_for(self, cell: Cell) -> dict:
        """The settings of ``cell``'s policy (see ``settings``)."""
        return self.settings(cell) if self.settings is not None else settings_of(self.build(cell))


POLICIES = Registry("policy", "catchme.policies")


def register_policy(name: str, entry: PolicyEntry | type | Callable, *, replace: bool = False) -> PolicyEntry:
    """Register a policy under ``name``.

    Parameters
    ----------
    name : str
        The label used with ``--policy`` and in result rows.
    entry : PolicyEntry, class or callable
        A :class:`PolicyEntry`, or a class (or any zero-argument callable)
        returning a fresh policy; its package's sources join the tree.
    replace : bool
        Allow replacing an existing name.
    """
    return POLICIES.register(name, as_entry(entry), replace=replace)


def as_entry(obj) -> PolicyEntry:
    """A :class:`PolicyEntry` for a registered object or a user's class."""
    if isinstance(obj, PolicyEntry):
        return obj
    if not callable(obj):
        raise TypeError(f"a policy must be a PolicyEntry or a class, got {type(obj).__name__}")
    files = tuple(str(p) for p in source_files(obj))
    return PolicyEntry(build=lambda cell, cls=obj: cls(), description=getattr(obj, "__doc__", "") or "",
                       sources=files)


def entry_for(cell: Cell) -> PolicyEntry:
    """The entry that builds ``cell``'s policy: its ``policy_ref`` when set
    (a user's ``module:Class``), else the registered name ``cell.policy``."""
    if cell.policy_ref:
        return as_entry(import_ref(cell.policy_ref))
    return as_entry(POLICIES.get(cell.policy))


def build_policy(cell: Cell):
    """A fresh policy for one run of ``cell``."""
    pol = entry_for(cell).build(cell)
    if not callable(getattr(pol, "step", None)):
        raise TypeError(f"policy {cell.policy!r} built a {type(pol).__name__} without step(frames, yaw, t)")
    return pol


#: Class-name endings that mark a settings object (dataclass) of a policy.
SETTINGS_CLASSES = ("Settings", "Params", "Config")


def settings_of(policy, depth: int = 2) -> dict:
    """The settings a policy was built with, for its rows' tree.

    Every dataclass attribute whose name contains ``settings`` or whose class
    name ends in one of :data:`SETTINGS_CLASSES`, the ``variant`` attribute,
    and (``depth`` levels down) the same of its other attributes (e.g. the
    settings of a policy's perception stage). A user's policy is covered by
    keeping its tunables in such a dataclass.
    """
    out = {}
    items = sorted(vars(policy).items()) if hasattr(policy, "__dict__") else ()
    for k, v in items:
        if k.startswith("_") or isinstance(v, type):
            continue
        if dataclasses.is_dataclass(v) and ("settings" in k or type(v).__name__.endswith(SETTINGS_CLASSES)):
            out[k] = _plain(dataclasses.asdict(v))
        elif k == "variant":
            out[k] = v.value if isinstance(v, enum.Enum) else str(v)
        elif depth > 1 and hasattr(v, "__dict__") and not dataclasses.is_dataclass(v):
            sub = settings_of(v, depth - 1)
            if sub:
                out[k] = sub
    return out


def _plain(obj):
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, enum.Enum):
        return obj.value
    if isinstance(obj, float) and not math.isfinite(obj):
        return repr(obj)
    if hasattr(obj, "tolist"):
        return obj.tolist()
    return obj


# ------------------------------------------------------------ shipped policies


#: Suffix of the heuristic's names for the prose reading (``avoid-written``).
WRITTEN = "-written"


def _heuristic(variant: str, preset: str = "as_flown") -> PolicyEntry:
    def build(cell: Cell):
        from policy import HeuristicPolicy, HeuristicSettings, Variant

        s = getattr(HeuristicSettings, preset)()
        if "yaw_rate_deg" in cell.params:
            s = dataclasses.replace(s, search_yaw_rate=math.radians(float(cell.params["yaw_rate_deg"])))
        return HeuristicPolicy(s, Variant(variant))

    how = "as flown (the C app)" if preset == "as_flown" else "as the prose reads"
    return PolicyEntry(build, BASE_PACKAGES, f"the thesis's heuristic {how}, {variant} variant")


def _thesis_variant(cell: Cell) -> str:
    if cell.variant:
        return cell.variant.removesuffix(WRITTEN)
    from .protocols import PROTOCOLS  # a cell built by hand: its registered protocol's

    return PROTOCOLS[cell.protocol].policies[0] if cell.protocol in PROTOCOLS else "full"


#: The MPC variant nearest the thesis's policy of a protocol.
_MPC_FOR_THESIS = {"avoid": "avoid", "focus": "focus"}


def _mpc(variant: str | None, solver: str = "osqp", perception: str = "as_flown") -> PolicyEntry:
    def build(cell: Cell):
        import mpc

        v = variant or _MPC_FOR_THESIS.get(_thesis_variant(cell), "full")
        if solver == "c":  # eval drives codegen: build the C solver here and pass it in
            from codegen.policy_solver import CSolverAdapter

            settings = mpc.MpcSettings()
            return mpc.MpcPolicy(settings, variant=v, solver=CSolverAdapter(settings), perception=perception)
        return mpc.MpcPolicy(variant=v, perception=perception)

    def settings(cell: Cell) -> dict:  # building the QP takes a second: state what it would hold
        from mpc import MpcSettings

        return {"settings": _plain(dataclasses.asdict(MpcSettings())), "solver": solver, "perception": perception,
                "variant": variant or _MPC_FOR_THESIS.get(_thesis_variant(cell), "full")}

    pk = ("policy", "mpc") + (("codegen",) if solver == "c" else ())
    what = f"{variant} variant" if variant else "the variant matching the thesis's policy"
    extra = (", embedded C solver" if solver == "c" else "") + (", prose perception" if perception != "as_flown" else "")
    return PolicyEntry(build, pk, f"the PoC-histogram MPC, {what}" + extra, settings=settings)


for _v in ("search", "focus", "avoid", "full"):
    register_policy(_v, _heuristic(_v))
    register_policy(_v + WRITTEN, _heuristic(_v, "as_written"))
register_policy("mpc", _mpc(None))
for _v in ("full", "avoid", "focus"):
    register_policy(f"mpc-{_v}", _mpc(_v))
register_policy("mpc-c", _mpc(None, solver="c"))
register_policy("mpc" + WRITTEN, _mpc(None, perception="as_written"))


def _thesis_c() -> PolicyEntry:
    def build(cell: Cell):
        from codegen.step import CStepPolicy
        from policy import HeuristicSettings

        s = HeuristicSettings.as_flown()
        if "yaw_rate_deg" in cell.params:
            s = dataclasses.replace(s, search_yaw_rate=math.radians(float(cell.params["yaw_rate_deg"])))
        return CStepPolicy(s, _thesis_variant(cell))

    return PolicyEntry(build, ("policy", "codegen"), "the thesis's heuristic as flown, the whole step in C "
                       "(codegen/c/step through ctypes), the variant the thesis ran per protocol")


register_policy("thesis-c", _thesis_c())


def _mpc_c_step() -> PolicyEntry:
    def build(cell: Cell):
        import mpc
        from codegen.step import CMpcStepPolicy

        return CMpcStepPolicy(mpc.MpcSettings(), _MPC_FOR_THESIS.get(_thesis_variant(cell), "full"))

    return PolicyEntry(build, ("policy", "mpc", "codegen"), "the PoC-histogram MPC, the whole step in C "
                       "(as-flown perception, packing and the generated solver; codegen/c/step through ctypes), "
                       "the variant matching the thesis's policy")


register_policy("mpc-c-step", _mpc_c_step())
