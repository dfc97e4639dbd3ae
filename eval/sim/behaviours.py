"""The person-behaviour registry: what ``[[people]] behaviour = ...`` names.

A behaviour is a class (normally a subclass of :class:`catchme.eval.sim.people.Person`)
with

- ``OPTIONS``: ``{option: kind}``, the scenario fields it reads; kinds in
  :data:`OPTION_KINDS`;
- ``DEFAULTS``: ``{option: value}``; an option without a default is required;
- ``build(options, params, scenario, rng, shared)``, a classmethod returning
  one person for one run. ``options`` holds every option (defaults filled in,
  ranges as ``(low, high)``), ``params`` the person's
  :class:`~catchme.eval.sim.people.PersonParams`, ``rng`` the run's people generator
  (draw from it, never from elsewhere, so a seed fixes the run), ``shared`` a
  dict that lives for one run's build (what several people share, e.g. the
  chasers' path planner);
- optionally ``check_options(options)``, a classmethod called when the
  scenario is loaded; a ``ValueError`` it raises becomes the scenario's
  one-line error (e.g. a bad track file of ``replay``).

The shipped behaviours are registered here by ``"module:Class"`` string
(:data:`SHIPPED`), so this module imports none of them; a plug-in registers
its own with :func:`register_behaviour`.
Installed plug-ins use the entry point group :data:`ENTRY_POINT_GROUP`; a
scenario file may also name any importable class as ``"module:Class"``.
"""
from __future__ import annotations

from catchme.eval.registry import Registry, RegistryError

ENTRY_POINT_GROUP = "catchme.behaviours"
#: Option kinds: "num" a number >= 0; "real" any finite number; "range" a
#: number or [low, high] (drawn per run by the behaviour); "vec2" [x, y]; "bool";
#: "path" a file name, relative ones taken from the scenario file's folder
#: (the behaviour gets it absolute); "text" a string (a mode's name: the
#: behaviour's ``check_options`` says which).
OPTION_KINDS = ("num", "real", "range", "vec2", "bool", "path", "text")
#: Person fields every behaviour has (PersonParams; turn rate in degrees in files).
BODY_FIELDS = ("radius", "height", "accel", "turn_rate_deg", "reaction")



def _check(cls, name):
    return check_behaviour(cls, name)


BEHAVIOURS = Registry("person behaviour", ENTRY_POINT_GROUP, check=_check)


def check_behaviour(cls, name: str = ""):
    """Raise ``TypeError`` unless ``cls`` declares valid options and a ``build``."""
    who = name or getattr(cls, "__qualname__", repr(cls))
    opts = getattr(cls, "OPTIONS", None)
    defaults = getattr(cls, "DEFAULTS", {})
    if not isinstance(opts, dict) or not isinstance(defaults, dict):
        raise TypeError(f"person behaviour {who}: needs OPTIONS and DEFAULTS dicts")
    bad = {k: v for k, v in opts.items() if v not in OPTION_KINDS}
    if bad:
        raise TypeError(f"person behaviour {who}: option kinds {bad} not in {', '.join(OPTION_KINDS)}")
    clash = sorted(set(opts) & {"behaviour", *BODY_FIELDS})
    if clash:
        raise TypeError(f"person behaviour {who}: options {clash} are reserved for every person")
    extra = sorted(set(defaults) - set(opts))
    if extra:
        raise TypeError(f"person behaviour {who}: DEFAULTS {extra} are not in OPTIONS")
    if not callable(getattr(cls, "build", None)):
        raise TypeError(f"person behaviour {who}: needs a build(options, params, scenario, rng, "
                        "shared) classmethod")
    return cls


def register_behaviour(name: str, cls, *, replace: bool = False):
    """Register a person behaviour class under ``name``; returns ``cls``.

    Parameters
    ----------
    name : str
        What ``behaviour = "..."`` says in a scenario file.
    cls : type
        See the module docstring for what it declares.
    replace : bool
        Allow taking over a registered name.

    Raises
    ------
    TypeError
        ``cls`` lacks valid ``OPTIONS``/``DEFAULTS``/``build``.
    ValueError
        ``name`` is taken (and not ``replace``) or malformed.
    """
    return BEHAVIOURS.register(name, cls, replace=replace)


def behaviour_class(ref: str):
    """The class a scenario's ``behaviour`` string names (a name or ``module:Class``).

    Raises
    ------
    catchme.eval.registry.RegistryError
        Unknown name (the message lists the registered ones) or failed import.
    """
    cls = BEHAVIOURS.resolve(ref)
    try:
        return check_behaviour(cls, ref)
    except TypeError as e:
        raise RegistryError(str(e)) from None


def is_shipped(cls) -> bool:
    """True for behaviours defined in this package (part of the runs' executed
    sources already)."""
    return getattr(cls, "__module__", "").startswith("catchme.eval.sim.")


#: The shipped behaviours: ``chase``, ``approach`` and ``circle`` (scripted
#: people), ``replay`` (a recorded track) and ``lead-chase`` (the walls rooms'
#: aim-leading pursuer).
SHIPPED = {
    "chase": "catchme.eval.sim.people:Chaser",
    "approach": "catchme.eval.sim.people:Approach",
    "circle": "catchme.eval.sim.people:Circle",
    "replay": "catchme.eval.sim.replay:Replay",
    "lead-chase": "catchme.eval.sim.lead:LeadChaser",
}
for _name, _ref in SHIPPED.items():
    BEHAVIOURS.register(_name, _ref)
