"""The decision, regularisation and speed stages, every reading of them:
features of the smoothed PoC array, the activation and opposite rules, the
regularisation with its memory, the speed levels and the velocity.

With the prose reading's settings (the defaults) :class:`Decider` gives
exactly :func:`catchme.policy.avoidance.decide` followed by
:func:`catchme.policy.avoidance.escape_velocity`; the C app's and the Python
controller's rules (issue 11, docs/perception.md audit table) are the other
branches. Inputs: ``smoothed``, shape (32,) float, the smoothed polar PoC
with blind segments at ``histogram.blind_poc``; ``blind``, shape (32,) bool.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from catchme.policy import avoidance as av
from catchme.policy.avoidance import N_SEGMENTS
from catchme.policy.settings import HeuristicSettings, MinRule, RegularisationMemory, RegularisationRule



@dataclass(frozen=True)
class Decision:
    """Outcome of one decision step.

    Attributes
    ----------
    max_poc : float
        Highest PoC over seen segments (all with ``decision.blind_in_max``).
    min_poc : float
        Lowest PoC as the rules use it (``decision.opposite_assumed_poc`` when the
        opposite rule fired).
    min_segment : int
        Most open segment before regularisation (the opposite one if the
        opposite rule fired).
    segment : int or None
        Segment flown toward; None when hovering.
    avoiding : bool
        The activation rule held.
    threat : int
        Segment of the highest PoC.
    opposite : bool
        The opposite rule fired.
    speed : float
        Speed level (m/s); 0 when hovering.
    vx, vy : float
        Body-frame velocity command (m/s).
    """

    max_poc: float
    min_poc: float
    min_segment: int
    segment: int | None
    avoiding: bool
    threat: int = 0
    opposite: bool = False
    speed: float = 0.0
    vx: float = 0.0
    vy: float = 0.0


@dataclass(frozen=True)
class RegularisationState:
    """What the regularisation carries between frames.

    previous : int or None
        The remembered segment (None: nothing remembered).
    primed : bool
        Regularise this frame (``EVERY_FRAME``: any frame after the first;
        ``AFTER_ACTIVE``: the last frame avoided; ``FLOWN``: unused).
    """

    previous: int | None = None
    primed: bool = False


def initial_state(settings: HeuristicSettings) -> RegularisationState:
    """The memory at start-up: empty, or segment 0 as the C (lastWidestArea = 0)."""
    if settings.regularisation.memory is RegularisationMemory.FLOWN:
        return RegularisationState(None, False)
    return RegularisationState(0, False)


def features(smoothed: np.ndarray, blind: np.ndarray, settings: HeuristicSettings) -> tuple[int, float, int, float]:
    """Threat and most open segment: ``(threat, max_poc, min_segment, min_poc)``.

    The maximum is over seen segments (first of ties; segment 0 at 0 when no
    seen segment is positive, as helper.c min_max); the minimum per
    ``decision.min_rule``.
    """
    seen = ~blind if not settings.decision.blind_in_max else np.ones(N_SEGMENTS, bool)
    masked = np.where(seen, smoothed, -np.inf)
    threat = int(np.argmax(masked))
    max_poc = float(masked[threat])
    rule = settings.decision.min_rule
    if rule is MinRule.OPPOSITE_THREAT:
        k = av._min_segment(smoothed, threat)
        return threat, max_poc, k, float(smoothed[k])
    if masked[threat] <= 0.0:  # C: max starts at 0, argmax at 0
        threat, max_poc = 0, 0.0
    vals = np.where(blind, np.inf, smoothed)  # MinRule.C_APP
    k = int(np.argmin(vals))
    if not vals[k] < 1.0:  # C: min starts at 1, argmin at 0
        return threat, max_poc, 0, 1.0
    return threat, max_poc, k, float(vals[k])


def opposite_rule(smoothed: np.ndarray, blind: np.ndarray, threat: int, min_segment: int, min_poc: float,
                  settings: HeuristicSettings) -> tuple[int, float, bool]:
    """Fly straight away from the threat when that side is clear enough:
    ``(min_segment, min_poc, fired)``. A blind opposite segment counts as -1
    (the C's value), so it always qualifies."""
    if settings.decision.opposite_below is None:
        return min_segment, min_poc, False
    k = (threat + N_SEGMENTS // 2) % N_SEGMENTS
    value = -1.0 if blind[k] else smoothed[k]
    if value < settings.decision.opposite_below:
        return k, settings.decision.opposite_assumed_poc, True
    return min_segment, min_poc, False


def regularisation_threshold(min_poc: float, max_poc: float, settings: HeuristicSettings) -> float:
    """``TABLE`` rule's threshold: the first ``(bound, thr)`` with ``min < bound``,
    else the default; the low-maximum override last (c-app regularization)."""
    thr = settings.regularisation.default
    for bound, value in settings.regularisation.table:
        if min_poc < bound:
            thr = value
            break
    if settings.regularisation.low_max_below is not None and max_poc < settings.regularisation.low_max_below:
        thr = settings.regularisation.low_max_threshold
    return thr


def regularise(segment: int, min_poc: float, max_poc: float, smoothed: np.ndarray, previous: int | None,
               settings: HeuristicSettings) -> int:
    """Keep ``previous`` instead of ``segment`` unless the new one is
    considerably better (``regularisation.rule``); ``previous`` None keeps nothing."""
    if previous is None:
        return segment
    prev_poc = smoothed[previous]
    if settings.regularisation.rule is RegularisationRule.MARGIN:
        return previous if prev_poc - min_poc <= settings.regularisation.margin else segment
    thr = regularisation_threshold(min_poc, max_poc, settings)
    return previous if abs(prev_poc - min_poc) < thr else segment


def is_active(max_poc: float, min_poc: float, settings: HeuristicSettings) -> bool:
    """The activation rule: max above ``decision.threshold`` (and min below ``decision.activation_min_below``)."""
    if max_poc <= settings.decision.threshold:  # as catchme.policy.avoidance.decide
        return False
    return settings.decision.activation_min_below is None or min_poc < settings.decision.activation_min_below


def speed_level(max_poc: float, min_poc: float, settings: HeuristicSettings) -> float:
    """Escape speed (m/s): ``velocity.escape_speed``, ``velocity.mild_speed`` below ``velocity.mild_below``,
    ``velocity.crowded_speed`` above ``velocity.crowded_above`` (the last wins, as in the C)."""
    speed = settings.velocity.escape_speed
    if settings.velocity.mild_speed is not None and max_poc < settings.velocity.mild_below:
        speed = settings.velocity.mild_speed
    if settings.velocity.crowded_speed is not None and min_poc > settings.velocity.crowded_above:
        speed = settings.velocity.crowded_speed
    return speed


def direction(segment: int, settings: HeuristicSettings) -> float:
    """Flight direction of a segment (rad, CCW from the front)."""
    if not settings.velocity.direction_previous_centre and not settings.velocity.direction_c_degrees:
        return float(av.SEGMENT_ANGLES[segment])
    width = 360.0 / N_SEGMENTS
    deg = width * segment + (-0.5 if settings.velocity.direction_previous_centre else 0.5) * width
    if settings.velocity.direction_c_degrees:
        deg = float(math.trunc(deg))  # C: (int) cast
        deg = deg + 360.0 if deg < 0 else deg
        return deg * (3.14159 / 180)  # helper.c Convert
    deg = deg + 360.0 if deg < 0 else deg
    return math.radians(deg)


def velocity(segment: int | None, speed: float, settings: HeuristicSettings) -> tuple[float, float]:
    """Body-frame ``(vx, vy)`` toward a segment at a speed; components below
    ``velocity.zero_below`` are zeroed; hover for None. ``single_precision``
    multiplies in float32 as the C (``avoidanceSpeed * (float)factor``)."""
    if segment is None:
        return 0.0, 0.0
    v = settings.velocity
    if not (v.direction_previous_centre or v.direction_c_degrees or settings.single_precision or v.zero_below):
        return av.escape_velocity(segment, speed)
    ang = direction(segment, settings)
    if settings.single_precision:
        f32 = np.float32
        vx, vy = f32(speed) * f32(math.cos(ang)), f32(speed) * f32(math.sin(ang))
        zero = f32(v.zero_below)
    else:
        vx, vy, zero = speed * math.cos(ang), speed * math.sin(ang), v.zero_below
    return (0.0 if abs(vx) < zero else float(vx)), (0.0 if abs(vy) < zero else float(vy))


def decide(smoothed, blind, state: RegularisationState, settings: HeuristicSettings
           ) -> tuple[Decision, RegularisationState]:
    """One decision step (pure): smoothed (32,) PoC, blind (32,) mask and the
    regularisation memory -> (Decision, new memory)."""
    smoothed = np.asarray(smoothed, dtype=float)
    blind = np.asarray(blind, dtype=bool)
    threat, max_poc, k, min_poc = features(smoothed, blind, settings)
    k, min_poc, opp = opposite_rule(smoothed, blind, threat, k, min_poc, settings)
    memory = settings.regularisation.memory
    if memory is RegularisationMemory.FLOWN:  # the prose: regularise only what is flown
        active = is_active(max_poc, min_poc, settings)
        seg = regularise(k, min_poc, max_poc, smoothed, state.previous, settings) if active else None
        new_state = RegularisationState(seg, False)
    else:  # c-app, python-controller: regularise before the activation test
        seg = regularise(k, min_poc, max_poc, smoothed, state.previous, settings) if state.primed else k
        active = is_active(max_poc, min_poc, settings)
        if memory is RegularisationMemory.EVERY_FRAME:
            # c-app: the first frame leaves lastWidestArea alone; afterwards
            # avoidance_main re-arms areaInit at once, so every frame regularises
            new_state = RegularisationState(seg if state.primed else state.previous, True)
        else:
            new_state = RegularisationState(seg, active)
        seg = seg if active else None
    speed = speed_level(max_poc, min_poc, settings) if active else 0.0
    vx, vy = velocity(seg, speed, settings)
    return Decision(max_poc, min_poc, k, seg, active, threat, opp, speed, vx, vy), new_state


class Decider:
    """The decision stage with its regularisation memory.

    ``step`` in every frame the decision runs; ``idle`` in a frame it does not
    (outside avoidance): the prose forgets the flown segment, the C and the
    Python controller keep their memory (their avoidance is just not called).
    """

    def __init__(self, settings: HeuristicSettings | None = None):
        self.settings = settings or HeuristicSettings()
        self.reset()

    def reset(self) -> None:
        self.state = initial_state(self.settings)

    def idle(self) -> None:
        if self.settings.regularisation.memory is RegularisationMemory.FLOWN:
            self.state = RegularisationState(None, False)

    def step(self, smoothed, blind) -> Decision:
        d, self.state = decide(smoothed, blind, self.state, self.settings)
        return d
