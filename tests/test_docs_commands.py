"""Every command the docs tell a reader to run exists, and the cheap ones run.

The commands are read from the hand-written documents (README.md, docs/*.md,
docs/comparison/README.md, docs/history/README.md): the lines of their shell
code blocks (fenced ``` blocks without a language or with sh/bash/console)
and their inline `catchme ...` / `python -m ...` spans. Then, table-driven:

(a) every `catchme` command's subcommand path, options and option choices
    exist in the parser (the parser `catchme SUB --help` prints; no run);
(b) every `python -m MODULE` names an importable module, and every test file
    a `pytest` command names exists;
(c) every path a document links to or mentions (markdown links; `docs/...`,
    `eval/...`, `policy/...`, `mpc/...`, `codegen/...`, `tests/...`,
    `scripts/...`) exists; a `COMMIT:path` (a `git show` of an old tree) is
    not checked; every `catchme.x.y` name in an inline span resolves;
(d) the cheap commands of CHEAP run (a couple of seconds each) and exit 0.

Beside them: the README's command table lists every subcommand and the
README links every document under docs/; `catchme X --help` shows no reST
markup for any X; no subcommand's default output lies under docs/.
"""
from __future__ import annotations

import argparse
import functools
import importlib
import importlib.util
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from catchme.eval.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]


def documents() -> list[Path]:
    """The hand-written documents whose commands are checked (generated reports are not)."""
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")),
            ROOT / "docs/comparison/README.md", ROOT / "docs/history/README.md"]


#: Commands of the docs that finish in a couple of seconds: run by test_cheap_commands_run.
#: Each must appear in a document exactly so (test_cheap_commands_are_the_docs').
CHEAP = (
    "catchme --help",
    "catchme scenarios",
    "catchme demo",
    "catchme demo --variant avoid --speed 2.5",
    "catchme sim --scenario cage --policy hover --duration 10 --no-gif",
)

SHELL_LANGS = {"", "sh", "shell", "bash", "console"}
_FENCE = re.compile(r"^[ \t]*```([\w+-]*)[^\n]*\n(.*?)^[ \t]*```", re.M | re.S)
_INLINE = re.compile(r"(?<!`)`([^`\n]+)`(?!`)")
_RUNNERS = ("catchme", "python", "python3", "pytest")


def _strip_fences(text: str) -> str:
    return _FENCE.sub(lambda m: "\n" * m.group(0).count("\n"), text)


@functools.lru_cache(maxsize=None)
def doc_commands() -> tuple[tuple[str, int, str], ...]:
    """(document, line, command) for every command line of the documents."""
    found = []
    for doc in documents():
        text = doc.read_text()
        name = str(doc.relative_to(ROOT))
        for m in _FENCE.finditer(text):
            if m.group(1).lower() not in SHELL_LANGS:
                continue
            line0 = text[:m.start(2)].count("\n") + 1
            body = m.group(2).replace("\\\n", " ")
            n = line0
            for line in body.split("\n"):
                found += [(name, n, c) for c in _split_shell(line, fenced=True)]
                n += 1
        prose = _strip_fences(text)
        for n, line in enumerate(prose.split("\n"), 1):
            if re.match(r"^ {4,}(\$ )?(catchme|python3?|pytest) ", line):  # an indented code block
                found += [(name, n, c) for c in _split_shell(line, fenced=True)]
                continue
            for m in _INLINE.finditer(line):
                span = m.group(1).replace("\\|", "|").strip()
                if re.match(r"^(catchme|python3? (-P )?-m|python3? \S+\.py|pytest) ", span + " "):
                    found += [(name, n, c) for c in _split_shell(span, fenced=False)]
    return tuple(found)


def _split_shell(line: str, fenced: bool) -> list[str]:
    """The commands of one shell line: prompt and comment dropped, split at && ; and pipes."""
    line = re.sub(r"^\s*\$ ", "", line)
    line = re.sub(r"(^|\s)#.*$", "", line).strip()
    if not line:
        return []
    parts = re.split(r"\s*(?:&&|;|\|\||\s\|\s)\s*", line)
    out = []
    for p in parts:
        p = re.sub(r"^(\w+=\S*\s+)+", "", p.strip())  # VAR=value prefixes
        if p.split(" ", 1)[0] in _RUNNERS:
            out.append(p)
    return out


def _tokens(command: str) -> list[str]:
    try:
        return shlex.split(command)
    except ValueError:
        return command.split()


def _placeholder(token: str) -> bool:
    t = token.strip("[]()")
    return bool(re.fullmatch(r"[A-Z][A-Z0-9_]*(=\S+)?|\.\.\.|.*[<>].*", t))


def _subparsers(p: argparse.ArgumentParser):
    return next((a for a in p._actions if isinstance(a, argparse._SubParsersAction)), None)


def check_catchme(args: list[str], parser: argparse.ArgumentParser | None = None, prog="catchme") -> list[str]:
    """What is wrong with `catchme ARGS` against the parser (empty: nothing)."""
    p = parser or build_parser()
    sub = _subparsers(p)
    positionals = [a for a in p._actions if not a.option_strings and not isinstance(a, argparse._SubParsersAction)]
    errors, pos, i = [], 0, 0
    while i < len(args):
        tok = args[i].strip("[]()")
        i += 1
        if tok in ("", "|", "...") or tok.startswith("$"):
            continue
        if tok.startswith("-"):
            name, eq, value = tok.partition("=")
            action = p._option_string_actions.get(name)
            if action is None:
                errors.append(f"{prog}: no option {name}")
                continue
            if action.nargs == 0:
                continue
            if not eq and i < len(args):
                value, i = args[i].strip("[]()"), i + 1
            if action.choices and value and not _placeholder(value):
                errors += [f"{prog} {name}: {v!r} is not one of {sorted(action.choices)}"
                           for v in value.split("|") if v not in action.choices]
            continue
        if sub is not None:
            if _placeholder(tok):
                return errors
            for alt in tok.split("|"):
                if alt not in sub.choices:
                    errors.append(f"{prog}: no subcommand {alt!r}")
                else:
                    errors += check_catchme(args[i:], sub.choices[alt], f"{prog} {alt}")
            return errors
        if pos < len(positionals):
            action = positionals[pos]
            if action.choices and not _placeholder(tok):
                errors += [f"{prog}: {v!r} is not one of {sorted(action.choices)}"
                           for v in tok.split("|") if v not in action.choices]
            if action.nargs not in ("*", "+", argparse.REMAINDER):
                pos += 1
        elif not _placeholder(tok):
            errors.append(f"{prog}: unexpected argument {tok!r}")
    return errors


def check_python(args: list[str]) -> list[str]:
    """What is wrong with `python ARGS` (a module run, pytest, a script)."""
    args = [a for a in args if a not in ("-P", "-u", "-X")]
    if not args:
        return []
    if args[0] == "-m":
        module = args[1] if len(args) > 1 else ""
        if module == "pytest":
            return check_pytest(args[2:])
        if module == "catchme.eval.cli":
            return check_catchme(args[2:])
        if importlib.util.find_spec(module) is None:
            return [f"python -m {module}: no such module"]
        return []
    if args[0] == "-c":
        return []
    path = args[0]
    return [] if (ROOT / path).exists() else [f"python {path}: no such file"]


def check_pytest(args: list[str]) -> list[str]:
    errors = []
    for a in args:
        if a.startswith("tests/") or a.endswith(".py"):
            file, _, test = a.partition("::")
            if not (ROOT / file).exists():
                errors.append(f"pytest {file}: no such file")
            elif test and not re.search(rf"def {re.escape(test.split('::')[-1])}\b", (ROOT / file).read_text()):
                errors.append(f"pytest {a}: no such test")
    return errors


def check_command(command: str) -> list[str]:
    toks = _tokens(command)
    if toks[0] == "catchme":
        return check_catchme(toks[1:])
    if toks[0] in ("python", "python3"):
        return check_python(toks[1:])
    if toks[0] == "pytest":
        return check_pytest(toks[1:])
    return []


def test_the_docs_have_commands():
    cmds = {c for _, _, c in doc_commands()}
    assert len(cmds) > 40, sorted(cmds)
    assert "catchme reproduce --quick --out out/quick" in cmds


@pytest.mark.parametrize("doc", [str(d.relative_to(ROOT)) for d in documents()])
def test_every_command_of_the_doc_exists(doc):
    """(a) and (b): subcommand paths, options, choices, modules and test files."""
    bad = [f"{d}:{n}: `{c}`: {e}" for d, n, c in doc_commands() if d == doc for e in check_command(c)]
    assert not bad, "\n".join(bad)


def test_the_checker_catches_mistakes():
    assert check_catchme(["reproduce", "--quick", "--out", "x"]) == []
    assert check_catchme(["reproduce", "--quik"])
    assert check_catchme(["codegen", "bench", "--step"]) == []
    assert check_catchme(["codegen", "benchmark"])
    assert check_catchme(["bench", "policy|mpc|sim", "--json", "FILE"]) == []
    assert check_catchme(["bench", "gpu"])
    assert check_catchme(["sim", "--policy", "heuristic|hover|mpc"]) == []
    assert check_catchme(["sim", "--policy", "neural"])
    assert check_catchme(["flights", "probe", "--change", "all", "--rows"]) == []
    assert check_catchme(["fit_people"])
    assert check_python(["-m", "catchme.eval.studies.outcomes"]) == []
    assert check_python(["-m", "eval.sim_cli"])
    assert check_python(["scripts/no_such_script.py"])
    assert _split_shell("cd x && catchme demo  # comment", fenced=True) == ["catchme demo"]


_OLD_IMPORT = re.compile(r"(?:^|[;\n\"']\s*)(?:from|import) (policy|mpc|codegen|eval)\b", re.M)


@pytest.mark.parametrize("doc", [str(d.relative_to(ROOT)) for d in documents()])
def test_python_examples_use_the_catchme_names(doc):
    """Python code blocks and `python -c` commands import catchme.policy, not policy."""
    text = (ROOT / doc).read_text()
    code = [m.group(2) for m in _FENCE.finditer(text) if m.group(1).lower() in ("python", "py", *SHELL_LANGS)]
    bad = [f"{doc}: `{m.group(0).strip()}`" for c in code for m in _OLD_IMPORT.finditer(c)]
    assert not bad, "old import names (the package is catchme): " + "; ".join(bad)


# (c) paths ------------------------------------------------------------------

_LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
_MENTION = re.compile(r"(?<![\w./:~$-])((?:docs|eval|policy|mpc|codegen|tests|scripts)/[\w./*{},+-]*[\w*}/])"
                      r"((?:::\w+\*?)*)")


def _braces(path: str) -> list[str]:
    m = re.search(r"\{([^{}]*)\}", path)
    if not m:
        return [path]
    return [q for alt in m.group(1).split(",") for q in _braces(path[:m.start()] + alt + path[m.end():])]


def _exists(path: Path) -> bool:
    if "*" in str(path):
        return any(path.parent.glob(path.name)) if "*" not in str(path.parent) else any(ROOT.glob(
            str(path.relative_to(ROOT))))
    return path.exists()


def path_errors(doc: Path) -> list[str]:
    text = doc.read_text()
    errors = []
    for n, line in enumerate(text.split("\n"), 1):
        for m in _LINK.finditer(line):
            target = m.group(1).split("#", 1)[0]
            if not target or re.match(r"^[a-z]+:", target):
                continue
            if not (doc.parent / target).exists():
                errors.append(f"{doc.name}:{n}: link {target} does not exist")
        for m in _MENTION.finditer(line):
            raw, names = m.group(1).rstrip("."), m.group(2)
            for p in _braces(raw):
                full = ROOT / p
                if not _exists(full):
                    errors.append(f"{doc.name}:{n}: {p} does not exist")
                elif names and full.is_file():
                    for name in names.strip(":").split("::"):
                        pattern = re.escape(name.rstrip("*")) + (r"" if name.endswith("*") else r"\b")
                        if not re.search(rf"(def|class) {pattern}|^{pattern} =", full.read_text(), re.M):
                            errors.append(f"{doc.name}:{n}: {p}::{name} does not exist")
    return errors


@pytest.mark.parametrize("doc", [str(d.relative_to(ROOT)) for d in documents()])
def test_every_path_the_doc_names_exists(doc):
    """(c): markdown links (relative to the document), repository paths (from the root)."""
    bad = path_errors(ROOT / doc)
    assert not bad, "\n".join(bad)


#: Python names of the package (not the firmware's `catchme.arm` parameters or entry point groups).
_NAME = re.compile(r"(?<![\w.])(catchme\.(?:policy|mpc|codegen|eval)(?:\.\w+)*)")


def _resolves(dotted: str) -> bool:
    parts = dotted.split(".")
    for k in range(len(parts), 0, -1):
        mod = ".".join(parts[:k])
        try:
            obj = importlib.import_module(mod)
        except ImportError:
            continue
        try:
            for attr in parts[k:]:
                obj = getattr(obj, attr)
        except AttributeError:
            return False
        return True
    return False


@pytest.mark.parametrize("doc", [str(d.relative_to(ROOT)) for d in documents()])
def test_every_catchme_name_of_the_doc_resolves(doc):
    """`catchme.x.y` in an inline span or a code block is a module or an attribute of one."""
    text = (ROOT / doc).read_text()
    spans = [m.group(1) for m in _INLINE.finditer(text)] + [m.group(2) for m in _FENCE.finditer(text)]
    names = {n for s in spans for n in _NAME.findall(s)}
    bad = sorted(n for n in names if not _resolves(n))
    assert not bad, f"{doc}: names that do not resolve: {bad}"


# (d) the cheap commands run -------------------------------------------------

def test_cheap_commands_are_the_docs():
    cmds = {c for _, _, c in doc_commands()}
    missing = [c for c in CHEAP if c not in cmds]
    assert not missing, f"CHEAP commands no document gives: {missing}"


@pytest.mark.slow
@pytest.mark.parametrize("command", CHEAP)
def test_cheap_commands_run(command, tmp_path):
    r = subprocess.run([sys.executable, "-m", "catchme.eval.cli", *_tokens(command)[1:]], cwd=tmp_path,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, f"`{command}` exited {r.returncode}:\n{r.stderr[-2000:]}"


# The README, the help texts, the defaults ----------------------------------

def command_paths(parser=None, prefix=("catchme",)):
    """Every command path: subcommands, their subcommands and codegen's actions."""
    p = parser or build_parser()
    sub = _subparsers(p)
    if sub is None:
        return
    for name, sp in sub.choices.items():
        path = (*prefix, name)
        yield path, sp
        yield from command_paths(sp, path)
        for a in sp._actions:
            if not a.option_strings and a.choices and not isinstance(a, argparse._SubParsersAction):
                for c in a.choices:
                    yield (*path, c), sp


def _readme_table() -> str:
    text = (ROOT / "README.md").read_text()
    section = text.split("## Commands", 1)[1].split("\n## ", 1)[0]
    return "\n".join(line for line in section.split("\n") if line.startswith("|"))


@pytest.mark.parametrize("path", [" ".join(p) for p, _ in command_paths()])
def test_the_readme_table_lists_every_command(path):
    table = _readme_table().replace("\\|", "|")
    rows = [m.group(1) for m in re.finditer(r"^\| `([^`]+)`", table, re.M)]
    words = path.split()
    assert any(r.split()[:len(words)] == words or _alternatives_match(r, words) for r in rows), \
        f"`{path}` is not in the README's command table"


def _alternatives_match(row: str, words: list[str]) -> bool:
    toks = row.split()
    return len(toks) >= len(words) and all(w in t.split("|") for w, t in zip(words, toks))


def test_the_readme_links_every_document():
    readme = (ROOT / "README.md").read_text()
    links = set(_LINK.findall(readme))
    docs = [p for p in (ROOT / "docs").rglob("*.md") if "history" not in p.relative_to(ROOT / "docs").parts]
    missing = [str(p.relative_to(ROOT)) for p in docs if str(p.relative_to(ROOT)) not in links]
    assert not missing, f"documents the README does not link: {missing}"
    assert "docs/history/" in links or "docs/history/README.md" in links


MARKUP = re.compile(r"``|:(?:mod|func|class|meth|data|attr):`")


@pytest.mark.parametrize("path", ["catchme", *(" ".join(p) for p, _ in command_paths())])
def test_help_is_plain_text(path):
    """What `catchme X --help` prints has no reST markup and runs no test file."""
    words = path.split()[1:]
    p = build_parser()
    for w in words:
        sub = _subparsers(p)
        if sub is None or w not in sub.choices:
            break  # codegen's actions share codegen's help
        p = sub.choices[w]
    text = p.format_help()
    assert not MARKUP.findall(text), f"`{path} --help` shows reST markup:\n{text}"
    assert not re.search(r"python3? (-m )?tests[/.]", text), f"`{path} --help` tells to run a test file"


def test_no_default_output_is_under_docs():
    """Nothing writes into docs/ unless asked: no argparse default points there."""
    bad = []
    for path, p in [(("catchme",), build_parser()), *command_paths()]:
        for a in p._actions:
            d = a.default
            if isinstance(d, (str, Path)) and d and Path(d).parts[:1] == ("docs",):
                bad.append(f"{' '.join(path)} {'/'.join(a.option_strings) or a.dest}: default {d}")
            if a.help and re.search(r"\(default:? docs/", a.help):
                bad.append(f"{' '.join(path)} {'/'.join(a.option_strings)}: help says {a.help!r}")
    assert not bad, "\n".join(bad)
