"""Plain help text for ``catchme ... --help``.

argparse prints a description as it is given, so the reST markup of a module
docstring (double backquotes, ``:mod:`` / ``:func:`` / ``:class:`` roles) would
show in the terminal. :func:`plain` takes it out; every command module passes
its docstring through it where the docstring becomes a description.
Standard library only, like the command modules' top level.
"""
from __future__ import annotations

import re

_ROLE = re.compile(r":(?:py:)?(?:mod|func|class|meth|data|attr|obj|exc|const|ref):`~?([^`<]*?)(?:\s*<[^>]*>)?`")
_LITERAL = re.compile(r"``(.+?)``", re.S)


def plain(text: str | None) -> str | None:
    """``text`` without reST markup: ``:mod:`x``` and the other roles become
    ``x``, a double-backquoted literal its bare text. Single backquotes (the
    shell-command quoting the help texts use) are kept."""
    if not text:
        return text
    text = _ROLE.sub(lambda m: m.group(1), text)
    return _LITERAL.sub(lambda m: m.group(1), text)
