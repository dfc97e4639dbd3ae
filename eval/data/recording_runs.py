"""Which recorded runs play which role in the checks on the real recordings.

A *role* is what a check needs a run for: ``approach`` (straight approaches
to the Vicon-tracked panel: geometry, range model, sensor fit), ``rotate``
(yaw in place near the panel: a static scene, so every moving-object
detection is false), ``object`` (free flights among static obstacles) and
``person`` (a person moving in front of the drone). Nothing here names a
run: the defaults come from the data folder itself, by its group folders,
its ``runs.csv`` descriptions and the Vicon bodies each run carries, so a
folder holding other runs (or a subset) works as it is. Runs asked for but
absent, or unfit for their role, are reported in one line and left out.
"""
from __future__ import annotations

import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

ROLES = ("approach", "rotate", "object", "person")
#: A run whose runs.csv description matches this has a person in view.
PERSON_WORDS = re.compile(r"\b(human|person|people|pedestrian)s?\b", re.IGNORECASE)
#: Roles whose checks need Vicon bodies, and which.
NEEDS_VICON = {"approach": ("Drone", "Surface"), "rotate": ("Drone", "Surface"), "person": ("Drone",)}


@dataclass
class Runs:
    """The resolved run lists of one data folder.

    Attributes
    ----------
    root : pathlib.Path
        The recordings folder.
    approach, rotate, object, person : list of str
        Runs per role, each present in ``root`` (see the module docstring).
    notes : list of str
        One line per run left out, saying why.
    """

    root: Path
    approach: list[str] = field(default_factory=list)
    rotate: list[str] = field(default_factory=list)
    object: list[str] = field(default_factory=list)
    person: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def role(self, name: str) -> list[str]:
        """The runs of role ``name``."""
        return getattr(self, name)


def parse_list(text: str | None) -> list[str] | None:
    """``"A0,A1"`` -> ``["A0", "A1"]``; None stays None (use the default);
    an empty string is an empty list (the role left out on purpose)."""
    if text is None:
        return None
    return [x.strip() for x in text.split(",") if x.strip()]


def _vicon_bodies(root: Path, name: str) -> set[str]:
    from catchme.eval.data.recordings import _run_dir, read_vicon

    v = read_vicon(_run_dir(name, root) / "state_Vicon.csv")
    return set(v) if v else set()


def _vicon_why(root: Path, name: str, need) -> str:
    """Why run ``name`` lacks the Vicon bodies ``need``: no file, an empty one, or other bodies."""
    from catchme.eval.data.recordings import _run_dir

    path = _run_dir(name, root) / "state_Vicon.csv"
    if not path.is_file():
        return f"it has no {path.name} (its checks need the Vicon bodies {'/'.join(need)})"
    have = _vicon_bodies(root, name)
    if not have:
        return f"its {path.name} holds no samples (an empty motion-capture file; its checks need {'/'.join(need)})"
    return f"its {path.name} has the bodies {', '.join(sorted(have))}, not {'/'.join(sorted(set(need) - have))}"


def default_roles(root) -> dict[str, list[str]]:
    """The default run list of every role, from what the folder holds.

    ``person``: runs whose ``runs.csv`` description mentions a person
    (:data:`PERSON_WORDS`); ``approach``, ``rotate``, ``object``: the runs
    of the ``Approach``, ``Rotate`` and ``Object`` group folders, the person
    runs excepted. Vicon needs are checked later, by :func:`resolve`.
    """
    from catchme.eval.data.recordings import _group_of, list_runs, run_table

    present = list_runs(root)
    table = run_table(root)
    person = [n for n in present if PERSON_WORDS.search(table.get(n, {}).get("description", ""))]
    by_group = {g: [n for n in present if _group_of(n) == g and n not in person]
                for g in ("Approach", "Rotate", "Object")}
    return {"approach": by_group["Approach"], "rotate": by_group["Rotate"],
            "object": by_group["Object"], "person": person}


def resolve(root, asked: dict[str, list[str] | None], vicon_roles=NEEDS_VICON) -> Runs:
    """Check the asked run lists against the folder; fill in the defaults.

    Parameters
    ----------
    root : path-like
        Recordings folder.
    asked : dict of str to list of str or None
        Role -> runs asked for; None or a missing role means the default.
    vicon_roles : dict
        Role -> Vicon bodies its checks need; a run without them is left out
        of that role with a note. ``{}`` checks nothing.

    Returns
    -------
    Runs
    """
    from catchme.eval.data.recordings import list_runs

    root = Path(root)
    present = set(list_runs(root))
    defaults = default_roles(root)
    out = Runs(root=root)
    for role in ROLES:
        want = asked.get(role)
        names = defaults[role] if want is None else list(dict.fromkeys(want))
        missing = [n for n in names if n not in present]
        if missing:
            out.notes.append(f"{role} runs not in {root}: {', '.join(missing)}; going on without them")
        names = [n for n in names if n in present]
        need = vicon_roles.get(role, ())
        if need:
            lacking = [n for n in names if not set(need) <= _vicon_bodies(root, n)]
            for n in lacking:
                out.notes.append(f"{role} run {n} left out of that role: {_vicon_why(root, n, need)}")
            names = [n for n in names if n not in lacking]
        setattr(out, role, names)
    return out


def report_notes(runs: Runs, prog: str, stream=None) -> None:
    """Print each note of ``runs`` as one line ``PROG: note`` (stderr)."""
    stream = stream or sys.stderr
    for note in runs.notes:
        print(f"{prog}: {note}", file=stream)


def add_arguments(parser, roles=ROLES) -> None:
    """Add ``--data DIR`` and one ``--ROLE LIST`` option per role to ``parser``."""
    helps = {
        "approach": "approach runs with Vicon Drone and Surface (default: the Approach group's)",
        "rotate": "rotate-in-place runs, a static scene (default: the Rotate group's)",
        "object": "free flights among static obstacles (default: the Object group's, person runs excepted)",
        "person": "runs with a person moving in front (default: runs.csv descriptions naming one)",
    }
    parser.add_argument("--data", metavar="DIR", default=None,
                        help="recordings folder (default: $CATCHME_DATA or ../shared/data/matrix-tof-flights)")
    for role in roles:
        parser.add_argument(f"--{role}", metavar="RUNS", default=None,
                            help=helps[role] + "; comma-separated, '' for none")


def from_args(args, prog: str, roles=ROLES, vicon_roles=NEEDS_VICON) -> Runs:
    """The folder and runs an ``add_arguments`` parser asked for.

    Raises
    ------
    catchme.eval.errors.UserError
        The folder is missing, or no run of any role is left.
    """
    from catchme.eval.errors import UserError
    from catchme.eval.data.recordings import data_root

    root = Path(args.data) if args.data else data_root()
    if root is None or not root.is_dir():
        where = args.data or "$CATCHME_DATA or ../shared/data/matrix-tof-flights"
        raise UserError(f"recordings folder {where} not found; pass --data DIR (a folder with "
                        "Approach/, Rotate/, Object/ run folders)")
    runs = resolve(root, {r: parse_list(getattr(args, r, None)) for r in roles}, vicon_roles)
    for r in ROLES:
        if r not in roles:
            setattr(runs, r, [])
    report_notes(runs, prog)
    if not any(runs.role(r) for r in roles):
        raise UserError(f"no runs left to check in {root}; name runs present there "
                        f"(--{' / --'.join(roles)})")
    return runs
