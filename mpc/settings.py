"""Every parameter of the MPC, in one documented dataclass.

The shapes of the QP (horizon, which steps carry which constraint rows) are
settings too: the embedded solver of issue 6 is generated from the same
settings, so shrinking a tuple here shrinks the C.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

FRAME_PERIOD = 1.0 / 15.0  # VL53L5CX at 8x8: 15 Hz, the control period


@dataclass(frozen=True)
class MpcSettings:
    """Parameters of the PoC-histogram MPC (docs/mpc.md has the equations).

    Attributes
    ----------
    horizon : int
        N = 10 steps of ``dt``: 0.67 s, about the 0.5 s the drone needs to settle a
        velocity step, so a plan sees the end of its own manoeuvre. 3N command
        variables plus two slacks: 32 variables.
    dt : float
        1/15 s, the ToF frame period: one QP per frame set.
    tau_v : float
        0.28 s, first-order velocity response (command -> body velocity). The
        flight model's loop is second order (wn ~5 rad/s, damping ~0.6); a first
        order lag with the same 63 % rise time keeps the state per axis at one
        velocity, so the only state estimate needed is the velocity itself.
    tau_yaw : float
        0.17 s, first-order yaw-rate response (thesis-notes section 4).
    max_speed : float
        1.5 m/s, box bound on each commanded velocity component (the heuristic's
        bound).
    max_yaw_rate : float
        200 deg/s (rad/s), box bound on the commanded yaw rate (heuristic's bound).
    max_accel : float
        g tan(20 deg) = 3.57 m/s^2, tilt-limited acceleration (firmware tilt limit).
    budget_steps : tuple of int
        (0, 1, 2). Steps k whose rows enforce the shared actuation budget
        ``|a_x|/a_max + |a_y|/a_max + |r|/r_max <= 1`` (8 rows a step, the
        sign combinations of the L1 norm), with ``a = (u - v)/tau_v`` the
        model's acceleration at the start of the step. The first step is the
        command that flies; the next two keep the plan honest about it. Later
        steps are re-planned before they fly.
    obstacle_steps : tuple of int
        (5, 10). Predicted positions p_k constrained by the obstacle half-spaces.
        Within 0.67 s a trajectory along one direction is nearly monotone; the
        midpoint catches the overshoot of a plan that reverses (at most about
        0.13 m from 1.5 m/s with tau_v 0.28 s, within the margins).
    view_steps : tuple of int
        (2, 4, 6, 8, 10). Steps with the soft view rows (2 a step).
    n_directions : int
        16 fixed body-frame half-space normals, one per pair of adjacent 11.25 deg
        segments (each pair is wholly seen or wholly blind). 32 directions would
        double the obstacle rows for little gain at the ToF's angular resolution.
    margin : float
        0.4 m, clearance kept from static obstacles: the drone's 0.05 m radius,
        range noise (~10 % of 1-2 m), the midpoint overshoot, and the
        violation the softer obstacle slack (``w_slack_obs``) allows (0.35 m
        with slack weights 1000).
    margin_moving : float
        0.6 m, clearance kept from the moving object, applied to directions within
        ``moving_sector`` of its bearing: a person reaches and reacts in tenths of
        a second (thesis-notes section 4).
    moving_sector : float
        50 deg (rad). Directions within it of the tracked object's bearing get
        ``margin_moving`` and the object's predicted closing speed.
    range_cap : float
        4.0 m: a free distance of inf ("nothing seen in range") counts as this.
    blind_free : float
        1.5 m, cap on a blind direction's free distance; it is also at most its
        two seen neighbours' (an obstacle larger than the 45 deg wedge shows in
        them). Blind means unknown, so the cap stays moderate.
    half_view : float
        15 deg (rad), the bearing error from the sensor's centre the view rows
        allow before the slack pays. The sensor sees +-22.5 deg; the rest is the
        object's own width (a 0.22 m person spans ~25 deg at 1 m).
    omega_max : float
        6 rad/s, clip on the object's estimated angular velocity (a person at
        0.4 m running at 2.4 m/s); beyond it the estimate is noise.
    bearing_alpha : float
        0.8, position gain of the alpha-beta filter on the tracked object's
        world bearing (yaw + bearing), whose output is the yaw reference.
    omega_filter : float
        0.8 (0.4 until the second comparison, see ``w_dr``), rate gain (beta) of that filter (with ``bearing_alpha`` and
        ``w_psi`` tuned on the simulator's focus test, dev seeds 10000-10005:
        (0.4, 0.1, 40) kept r = 1 m in 0/6, (0.8, 0.2, 10) 4/5,
        (0.8, 0.4, 20) 5/5 and 6/6; r = 2 m 5/5 for the last two). Bearings are quantised to 5.6 deg
        columns: one column per frame reads as 84 deg/s, so the raw finite
        difference (and the relative-velocity estimate, used before) made the
        reference rate swing between -130 and +30 deg/s against a person
        circling at 57 deg/s, and the yaw bang-banged at +-200 deg/s in the
        simulator's focus test.
    w_v : float
        0.5, stage weight on the predicted speed squared: hover when nothing threatens.
    w_u : float
        0.2, stage weight on the commanded velocity squared.
    w_du : float
        1.0, weight on velocity command increments squared: the smoothness that
        replaces the thesis's regularisation step (no flip-flopping between
        near-equal directions, since turning costs). 3.0 halved the first
        escape command against a person at 1.2 m.
    w_dr : float
        2.0, weight on yaw-rate command increments squared (rad/s), with
        ``omega_filter`` 0.8. 0.05 with 0.4 (the first comparison) left the
        closed yaw loop underdamped in the simulator: after a reversal of the
        circling person the +-200 deg/s plan overshot and lost it (focus at
        2 m: 76 of 100 kept against the heuristic's 100). Damping alone costs
        the 1 m circle, where the close person must stay centred (at an edge
        column the angled-wall test labels it a wall, 211 of 635 edge-column
        clusters on one dev run); a quicker rate estimate with more damping
        keeps both. Focus kept, dev seeds 20000-20029, (w_dr, omega_filter):
        r = 2 m / 1 m: (0.05, 0.4) 43 / 47 %; (0.5, 0.4) 93 / 30 %;
        (0.5, 0.6) 70 / 67 %; (1, 0.6) 90 / 73 %; (2, 0.6) 100 / 60 %;
        (1.5, 0.7) 100 / 73 %; (2, 0.8) 93 / 77 %; (4, 0.8) 93 / 73 %.
        Leading the bearing by the frame latency (0.1 s) made both worse.
    w_r : float
        0.02, weight on the yaw-rate command's deviation from the reference rate.
    w_psi : float
        20.0 (40 before the simulator; 40 made the yaw chase the 5.6 deg column
        jumps of the bearing at +-200 deg/s), weight on the predicted yaw's deviation from its reference (rad^2):
        the object's predicted bearing in FOCUS, the search rotation in SEARCH.
    w_poc : float
        25.0, weight of the linear escape cost ``(w_poc / N) sum_k g . p_k``
        with ``g = sum_j c_j n_j`` (``c`` from ``escape_weights``). Parts 1-3
        had 15 with the raw PoC as ``c``; with the escape weights (at most
        ``|g|`` = 3.9 from four segments) 15 gave first escape commands of
        about 1 m/s, 25 drives the escape to the 1.5 m/s bound under a near
        threat (simulator dev sweeps before commit 827e9bf, previous
        calibration, four avoid-* cells at 2-3 m/s x 8 dev seeds: 25 with
        ``escape_turn`` 1.0 survived 32 of 32; 30 with ``escape_turn`` 0.3
        13 of 32).
    perception_rows : tuple of int
        (0, ..., 6): the rows whose zones enter the PoC histogram and the free
        distances (``HeuristicSettings.avoid_rows`` of the MPC's perception; the
        heuristic keeps all eight). Row 7 looks 20 deg down; tilted 20 deg into
        an escape it sees the floor from 1 m height at ~1.5 m, which reads as an
        obstacle in the direction of flight and turned the escape direction
        every few frames in the simulator (focus, open space). Dropping rows 6-7
        as well cost the pure-focus test at 0.75 m (in view 0.32 -> 0.19,
        tests/test_mpc_policy.py scene).
    escape_threshold : float
        0.3. Moving threat (time-to-contact threat, or PoC on a segment that
        closes by itself) below which no escape is pulled for; the pull grows
        as ``(T - threshold) / (1 - threshold)``, so no hard switch.
    escape_width : int
        4 segments (45 deg) opposite the escape direction carry the threat as
        linear-cost weight; 4 at weight 1 give ``|g|`` = 3.9, the magnitude
        the raw histogram of a person at 1.2 m had when ``w_poc`` was tuned.
    escape_turn : float
        1.0, score penalty for turning the escape direction by 180 deg (half
        as much at 90 deg), scaled by ``1 - PoC`` now at the old direction:
        the hysteresis that replaces the regularisation step. In the
        simulator (before commit 827e9bf, previous calibration; avoid-through
        at 2 m/s, dev seeds 10000-10007) 0.3 let the
        floor seen by a tilted sensor flip the dodge from one side to the
        other (1 of 8 survived); 0.6 and 1.0 both 8 of 8; 1.0 also kept
        avoid-wall at 2.5 m/s at 8 of 8 (0.6: 7).
    escape_free : float
        0.2, score bonus for a segment's free depth (fraction of ``range_cap``):
        among equally low PoC, fly where there is room.
    escape_lateral : float
        0.3, score penalty ``cos^2`` of the angle to the nearest threat: flying
        straight away from an approaching person loses against any pursuer
        faster than 1.5 m/s (avoid-through), a sideways step of 0.5 m clears it.
    ttc_horizon : float
        1.5 s. Time to contact at which a closing segment starts to count as a
        threat (``1 - ttc/ttc_horizon``, combined with the PoC by the maximum
        when choosing the escape direction and its strength); 0 switches it off.
    ttc_head_on : bool
        False. Add the drone's own speed toward a closing segment to its
        closing speed in the time to contact. Not kept: with the settings
        below the maze flew 12.7 s against 16.6 s without it (24 dev seeds).
    escape_static_threshold : float
        0.95. The static threat (largest PoC, walls included) pulls an escape
        only above this (``escape_threshold`` is the moving threat's). With
        0.3 for both (the first comparison) the side walls of a 1.2 m
        corridor (PoC ~0.9) kept the drone escaping in every frame, along the
        corridor at ~1 m/s, into the chaser head-on
        (docs/comparison/maze-diagnosis.md). The obstacle rows keep the
        margin from walls without it. Dev seeds 20000-20059, maze mean flight
        time: 0.3: 9.3 s (heuristic 14.0 s), 0.5: 12.6 s, 0.7: 12.8 s,
        0.95: 15.1 s; cage: 8.7, 8.1, 7.0, 6.4 s (heuristic 14.0 s).
    escape_static_gain : float
        1.0, factor on the static threat's pull (0.3 with threshold 0.3:
        maze 10.5 s, cage 7.3 s on the same seeds).
    escape_threat_moving : bool
        True: the lateral preference is taken from the moving threat when
        there is one, not from the largest PoC (in a corridor a side wall).
    escape_closing : float
        1.0, score penalty ``T_m max(0, cos(a - a_m))`` on escape directions
        toward the moving threat ``a_m``; it also voids the hysteresis when
        the held direction lies within ``moving_sector`` of it.
    escape_moving_spread : int
        1 segment each side by which a closing segment's mark is widened (a
        person spans two to three 11.25 deg segments at 1-2 m).
    avoid_yaw_rate : float
        0 rad/s: the avoid variant holds its heading. A constant rotation
        sweeps the 45 deg blind wedges, where the cage's chaser comes from
        (60 deg/s: cage 13.6 s against 6.4 s, maze 13.6 s, 60 dev seeds),
        but turns a person walking in from the front into a blind wedge
        (avoid-through at 3 m/s: 0 of 30 against 30 of 30). Not kept.
    closing_filter : float
        0.5, smoothing factor of the per-segment closing speed (weight of the
        new finite difference of the free distance).
    closing_min : float
        0.5 m/s. Closing speeds below it are noise or the drone's own
        mismatch. (The per-segment closing speeds enter only the escape choice;
        fed into the obstacle rows' closing term as well they shrank the
        half-spaces on noise and cost avoid-through at 2.5 m/s 4 of 8 dev
        seeds.)
    w_slack_obs, w_slack_obs2 : float
        100, 100: linear and quadratic penalty on the obstacle slack. The slack
        only exists so the QP stays feasible when the drone is already inside a
        margin (it must then back out as fast as the limits allow). 1000, 1000
        (the first two comparisons) made the QP stiff for a fixed-iteration
        ADMM (docs/codegen.md: duals ~1000 on the active rows): on the
        recorded flights at 20 iterations the embedded solver's command error
        was median 2.5e-3, p95 0.19, max 0.49; with 100, 100 (and the rho
        re-searched for them) 1.1e-4, 0.010, 0.23
        (``python scripts/rho_heldout.py --searched``). With the margin
        0.35 -> 0.4 m the closed loop on dev seeds 20000+ is unchanged within
        the noise: maze 14.0 -> 15.9 s (Wilcoxon p = 0.31), cage 6.4 -> 5.9 s
        (p = 0.59), 60 seeds; avoid-stop and avoid-through at 2 and 3 m/s,
        avoid-wall at 2, 2.5 and 3 m/s identical, open space 33.2 -> 31.5 s
        (p = 0.61), detection 25 -> 24 of 30, focus 1 m 23 -> 25 of 30
        (McNemar p = 0.62), 30 seeds. ``python scripts/mpc_dev.py CELLS
        --seed0 20000 --seeds 60 --against margin=0.35 --against
        w_slack_obs=1000.0 --against w_slack_obs2=1000.0``.
    w_slack_view, w_slack_view2 : float
        20, 200: linear and quadratic penalty on the view slack (rad).
    inf_bound : float
        1e30, OSQP's infinity; finite in float32 (for the C of issue 6).
    osqp_max_iter : int
        4000. Python only: OSQP stops earlier at its tolerances.
    osqp_eps_abs, osqp_eps_rel : float
        1e-5, 1e-5. Tight enough that the KKT residual tests mean something.
    osqp_rho : float
        0.1, OSQP's initial step (adaptive rho stays on in Python).
    """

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
    margin: float = 0.4
    margin_moving: float = 0.6
    moving_sector: float = math.radians(50.0)
    range_cap: float = 4.0
    blind_free: float = 1.5
    half_view: float = math.radians(15.0)
    omega_max: float = 6.0
    bearing_alpha: float = 0.8
    omega_filter: float = 0.8
    w_v: float = 0.5
    w_u: float = 0.2
    w_du: float = 1.0
    w_dr: float = 2.0
    w_r: float = 0.02
    w_psi: float = 20.0
    w_poc: float = 25.0
    perception_rows: tuple[int, ...] = (0, 1, 2, 3, 4, 5, 6)
    escape_threshold: float = 0.3
    escape_width: int = 4
    escape_turn: float = 1.0
    escape_free: float = 0.2
    escape_lateral: float = 0.3
    ttc_horizon: float = 1.5
    ttc_head_on: bool = False
    escape_static_threshold: float = 0.95
    escape_static_gain: float = 1.0
    escape_threat_moving: bool = True
    escape_closing: float = 1.0
    escape_moving_spread: int = 1
    avoid_yaw_rate: float = 0.0
    closing_filter: float = 0.5
    closing_min: float = 0.5
    w_slack_obs: float = 100.0
    w_slack_obs2: float = 100.0
    w_slack_view: float = 20.0
    w_slack_view2: float = 200.0
    inf_bound: float = 1e30
    osqp_max_iter: int = 4000
    osqp_eps_abs: float = 1e-5
    osqp_eps_rel: float = 1e-5
    osqp_rho: float = 0.1

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, float) and not math.isfinite(v):
                raise ValueError(f"MpcSettings.{f.name}: must be finite, got {v}")
        if self.horizon < 2:
            raise ValueError("MpcSettings.horizon: at least 2")
        for name in ("dt", "tau_v", "tau_yaw", "max_speed", "max_yaw_rate", "max_accel"):
            if getattr(self, name) <= 0:
                raise ValueError(f"MpcSettings.{name}: must be positive")
        if any(not 0 <= k < self.horizon for k in self.budget_steps):
            raise ValueError("MpcSettings.budget_steps: steps in 0..N-1")
        for name in ("obstacle_steps", "view_steps"):
            if any(not 1 <= k <= self.horizon for k in getattr(self, name)):
                raise ValueError(f"MpcSettings.{name}: steps in 1..N")
        if not 0.0 <= self.escape_threshold < 1.0:
            raise ValueError("MpcSettings.escape_threshold: in [0, 1)")
        if not 1 <= self.escape_width <= 32:
            raise ValueError("MpcSettings.escape_width: 1..32 segments")
        if 32 % self.n_directions:
            raise ValueError("MpcSettings.n_directions: must divide the 32 segments")

    def to_dict(self) -> dict:
        """Plain-dict form, for logs and settings hashes."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}
