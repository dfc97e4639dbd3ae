"""Settings made of parts, as do-mpc keeps model, cost and solver settings
apart: one frozen dataclass per concern (a *part*), and a top-level settings
class that holds the parts, accepts a dict for any of them and changes them
with :meth:`Grouped.replace`. :class:`catchme.policy.HeuristicSettings` and
:class:`catchme.mpc.MpcSettings` are both built on it (policy depends on
nothing of ours, so the machinery lives here)."""
from __future__ import annotations

import dataclasses
import enum
from dataclasses import asdict, fields
from typing import ClassVar


def part_fields(part) -> dict:
    """``{field: value}`` of a part."""
    return {f.name: getattr(part, f.name) for f in fields(part)}


def make_part(cls, where: str, values: dict):
    """``cls(**values)``, refusing a field ``cls`` does not have (the message
    names ``where``, e.g. ``HeuristicSettings.focus``)."""
    names = {f.name for f in fields(cls)}
    unknown = sorted(set(values) - names)
    if unknown:
        raise ValueError(f"{where}: no field {unknown[0]!r}")
    return cls(**values)


def plain(x):
    """Nested plain form: dicts kept, tuples and lists as lists, enums as their values."""
    if isinstance(x, dict):
        return {k: plain(v) for k, v in x.items()}
    if isinstance(x, (tuple, list)):
        return [plain(v) for v in x]
    return x.value if isinstance(x, enum.Enum) else x


class Grouped:
    """Mixin of a frozen settings dataclass made of parts.

    A subclass names its parts in ``PARTS`` (``{field: part class}``) and its
    other fields in ``TOP``; its ``__post_init__`` calls :meth:`_take_parts`.
    """

    PARTS: ClassVar[dict] = {}
    TOP: ClassVar[tuple] = ()

    def _take_parts(self) -> None:
        """Turn a dict given for a part into the part; refuse anything else."""
        me = type(self).__name__
        for name, cls in self.PARTS.items():
            v = getattr(self, name)
            if isinstance(v, dict):
                object.__setattr__(self, name, make_part(cls, f"{me}.{name}", v))
            elif not isinstance(v, cls):
                raise TypeError(f"{me}.{name}: a {cls.__name__} or a dict, got {type(v).__name__}")

    def replace(self, **changes):
        """A copy with some fields changed.

        Parameters
        ----------
        **changes
            ``part={"field": value, ...}`` changes those fields of a part
            (the others kept); ``part=PartSettings(...)`` replaces it whole;
            a top-level field (``TOP``) by name.

        Examples
        --------
        >>> from catchme.policy import HeuristicSettings
        >>> HeuristicSettings().replace(focus={"kp": 5.0}).focus.kp
        5.0
        """
        me = type(self).__name__
        new = {}
        for name, v in changes.items():
            if name in self.PARTS and isinstance(v, dict):
                new[name] = make_part(self.PARTS[name], f"{me}.{name}", {**part_fields(getattr(self, name)), **v})
            elif name in self.PARTS or name in self.TOP:
                new[name] = v
            else:
                raise ValueError(f"{me}: no part or field {name!r} (parts: {', '.join(self.PARTS)})")
        return dataclasses.replace(self, **new)

    def to_dict(self) -> dict:
        """Nested plain-dict form (tuples as lists, enums as their values), for logs and settings hashes."""
        return plain(asdict(self))
