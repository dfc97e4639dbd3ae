"""The mistakes a new user makes, run as commands: a table of command, exit
code and message (issue 24).

Each case is one ``catchme`` command line with the Why bullet of issue 24 it
belongs to; the fixtures it needs (a small room, a results folder, a corrupt
chunk, broken plug-ins from tests/plugin_broken.py, bad scenario files) are
made once in a scratch folder. Run it against any checkout to get the table
before and after a change::

    scripts/mistakes --root /path/to/checkout/parent --out table.md

``--root`` is what goes on PYTHONPATH so that ``import catchme`` is that
checkout (default: this file's repository). tests/test_mistakes.py runs the
same cases in-process and checks each against what it must say.
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent

ROOM = """\
name = "myroom"
description = "a 5 x 4 m room, one chaser"
variant = "avoid"
duration = 3.0

[room]
rectangle = [0.0, 0.0, 5.0, 4.0]
{room_extra}
[drone]
start = {drone}

{people}
"""
CHASER = '[[people]]\nbehaviour = "chase"\nstart = {start}\nt_start = 0.5\n'
L_WALLS = ("walls = [[0.0, 0.0, 5.0, 0.0], [5.0, 0.0, 5.0, 2.0], [5.0, 2.0, 2.0, 2.0], "
           "[2.0, 2.0, 2.0, 4.0], [2.0, 4.0, 0.0, 4.0], [0.0, 4.0, 0.0, 0.0]]\n")


def room(drone="[2.5, 2.0]", person="[0.5, 0.5]", room_extra="", people=None, name="myroom",
         rect=True) -> str:
    """A scenario file's text: ``ROOM`` with its blanks filled."""
    text = ROOM.format(room_extra=room_extra, drone=drone,
                       people=CHASER.format(start=person) if people is None else people)
    text = text.replace('name = "myroom"', f'name = "{name}"')
    return text if rect else text.replace("rectangle = [0.0, 0.0, 5.0, 4.0]\n", "")


#: Scenario files of the fixtures: name -> text.
SCENARIOS = {
    "myroom.toml": room(),
    "drone-in-box.toml": room(room_extra="[[room.boxes]]\ncentre = [2.5, 2.0]\nsize = [0.6, 0.6, 2.0]\n"),
    "drone-on-wall.toml": room(drone="[0.03, 2.0]"),
    "drone-outside-l.toml": room(drone="[4.0, 3.5]", person="[0.5, 0.5]", room_extra=L_WALLS, rect=False),
    "person-on-drone.toml": room(person="[2.6, 2.0]"),
    "person-outside.toml": room(person="[7.0, 2.0]"),
    "person-in-box.toml": room(room_extra="[[room.boxes]]\ncentre = [1.0, 1.0]\nsize = [0.6, 0.6, 2.0]\n",
                               person="[1.0, 1.0]"),
    "replay-outside.toml": room(people='[[people]]\nbehaviour = "replay"\ntrack = "track.csv"\n'),
    "circle-outside.toml": room(people='[[people]]\nbehaviour = "circle"\ncircle_radius = 3.0\n'),
    "no-people.toml": room(people=""),
}
TRACK = "t,x,y\n0.0,0.5,0.5\n1.0,3.0,0.5\n2.0,8.0,0.5\n"

OWN = ("reproduce --scenario {w}/myroom.toml --policy thesis --policy mine=plugin_policies:Hover "
       "--runs 2 --workers 1 --out {w}/own")
TOY = "reproduce --episode toy --protocol detection --runs 3 --workers 1 --json --out {w}/toy"


def _plug(name):
    return (f"reproduce --scenario {{w}}/myroom.toml --policy x=plugin_broken:{name} --runs 2 --workers 1 "
            f"--out {{w}}/p-{name}")


#: (Why bullet of issue 24, command with {w} for the scratch folder, fixtures it needs).
CASES = [
    ("compare", "compare {w}/own", ("own",)),
    ("compare", "compare {w}/own --a thesis --b mine", ("own",)),
    ("compare", "compare {w}/own --a avoid --b mine", ("own",)),
    ("compare", "compare {w}/own --a thesis --b nope", ("own",)),
    ("compare", "compare {w}/own --a thesis --b mine --per-cell myroom", ("own",)),
    ("compare", "compare {w}/own --a mine --b mine", ("own",)),
    ("compare", "compare {w}/nowhere", ()),
    ("compare", "compare {w}/toy", ("toy",)),
    ("plug-in", _plug("NoStep"), ()),
    ("plug-in", _plug("NeedsArg"), ()),
    ("plug-in", _plug("FailsToBuild"), ()),
    ("plug-in", _plug("RaisesAtOnce"), ()),
    ("plug-in", _plug("RaisesMidRun"), ()),
    ("plug-in", _plug("NanCommand"), ()),
    ("plug-in", _plug("InfCommand"), ()),
    ("plug-in", _plug("TupleCommand"), ()),
    ("plug-in", _plug("TextCommand"), ()),
    ("plug-in", _plug("NOT_A_CLASS"), ()),
    ("plug-in", _plug("Missing"), ()),
    ("plug-in", "reproduce --scenario {w}/myroom.toml --policy x=no_such_module:P --runs 1 --out {w}/p", ()),
    ("scenario", "reproduce --scenario {w}/drone-in-box.toml --runs 1 --workers 1 --out {w}/s", ()),
    ("scenario", "reproduce --scenario {w}/drone-on-wall.toml --runs 1 --workers 1 --out {w}/s", ()),
    ("scenario", "reproduce --scenario {w}/drone-outside-l.toml --runs 1 --workers 1 --out {w}/s", ()),
    ("scenario", "reproduce --scenario {w}/person-on-drone.toml --runs 1 --workers 1 --out {w}/s", ()),
    ("scenario", "reproduce --scenario {w}/person-outside.toml --runs 1 --workers 1 --out {w}/s", ()),
    ("scenario", "reproduce --scenario {w}/person-in-box.toml --runs 1 --workers 1 --out {w}/s", ()),
    ("scenario", "reproduce --scenario {w}/replay-outside.toml --runs 1 --workers 1 --out {w}/s", ()),
    ("scenario", "reproduce --scenario {w}/circle-outside.toml --runs 1 --workers 1 --out {w}/s", ()),
    ("scenario", "reproduce --scenario {w}/no-people.toml --runs 1 --workers 1 --out {w}/s", ()),
    ("scenario", "sim --scenario {w}/drone-in-box.toml --duration 1 --out {w}/sim", ()),
    ("bounds", "reproduce --scenario {w}/myroom.toml --runs 1000000000 --workers 1 --out {w}/big", ()),
    ("bounds", "reproduce --protocol all --runs 100000 --workers 1 --out {w}/big2", ()),
    ("bounds", "sim --duration 1e9 --out {w}/simlong", ()),
    ("bounds", "demo --duration 1e9", ()),
    ("bounds", "codegen --out /proc/catchme-c", ()),
    ("bounds", "reproduce --episode toy --protocol detection --runs 2 --out /proc/catchme-r", ()),
    ("bounds", "compare {w}/own --a thesis --b mine --json /proc/catchme.json", ("own",)),
    ("bounds", "report {w}/toy --out /proc/catchme-report", ("toy",)),
    ("bounds", "codegen bench --json /proc/catchme-bench.json", ()),
    ("bounds", "report {w}/corrupt", ("corrupt",)),
    ("bounds", TOY.replace("{w}/toy", "{w}/corrupt2"), ("corrupt2",)),
    ("recordings", "recordings check --data {w}/rec", ("rec",)),
    ("recordings", "recordings perception --data {w}/rec", ("rec",)),
]

TIMEOUT = 60.0
#: Seconds given to the commands that ask for the impossible: an answer must come at once.
SHORT = 20.0


def _run(argv: list[str], cwd: Path, root: str, timeout: float = TIMEOUT) -> tuple[int | str, str, str]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([root, str(HERE)]), "MPLBACKEND": "Agg"}
    try:
        p = subprocess.run([sys.executable, "-m", "catchme.eval.cli", *argv], cwd=cwd, env=env,
                           capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return "timeout", "", f"(no answer in {timeout:.0f} s)"
    return p.returncode, p.stdout, p.stderr


def _fixture(name: str, w: Path, root: str, made: set) -> None:
    if name in made:
        return
    made.add(name)
    if name == "own":
        _run(OWN.format(w=w).split(), w, root, timeout=600)
    elif name == "toy":
        _run(TOY.format(w=w).split(), w, root)
    elif name in ("corrupt", "corrupt2"):
        _run(TOY.replace("{w}/toy", f"{{w}}/{name}").format(w=w).split(), w, root)
        chunk = sorted((w / name / "results" / "chunks").glob("*.parquet"))[0]
        chunk.write_bytes(chunk.read_bytes()[:-20] + b"\0" * 20)  # same size, wrong bytes
    elif name == "rec":
        src = Path(os.environ.get("CATCHME_SHARED", REPO.parent / "shared")) / "data" / "matrix-tof-flights"
        for run in ("A0", "R0"):
            group = {"A": "Approach", "R": "Rotate"}[run[0]]
            if not (src / group / run).is_dir():
                continue
            dst = w / "rec" / group / run
            shutil.copytree(src / group / run, dst)
            for f in dst.iterdir():
                f.chmod(0o644)
            if run == "A0":  # an empty motion-capture file: header only
                head = (dst / "state_Vicon.csv").read_text().splitlines()[0]
                (dst / "state_Vicon.csv").write_text(head + "\n")
        if (src / "runs.csv").is_file():
            shutil.copy(src / "runs.csv", w / "rec" / "runs.csv")


def message(code, out: str, err: str) -> str:
    """What the user is told, in one line: the last stderr line (a traceback
    marked as such), else the first line of stdout."""
    lines = [x for x in err.splitlines() if x.strip() and not x.startswith(("episodes:", "\r"))]
    if "Traceback (most recent call last)" in err:
        return f"TRACEBACK ({len(err.splitlines())} lines): {lines[-1].strip()}"
    if lines:
        return " / ".join(x.strip() for x in lines[-3:])
    first = next((x for x in out.splitlines() if x.strip()), "")
    return f"(stdout) {first.strip()}" if first else "(nothing said)"


def table(root: str, cases=CASES, work: Path | None = None) -> list[tuple[str, str, object, str]]:
    """Run ``cases`` against the checkout on ``root``; rows (bullet, command, exit code, message)."""
    w = Path(work or tempfile.mkdtemp(prefix="catchme-mistakes-"))
    for name, text in SCENARIOS.items():
        (w / name).write_text(text)
    (w / "track.csv").write_text(TRACK)
    made: set = set()
    rows = []
    for bullet, cmd, fixtures in cases:
        for f in fixtures:
            _fixture(f, w, root, made)
        code, out, err = _run(cmd.format(w=w).split(), w, root, SHORT if bullet == "bounds" else TIMEOUT)
        rows.append((bullet, "catchme " + cmd.replace("{w}/", ""), code, message(code, out, err)))
    return rows


def markdown(rows) -> str:
    """The rows as a Markdown table."""
    out = ["| bullet | command | exit | message |", "|---|---|---|---|"]
    for bullet, cmd, code, msg in rows:
        msg = textwrap.shorten(msg, 300, placeholder=" ...").replace("|", "\\|")
        out.append(f"| {bullet} | `{cmd}` | {code} | {msg} |")
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--root", default=str(REPO.parent), help="PYTHONPATH entry holding the catchme to try")
    ap.add_argument("--out", type=Path, help="write the Markdown table here (default: print it)")
    ap.add_argument("--only", help="only the cases of this bullet")
    args = ap.parse_args(argv)
    cases = [c for c in CASES if args.only in (None, c[0])]
    md = markdown(table(args.root, cases))
    if args.out:
        args.out.write_text(md)
    else:
        print(md)
    return 0

