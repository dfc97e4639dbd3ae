"""User mistakes: one line on stderr and exit code 2, never a traceback.

Raise :class:`UserError` anywhere below a command; ``catchme.eval.cli.main`` prints
``catchme COMMAND: MESSAGE`` and returns :data:`EXIT_USAGE`. The message says
what was wrong and what to do instead.
"""
from __future__ import annotations

#: Exit code of a user mistake (argparse uses the same).
EXIT_USAGE = 2
#: Exit code when runs errored or a cell could not be measured.
EXIT_FAILED = 1
#: Exit code after Ctrl-C (128 + SIGINT).
EXIT_INTERRUPTED = 130


class UserError(Exception):
    """A mistake in what the user asked for (bad value, bad path, busy folder)."""


class Interrupted(KeyboardInterrupt):
    """Ctrl-C, with how to resume: ``catchme.eval.cli.main`` prints one line and returns
    :data:`EXIT_INTERRUPTED`.

    A command that can be resumed catches :class:`KeyboardInterrupt` and raises
    ``Interrupted("resume with: catchme reproduce --out DIR")``; or it sets
    ``args.resume_hint`` before starting work, which ``main`` prints after a
    plain Ctrl-C. A subclass of :class:`KeyboardInterrupt`, so code that does
    not know it still treats it as Ctrl-C.

    Parameters
    ----------
    hint : str, optional
        What to run to carry on (one line).
    """

    def __init__(self, hint: str = ""):
        super().__init__(hint)
        self.hint = hint
