"""A person's body as the ToF sensors see it: a cylinder, or a walker with limbs.

Why limbs matter (docs/simulator.md, "Why the simulated detector misses a
walker"): on the real person of recording O16 the front sensor's closest zone
is often a foot or a hand, nearer than the torso and cut off from it by
zones that read nothing (thin legs mix with the far background). The
cluster seeded at that zone is then SMALL, the as-flown detector pads its
range queue, and the padding is what made the real detector fire. A single
0.21 m cylinder is an OBJECT in 99 % of its frames and never does this.

The walker is a torso cylinder with two legs and two arms, all vertical
cylinders (the caster's primitive). Each leg is a thigh and a shin; while the
person walks, the feet swing fore and aft in antiphase, the shins by the full
excursion and the thighs by half (a leg pivoting at the hip), and the arms
swing opposite to their legs. The gait phase advances with the distance
walked, so a standing person stands with the feet together.

Sizes are anthropometric round numbers for a 1.75 m adult (thesis-notes 4:
shoulder width 355-465 mm), not fits; what is fitted to O16 is the sensor's
mixing of a thin part with the background (``SensorParams.person_mix_min``).
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np


class BodyKind(enum.Enum):
    """How a person's body is cast."""

    CYLINDER = "cylinder"  # one cylinder of the person's radius, floor to height
    WALKER = "walker"  # torso, legs and arms with a gait (this module)


@dataclass(frozen=True)
class BodyParams:
    """Body parts and gait of the walker; each default's source on its line."""

    kind: BodyKind = BodyKind.WALKER
    torso_radius: float = 0.16  # m, half of a 0.32 m torso (shoulders 0.36-0.47, depth 0.25)
    hip: float = 0.90  # m, hip height of a 1.75 m adult (round number)
    knee: float = 0.48  # m, knee height (round number)
    leg_radius: float = 0.065  # m, a thigh/shin of 13 cm
    leg_apart: float = 0.10  # m, each leg's lateral offset from the centre line
    arm_radius: float = 0.045  # m
    arm_apart: float = 0.22  # m, lateral offset of each arm (outside the torso)
    arm_low: float = 0.80  # m, hand height
    shoulder: float = 1.45  # m
    arm_swing: float = 0.5  # hand excursion per unit of foot excursion
    step_length: float = 0.65  # m, one step at a normal walk (stride 1.3 m)

    def __post_init__(self):
        if not isinstance(self.kind, BodyKind):
            object.__setattr__(self, "kind", BodyKind(self.kind))
        for name in ("torso_radius", "hip", "knee", "leg_radius", "arm_radius", "arm_low",
                     "shoulder", "step_length"):
            if not getattr(self, name) > 0:
                raise ValueError(f"body.{name}: must be > 0, got {getattr(self, name)}")
        if not self.knee < self.hip < self.shoulder:
            raise ValueError(f"body: need knee < hip < shoulder, got {self.knee}, {self.hip}, {self.shoulder}")


def gait_phase(phase: float, distance: float, step_length: float) -> float:
    """Advance the gait phase (rad) by ``distance`` walked: pi per step."""
    return (phase + math.pi * distance / step_length) % (2 * math.pi)


def parts(x: float, y: float, heading: float, phase: float, radius: float, height: float,
          body: BodyParams) -> np.ndarray:
    """The cylinders of one person, rows (x, y, radius, z_bottom, z_top).

    Parameters
    ----------
    x, y, heading : float
        Position (m) and walking direction (rad).
    phase : float
        Gait phase (rad); the foot excursion is ``step_length / 2 * sin(phase)``.
    radius, height : float
        The person's footprint radius and height (m); the cylinder body uses both.
    body : BodyParams

    Returns
    -------
    numpy.ndarray
        Shape (1, 5) for a cylinder, (9, 5) for a walker.
    """
    if body.kind is BodyKind.CYLINDER:
        return np.array([[x, y, radius, 0.0, height]])
    b = body
    fx, fy = math.cos(heading), math.sin(heading)  # forward
    lx, ly = -fy, fx  # left
    swing = 0.5 * b.step_length * math.sin(phase)  # left foot forward when > 0

    def at(fwd, left):
        return x + fwd * fx + left * lx, y + fwd * fy + left * ly

    rows = [(*at(0.0, 0.0), b.torso_radius, b.hip, height)]
    for side, s in ((+1, swing), (-1, -swing)):
        rows.append((*at(s, side * b.leg_apart), b.leg_radius, 0.0, b.knee))  # shin
        rows.append((*at(0.5 * s, side * b.leg_apart), b.leg_radius, b.knee, b.hip))  # thigh
        hand = -b.arm_swing * s  # an arm swings against its leg
        rows.append((*at(hand, side * b.arm_apart), b.arm_radius, b.arm_low, 0.5 * (b.arm_low + b.shoulder)))
        rows.append((*at(0.5 * hand, side * b.arm_apart), b.arm_radius, 0.5 * (b.arm_low + b.shoulder),
                     b.shoulder))
    return np.array(rows, float)
