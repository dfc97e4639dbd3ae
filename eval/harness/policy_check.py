"""What a policy must do, checked before a sweep and on every step of a run.

Before the sweep, :func:`preflight` builds the policy of a cell, checks it has
``step(frames, yaw, t)`` and steps it through a few synthetic frame sets (no
object, a wall at 2 m, a person at 0.6 m in front): each command must be a
:class:`catchme.policy.Command` (or None, "no setpoint this frame") of finite
numbers. A failure is one line naming the policy and what to fix
(:class:`PolicyError`), so a broken plug-in stops the command before any run.

During a run, :func:`check_command` is applied to every command (by
:class:`catchme.eval.harness.simhook.TimedPolicy`): a non-finite or
malformed command raises :class:`BadCommand`, which ends the run as an error
with that reason, never as a silent motor stop.
"""
from __future__ import annotations

import math
import numbers
import traceback

import numpy as np


class PolicyError(ValueError):
    """A policy cannot fly: it does not build, has no ``step`` or returns a bad command."""


class BadCommand(ValueError):
    """A step returned something that is not a finite :class:`catchme.policy.Command`.

    Its message names the cause, so a run error row keeps no harness file and
    line (``show_location``)."""

    show_location = False


def _where(exc: BaseException) -> str:
    last = traceback.extract_tb(exc.__traceback__)[-1:]
    return f" at {last[0].filename}:{last[0].lineno}" if last else ""


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def check_command(c) -> None:
    """Raise :class:`BadCommand` unless ``c`` is None or a command of three finite numbers.

    Parameters
    ----------
    c : object
        What ``policy.step`` returned.

    Raises
    ------
    BadCommand
        ``c`` is a plain sequence (not a ``Command``), lacks ``vx``, ``vy``,
        ``yaw_rate``, or one of them is not a finite number.
    """
    if c is None:
        return
    fields = ("vx", "vy", "yaw_rate")
    if not all(hasattr(c, f) for f in fields):
        raise BadCommand(f"step returned a {type(c).__name__} ({c!r:.60}), not a command; return "
                         "catchme.policy.Command(vx, vy, yaw_rate)")
    vals = [getattr(c, f) for f in fields]
    for f, v in zip(fields, vals):
        if isinstance(v, bool) or not isinstance(v, (numbers.Real, np.floating, np.integer)):
            raise BadCommand(f"step returned a command whose {f} is {v!r:.40}, not a number")
    bad = [f for f, v in zip(fields, vals) if not math.isfinite(float(v))]
    if bad:
        raise BadCommand(f"step returned a non-finite command ({', '.join(f'{f} = {getattr(c, f)}' for f in bad)}); "
                         "a command must be finite numbers")


def synthetic_frames() -> list[np.ndarray]:
    """Frame sets (4, 8, 8) in metres for the preflight: nothing in range
    (all NaN), a wall at 2 m all round, a person-sized blob at 0.6 m in front."""
    empty = np.full((4, 8, 8), np.nan)
    wall = np.full((4, 8, 8), 2.0)
    near = empty.copy()
    near[0, 1:7, 2:6] = 0.6
    return [empty, wall, near, near]


def preflight(cell, label: str = "") -> None:
    """Build ``cell``'s policy and step it through :func:`synthetic_frames`.

    Parameters
    ----------
    cell : catchme.eval.harness.protocols.Cell
        Any cell of the policy (its ``policy_ref`` or registered name).
    label : str
        How the user named the policy (``--policy LABEL=module:Class``), for messages.

    Raises
    ------
    PolicyError
        One line: the policy does not build, has no callable ``step``, or a
        step raised or returned a bad command.
    """
    from catchme.policy.frames import FRAME_RATE

    from .policies import entry_for

    who = f"--policy {label or cell.policy}" + (f" ({cell.policy_ref})" if cell.policy_ref else "")
    try:
        entry = entry_for(cell)
    except Exception as e:  # noqa: BLE001 - any import/lookup failure is the user's to fix
        raise PolicyError(f"{who}: {_one_line(e)}") from None
    try:
        pol = entry.build(cell)
    except TypeError as e:
        raise PolicyError(f"{who}: building it failed ({_one_line(e)}); the harness builds a policy with no "
                          "arguments: give every constructor argument a default") from None
    except Exception as e:  # noqa: BLE001
        raise PolicyError(f"{who}: building it raised {_one_line(e)}{_where(e)}") from None
    if not callable(getattr(pol, "step", None)):
        raise PolicyError(f"{who}: a {type(pol).__name__} has no step(frames, yaw, t) method; "
                          "give the class one returning catchme.policy.Command")
    try:
        if callable(getattr(pol, "reset", None)):
            pol.reset()
        for k, frames in enumerate(synthetic_frames()):
            check_command(pol.step(frames.copy(), 0.0, k / FRAME_RATE))
    except BadCommand as e:
        raise PolicyError(f"{who}: on a synthetic frame set, {e}") from None
    except Exception as e:  # noqa: BLE001
        raise PolicyError(f"{who}: step raised {_one_line(e)}{_where(e)} on a synthetic frame set "
                          "(4 x 8 x 8 metres, NaN = no return)") from None
