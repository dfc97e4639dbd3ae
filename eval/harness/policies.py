"""The policies a sweep can fly, by name: a registry of factories.

A policy is anything with ``step(frames, yaw, t) -> Command`` (``reset()`` and
``diagnostics()`` are used when present). The harness builds a fresh one per
run from its cell, so no state leaks between runs. Shipped names:

``search``, ``focus``, ``avoid``, ``full``
    ``catchme.policy.HeuristicPolicy`` in that variant with the settings of the C app
    as flown (``HeuristicSettings.as_flown()``; detection's ``yaw_rate_deg``
    sets the SEARCH rotation);
``search-written``, ``focus-written``, ``avoid-written``, ``full-written``
    the same with the reading of the thesis's prose (``as_written()``);
``search-python``, ``focus-python``, ``avoid-python``, ``full-python``
    the same with the Python controller's reading (``as_python_controller()``),
    the reading the focus protocol's ``thesis`` flies (its ``reading``);
``mpc-full``, ``mpc-avoid``, ``mpc-focus``
    ``catchme.mpc.MpcPolicy`` in that variant; ``mpc`` picks the variant nearest the
    thesis's policy of the protocol (``cell.variant``). Their perception and
    decision stages are those of the reading the ``thesis`` label flies in
    the protocol (its ``reading``: the C app as flown, the Python
    controller's in the focus protocol), like for like with the heuristic's
    above;
``mpc-c``
    ``mpc`` with the generated embedded C solver (``codegen``), passed in,
    and the as-flown perception in every protocol (the C step's, so it pairs
    with ``mpc-c-step``);
``mpc-written``
    ``mpc`` with the prose reading's perception (``perception="as_written"``).
``thesis-c``
    the ``thesis`` label's policy of each protocol (its variant, in its
    ``reading``), the whole step in C (``catchme.codegen.step.CStepPolicy``:
    codegen/c/step built for the host; float32 where the Python controller's
    reading computes in float64).
``mpc-c-step``
    ``mpc-c``'s variant, the whole step in C with the MPC back-end
    (``catchme.codegen.step.CMpcStepPolicy``).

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

from catchme.eval.registry import Registry, import_ref
from catchme.eval.sources import source_files

from .protocols import Cell


@dataclass(frozen=True)
class PolicyEntry:
    """How to build one named policy.

    Attributes
    ----------
    build : callable
        ``build(cell) -> policy``: a fresh controller for one run of ``cell``.
    modules : tuple of str
        Our modules the built policy starts from (``catchme.policy.heuristic``);
        the bytes of their import closure
        (:func:`catchme.eval.sources.executed_files`) and of ``build``'s own
        file are part of every row's tree.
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
    modules: tuple[str, ...] = ()
    description: str = ""
    sources: tuple[str, ...] = ()
    settings: Callable[[Cell], dict] | None = None

    def settings_for(self, cell: Cell) -> dict:
        """The settings of ``cell``'s policy (see ``settings``)."""
        return self.settings(cell) if self.settings is not None else settings_of(self.build(cell))


def _check(obj, name):
    return as_entry(obj)


POLICIES = Registry("policy", "catchme.policies", check=_check)


def register_policy(name: str, entry: PolicyEntry | type | Callable, *, replace: bool = False) -> PolicyEntry:
    """Register a policy under ``name``.

    Parameters
    ----------
    name : str
        The label used with ``--policy`` and in result rows.
    entry : PolicyEntry, class or callable
        A :class:`PolicyEntry`, or a class (or any zero-argument callable)
        returning a fresh policy; its package's sources join the tree; or a
        ``"module:Attr"`` string naming one, imported when first used.
    replace : bool
        Allow replacing an existing name.
    """
    return POLICIES.register(name, entry, replace=replace)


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
    return POLICIES.get(cell.policy)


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


#: The shipped names, each a ``"module:Attr"`` of :mod:`catchme.eval.harness.builders`.
SHIPPED = {name: f"catchme.eval.harness.builders:{name.replace('-', '_')}" for name in (
    "search", "focus", "avoid", "full", "search-written", "focus-written", "avoid-written", "full-written",
    "search-python", "focus-python", "avoid-python", "full-python",
    "mpc", "mpc-full", "mpc-avoid", "mpc-focus", "mpc-c", "mpc-written", "mpc-rows", "thesis-c", "mpc-c-step")}
for _name, _ref in SHIPPED.items():
    register_policy(_name, _ref)
