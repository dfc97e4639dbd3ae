"""Named, pluggable things: person behaviours, protocols, policies.

A :class:`Registry` maps names to objects. The shipped objects are registered
with :meth:`Registry.register`, as ``"module:Attr"`` strings imported on first
use (as gymnasium's registration is: a registry is a leaf module that imports
none of what it names); installed plug-ins add theirs through an
entry point group (``[project.entry-points."GROUP"] name = "module:Attr"``),
read on the first lookup; and a reference ``"module:Attr"`` names an object
in any importable module without registering it. Importing this module is
cheap (no numpy): the CLI's ``--help`` goes through it.
"""
from __future__ import annotations

import importlib
import warnings

from catchme.eval.errors import UserError


class RegistryError(UserError, LookupError):
    """A name or ``module:Attr`` reference that cannot be looked up."""


class UnknownNameError(RegistryError, KeyError):
    """No object registered under the name; the message lists the known ones."""

    def __str__(self):  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class LoadError(RegistryError):
    """A ``module:Attr`` reference or a plug-in that failed to import."""


def _one_line(e: BaseException) -> str:
    msg = " ".join(str(e).split())
    return f"{type(e).__name__}: {msg}" if msg else type(e).__name__


def import_ref(ref: str):
    """The object a ``"module:Attr"`` reference names (``Attr`` may be dotted).

    Raises
    ------
    LoadError
        One line naming ``ref``: malformed, module not importable (or raising
        while imported), or no such attribute.
    """
    mod, sep, attr = ref.partition(":")
    if not sep or not mod or not attr:
        raise LoadError(f"{ref}: expected \"module:Attr\"")
    try:
        obj = importlib.import_module(mod)
    except ModuleNotFoundError as e:
        if e.name and mod.split(".")[0] == e.name.split(".")[0]:
            raise LoadError(f"{ref}: no module named {e.name!r} "
                            "(install it or put its folder on PYTHONPATH)") from None
        raise LoadError(f"{ref}: importing {mod} failed: {_one_line(e)}") from None
    except Exception as e:  # a plug-in's own bug must not become a traceback here
        raise LoadError(f"{ref}: importing {mod} failed: {_one_line(e)}") from None
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise LoadError(f"{ref}: {mod} has no attribute {attr!r}") from None
    return obj


class _Ref(str):
    """A registered ``"module:Attr"`` string, imported on first lookup."""


class Registry:
    """Objects of one kind by name, plus the entry points of installed plug-ins.

    Parameters
    ----------
    kind : str
        What is registered, for messages ("person behaviour").
    entry_point_group : str
        The ``importlib.metadata`` entry point group plug-ins use.

    Notes
    -----
    Names keep their registration order; entry points come after the names
    registered by then. An entry point is imported when its name is first
    looked up, so a broken plug-in only bothers the commands that use it.
    """

    def __init__(self, kind: str, entry_point_group: str, check=None):
        self.kind = kind
        self.check = check  # check(obj, name) -> obj, raises TypeError: what a loaded object must be
        self.group = entry_point_group
        self._objs: dict = {}
        self._pending: dict = {}  # name -> EntryPoint not yet imported
        self._failed: dict = {}  # name -> why its entry point did not load
        self._scanned = False

    def register(self, name: str, obj, *, replace: bool = False):
        """Register ``obj`` under ``name`` and return ``obj``.

        ``obj`` may be a ``"module:Attr"`` string: it is imported (and
        checked) when ``name`` is first looked up.

        Raises
        ------
        ValueError
            ``name`` is empty, contains ":" (kept for ``module:Attr``), or is
            taken and ``replace`` is False.
        """
        if not isinstance(name, str) or not name or ":" in name:
            raise ValueError(f"{self.kind} name {name!r}: expected a non-empty string without ':'")
        # No entry point scan here: registering the shipped objects stays cheap,
        # and an entry point scanned later under a taken name is ignored.
        if not replace and (name in self._objs or name in self._pending or name in self._failed):
            raise ValueError(f"{self.kind} {name!r} is already registered; "
                             "pick another name or pass replace=True")
        self._pending.pop(name, None), self._failed.pop(name, None)
        if isinstance(obj, str):
            mod, sep, attr = obj.partition(":")
            if not (sep and mod and attr):
                raise ValueError(f"{self.kind} {name!r}: {obj!r} is not \"module:Attr\"")
            obj = _Ref(obj)
        elif self.check is not None:
            obj = self.check(obj, name)
        self._objs[name] = obj
        return obj

    def _scan(self):
        """Read the entry point group once (names only; objects load on use)."""
        if self._scanned:
            return
        self._scanned = True
        from importlib.metadata import entry_points
        try:
            eps = entry_points(group=self.group)
        except Exception as e:  # a broken distribution's metadata
            warnings.warn(f"{self.kind} plug-ins ({self.group}) could not be listed: {_one_line(e)}",
                          stacklevel=3)
            return
        for ep in eps:
            if ep.name in self._objs or ep.name in self._pending or ":" in ep.name:
                warnings.warn(f"{self.kind} plug-in {ep.name!r} ({ep.value}) ignored: the name "
                              "is taken or contains ':'", stacklevel=3)
                continue
            self._pending[ep.name] = ep

    def _load(self, name):
        ep = self._pending.pop(name)
        try:
            obj = ep.load()
        except Exception as e:
            self._failed[name] = (f"{self.kind} plug-in {name!r} ({ep.value}, entry point group "
                                  f"{self.group}) failed to load: {_one_line(e)}")
            raise LoadError(self._failed[name]) from None
        self._objs[name] = obj
        return obj

    def get(self, name: str):
        """The object registered as ``name`` (an entry point is imported now).

        Raises
        ------
        UnknownNameError
            Nothing is registered as ``name``; the message lists what is.
        LoadError
            ``name`` is a plug-in whose import failed.
        """
        self._scan()
        if name in self._objs:
            obj = self._objs[name]
            if isinstance(obj, _Ref):
                obj = import_ref(obj)
                if self.check is not None:
                    try:
                        obj = self.check(obj, name)
                    except TypeError as e:
                        raise LoadError(str(e)) from None
                self._objs[name] = obj
            return obj
        if name in self._pending:
            return self._load(name)
        if name in self._failed:
            raise LoadError(self._failed[name])
        raise UnknownNameError(f"unknown {self.kind} {name!r}; known: "
                               f"{', '.join(self.names()) or 'none'} (or \"module:Attr\")")

    def resolve(self, ref: str):
        """A registered name, or a ``"module:Attr"`` reference imported now."""
        if isinstance(ref, str) and ":" in ref:
            return import_ref(ref)
        return self.get(ref)

    def names(self) -> list:
        """Registered names (plug-ins included, not imported), in order."""
        self._scan()
        return [*self._objs, *self._pending, *self._failed]

    def items(self):
        """(name, object) pairs; a plug-in that fails to load is warned about and skipped."""
        out = []
        for name in self.names():
            try:
                out.append((name, self.get(name)))
            except LoadError as e:
                warnings.warn(str(e), stacklevel=2)
        return out

    def __contains__(self, name) -> bool:
        return name in self.names()

    def __iter__(self):
        return iter(self.names())

    def __len__(self) -> int:
        return len(self.names())

    def __repr__(self):
        return f"Registry({self.kind!r}, {self.group!r}: {', '.join(self.names())})"

