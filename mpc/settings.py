"""Every parameter of the MPC, grouped by what it is for.

``MpcSettings`` composes seven frozen parts, in the manner of do-mpc's
model / objective / bounds / solver split:

========================  ====================================================
``model``                 prediction model, horizon, bounds, row placement
``constraints``           obstacle margins, free-distance caps, view window
``cost``                  objective weights (stage, escape pull, slacks)
``yaw``                   the yaw reference (bearing filter, avoid rotation)
``escape``                the escape rule (``catchme.mpc.escape``)
``solver``                QP encoding and OSQP options
``safety``                the safety layer on the final command (``catchme.mpc.safety``)
========================  ====================================================

plus ``perception_rows``. Each part validates itself; an error names the
field, e.g. ``MpcSettings.cost.w_v: must be finite``. The shapes of the QP
(horizon, which steps carry which rows) are settings too: the embedded solver
of issue 6 is generated from the same settings. Why each value is what it is:
docs/mpc.md, "Why these values".

Overriding fields: ``MpcSettings.replace`` takes a part name with a dict of
its fields (or a whole part), or a top-level field::

    s = MpcSettings().replace(cost={"w_poc": 30.0}, escape={"turn": 0.6})
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import ClassVar

from catchme.mpc.safety import SafetySettings
from catchme.policy.avoidance import N_SEGMENTS
from catchme.policy.frames import FRAME_PERIOD
from catchme.policy.parts import Grouped


class _Part:
    """Shared validation of a settings part: every float finite, then ``_check``."""

    _where: ClassVar[str] = "MpcSettings"

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            if f.type == "float" and isinstance(v, int) and not isinstance(v, bool):
                v = float(v)
                object.__setattr__(self, f.name, v)
            elif f.type.startswith("tuple") and isinstance(v, list):
                v = tuple(v)
                object.__setattr__(self, f.name, v)
            want = {"float": float, "int": int, "bool": bool}.get(f.type, tuple)
            if not isinstance(v, want) or (want is int and isinstance(v, bool)):
                self._fail(f.name, f"must be {f.type}, got {v!r}")
            if isinstance(v, float) and not math.isfinite(v):
                self._fail(f.name, f"must be finite, got {v}")
        self._check()

    def _check(self) -> None:
        pass

    def _fail(self, name: str, what: str):
        raise ValueError(f"{self._where}.{name}: {what}")

    def _positive(self, *names: str) -> None:
        for name in names:
            if not getattr(self, name) > 0:
                self._fail(name, "must be positive")


@dataclass(frozen=True)
class ModelSettings(_Part):
    """Prediction model, command bounds and where the constraint rows sit.

    Attributes
    ----------
    horizon : int
        N, prediction steps of ``dt``.
    dt : float
        Step (s); default the ToF frame period (``catchme.policy.frames.FRAME_PERIOD``).
    tau_v : float
        First-order velocity response, command -> body velocity (s).
    tau_yaw : float
        First-order yaw-rate response (s).
    max_speed : float
        Bound on each commanded planar velocity component (m/s).
    max_yaw_rate : float
        Bound on the commanded yaw rate (rad/s).
    max_accel : float
        Tilt-limited planar acceleration (m/s^2), in the actuation budget.
    budget_steps : tuple of int
        Steps k (0..N-1) with the 8 actuation-budget rows
        ``|a_x|/a_max + |a_y|/a_max + |r|/r_max <= 1``.
    obstacle_steps : tuple of int
        Steps k (1..N) whose predicted positions meet the obstacle half-spaces.
    view_steps : tuple of int
        Steps k (1..N) with the two soft view rows.
    n_directions : int
        Fixed body-frame half-space normals; divides the 32 segments (``N_SEGMENTS``).
    """

    _where: ClassVar[str] = "MpcSettings.model"

    horizon: int = 10
    dt: float = FRAME_PERIOD
    tau_v: float = 0.28
    tau_yaw: float = 0.17
    max_speed: float = 1.5
    max_yaw_rate: float = math.radians(200.0)
    max_accel: float = 9.81 * math.tan(math.radians(20.0))
    budget_steps: tuple[int, ...] = (0, 1, 2)
    obstacle_steps: tuple[int, ...] = (5, 10)
    view_steps: tuple[int, ...] = (2, 4, 6, 8, 10)
    n_directions: int = 16

    def _check(self) -> None:
        if self.horizon < 2:
            self._fail("horizon", "at least 2")
        self._positive("dt", "tau_v", "tau_yaw", "max_speed", "max_yaw_rate", "max_accel")
        if any(not 0 <= k < self.horizon for k in self.budget_steps):
            self._fail("budget_steps", "steps in 0..N-1")
        for name in ("obstacle_steps", "view_steps"):
            if any(not 1 <= k <= self.horizon for k in getattr(self, name)):
                self._fail(name, "steps in 1..N")
        if self.n_directions < 1 or N_SEGMENTS % self.n_directions:
            self._fail("n_directions", f"must divide the {N_SEGMENTS} segments")


@dataclass(frozen=True)
class ConstraintSettings(_Part):
    """Obstacle margins, free-distance caps and the view window.

    Attributes
    ----------
    margin : float
        Clearance kept from static obstacles (m).
    margin_moving : float
        Clearance kept from a moving object (m), on directions within
        ``moving_sector`` of it.
    moving_sector : float
        Half-width (rad) of the sector around a moving object's bearing that
        gets ``margin_moving`` and its closing speed.
    range_cap : float
        Free distance (m) that "nothing seen in range" (inf) counts as.
    blind_free : float
        Cap (m) on a blind direction's free distance (also at most its seen
        neighbours').
    half_view : float
        Bearing error (rad) from the sensor's centre the view rows allow
        before their slack pays.
    layer_rows : bool
        The safety layer's bounds as rows of the QP on the first command
        (``catchme.mpc.safety.qp_bounds``; docs/mpc.md, "Safety layer"): the
        layer then acts as a backstop only.
    layer_tighten : float
        m/s by which those rows are tighter than the layer's bounds (the
        solver's tolerance: a command on a row is inside the layer's).
    layer_near : int
        A blind run within this many segments of the last command's
        direction is cut (``catchme.mpc.safety.wedge_cuts``).
    layer_near_speed : float
        ... when that command is faster than this times ``safety.blind_speed``.
    layer_speed_margin : float
        m/s added to the last command's speed for the yaw-rate row (the
        layer bounds the yaw rate by the speed it is given).
    """

    _where: ClassVar[str] = "MpcSettings.constraints"

    margin: float = 0.4
    margin_moving: float = 0.6
    moving_sector: float = math.radians(50.0)
    range_cap: float = 4.0
    blind_free: float = 1.5
    half_view: float = math.radians(15.0)
    layer_rows: bool = False
    layer_tighten: float = 0.01
    layer_near: int = 3
    layer_near_speed: float = 0.8
    layer_speed_margin: float = 0.2

    def _check(self) -> None:
        self._positive("range_cap")
        for name in ("margin", "margin_moving", "moving_sector", "blind_free", "half_view", "layer_tighten",
                     "layer_near", "layer_near_speed", "layer_speed_margin"):
            if getattr(self, name) < 0:
                self._fail(name, "must be >= 0")


@dataclass(frozen=True)
class CostSettings(_Part):
    """Objective weights (docs/mpc.md section 2 has the cost).

    Attributes
    ----------
    w_v : float
        Stage weight on the predicted speed squared ((m/s)^-2).
    w_u : float
        Stage weight on the commanded planar velocity squared.
    w_du : float
        Weight on planar command increments squared (smoothness).
    w_dr : float
        Weight on yaw-rate command increments squared ((rad/s)^-2).
    w_r : float
        Weight on the yaw-rate command's deviation from the reference rate.
    w_psi : float
        Weight on the predicted yaw's deviation from its reference (rad^-2).
    w_poc : float
        Weight of the linear escape cost ``(w_poc / N) sum_k g . p_k`` (m^-1).
    w_slack_obs, w_slack_obs2 : float
        Linear and quadratic penalty on the obstacle slack (m).
    w_slack_view, w_slack_view2 : float
        Linear and quadratic penalty on the view slack (rad).
    """

    _where: ClassVar[str] = "MpcSettings.cost"

    w_v: float = 0.5
    w_u: float = 0.2
    w_du: float = 1.0
    w_dr: float = 2.0
    w_r: float = 0.02
    w_psi: float = 20.0
    w_poc: float = 25.0
    w_slack_obs: float = 100.0
    w_slack_obs2: float = 100.0
    w_slack_view: float = 20.0
    w_slack_view2: float = 200.0

    def _check(self) -> None:
        for f in fields(self):
            if getattr(self, f.name) < 0:
                self._fail(f.name, "must be >= 0")


@dataclass(frozen=True)
class YawSettings(_Part):
    """The yaw reference: the alpha-beta filter on the tracked object's world
    bearing (FOCUS) and the avoid variant's rotation.

    Attributes
    ----------
    omega_max : float
        Clip on the object's estimated angular velocity (rad/s).
    bearing_alpha : float
        Position gain (alpha) of the bearing filter, in [0, 1].
    omega_filter : float
        Rate gain (beta) of the bearing filter.
    avoid_yaw_rate : float
        Yaw rate (rad/s) of the avoid variant (0: hold the heading).
    """

    _where: ClassVar[str] = "MpcSettings.yaw"

    omega_max: float = 6.0
    bearing_alpha: float = 0.8
    omega_filter: float = 0.8
    avoid_yaw_rate: float = 0.0

    def _check(self) -> None:
        self._positive("omega_max")
        if not 0.0 <= self.bearing_alpha <= 1.0:
            self._fail("bearing_alpha", "in [0, 1]")
        if self.omega_filter < 0:
            self._fail("omega_filter", "must be >= 0")


@dataclass(frozen=True)
class EscapeSettings(_Part):
    """The escape rule's settings (``catchme.mpc.escape``; docs/mpc.md section 2).

    Attributes
    ----------
    threshold : float
        Moving threat in [0, 1) below which no escape is pulled for.
    static_threshold : float
        The same for the static threat (largest PoC, walls included).
    static_gain : float
        Factor on the static threat's pull.
    width : int
        Segments (11.25 deg each) opposite the escape direction that carry the
        pull as linear-cost weight.
    turn : float
        Score penalty for turning the held escape direction by 180 deg.
    free : float
        Score bonus per unit of a segment's free depth (fraction of
        ``constraints.range_cap``).
    lateral : float
        Score penalty ``cos^2`` of the angle to the nearest threat.
    closing_penalty : float
        Score penalty ``T_m max(0, cos(a - a_m))`` on directions toward the
        moving threat.
    threat_moving : bool
        Take the lateral preference from the moving threat when there is one.
    moving_spread : int
        Segments each side by which a closing segment's mark is widened.
    ttc_horizon : float
        Time to contact (s) from which a closing segment counts as a threat;
        0 switches the time-to-contact threat off.
    ttc_head_on : bool
        Add the drone's own speed toward a segment to its closing speed.
    closing_filter : float
        Smoothing factor, in (0, 1], of the per-segment closing speed.
    closing_min : float
        Closing speed (m/s) below which a segment is not closing.
    tie_tolerance : float
        Scores (and threats) within this of the best count as tied, and the
        lowest segment index wins: symmetric scenes tie, and without a rule
        float64 (Python) and float32 (the C step) break the tie apart, the
        hysteresis then holding the two directions for seconds.
    """

    _where: ClassVar[str] = "MpcSettings.escape"

    threshold: float = 0.3
    static_threshold: float = 0.95
    static_gain: float = 1.0
    width: int = 4
    turn: float = 1.0
    free: float = 0.2
    lateral: float = 0.3
    closing_penalty: float = 1.0
    threat_moving: bool = True
    moving_spread: int = 1
    ttc_horizon: float = 1.5
    ttc_head_on: bool = False
    closing_filter: float = 0.5
    closing_min: float = 0.5
    tie_tolerance: float = 1e-5

    def _check(self) -> None:
        for name in ("threshold", "static_threshold"):
            if not 0.0 <= getattr(self, name) < 1.0:
                self._fail(name, "in [0, 1)")
        if not 1 <= self.width <= N_SEGMENTS:
            self._fail("width", f"1..{N_SEGMENTS} segments")
        if not 0 <= self.moving_spread <= 16:
            self._fail("moving_spread", "0..16 segments")
        if not 0.0 < self.closing_filter <= 1.0:
            self._fail("closing_filter", "in (0, 1]")
        for name in ("ttc_horizon", "closing_min", "tie_tolerance"):
            if getattr(self, name) < 0:
                self._fail(name, "must be >= 0")


@dataclass(frozen=True)
class SolverSettings(_Part):
    """QP encoding and the Python solver's (OSQP's) options.

    Attributes
    ----------
    inf_bound : float
        The QP's infinity for unbounded rows; finite in float32 (for the C).
    osqp_max_iter : int
        OSQP iteration limit (Python only).
    osqp_eps_abs, osqp_eps_rel : float
        OSQP absolute and relative tolerances.
    osqp_rho : float
        OSQP's initial ADMM step (adaptive rho stays on).
    """

    _where: ClassVar[str] = "MpcSettings.solver"

    inf_bound: float = 1e30
    osqp_max_iter: int = 4000
    osqp_eps_abs: float = 1e-5
    osqp_eps_rel: float = 1e-5
    osqp_rho: float = 0.1

    def _check(self) -> None:
        self._positive("inf_bound", "osqp_eps_abs", "osqp_eps_rel", "osqp_rho")
        if self.osqp_max_iter < 1:
            self._fail("osqp_max_iter", "at least 1")


PARTS = {"model": ModelSettings, "constraints": ConstraintSettings, "cost": CostSettings,
         "yaw": YawSettings, "escape": EscapeSettings, "solver": SolverSettings, "safety": SafetySettings}


@dataclass(frozen=True)
class MpcSettings(Grouped):
    """Parameters of the PoC-histogram MPC (docs/mpc.md has the equations).

    Parameters
    ----------
    model, constraints, cost, yaw, escape, solver, safety
        The parts (see the module's docstring); each may also be given as a
        dict of its fields, e.g. ``MpcSettings(cost={"w_poc": 30.0})``.
    perception_rows : tuple of int
        ToF rows (0-7) whose zones enter the PoC histogram and the free
        distances (``HeuristicSettings.histogram.rows`` of the MPC's perception).
    """

    model: ModelSettings = field(default_factory=ModelSettings)
    constraints: ConstraintSettings = field(default_factory=ConstraintSettings)
    cost: CostSettings = field(default_factory=CostSettings)
    yaw: YawSettings = field(default_factory=YawSettings)
    escape: EscapeSettings = field(default_factory=EscapeSettings)
    solver: SolverSettings = field(default_factory=SolverSettings)
    safety: SafetySettings = field(default_factory=SafetySettings)
    perception_rows: tuple[int, ...] = (0, 1, 2, 3, 4, 5, 6)

    PARTS: ClassVar[dict] = PARTS
    TOP: ClassVar[tuple] = ("perception_rows",)

    def __post_init__(self):
        self._take_parts()
        rows = tuple(self.perception_rows)
        if not rows or any(not 0 <= r <= 7 for r in rows):
            raise ValueError("MpcSettings.perception_rows: non-empty, rows in 0..7")
        object.__setattr__(self, "perception_rows", rows)
