"""``MpcPolicy``: the heuristic's perception (as flown by default), then one QP
per frame that plans planar velocity and yaw rate together (same interface as
HeuristicPolicy)."""
from __future__ import annotations

import math

import numpy as np

from catchme.mpc.model import NU
from catchme.mpc.escape import escape_weights, segment_closing, ttc_threat
from catchme.mpc.packing import VEL_BOUND_CAP, pack, wrap
from catchme.mpc.safety import SafetyLayer, body_velocity, qp_bounds, seen_free
from catchme.mpc.settings import MpcSettings
from catchme.mpc.solver import OsqpSolver, SolveResult
from catchme.mpc.wedges import WedgeKeeper, WedgeSettings, closing_bearing
from catchme.policy.avoidance import N_SEGMENTS, SEGMENT_ANGLES
from catchme.policy.decision import Decider, Decision
from catchme.policy.frames import SENSOR_ANGLES
from catchme.policy.inputs import InputGuard
from catchme.policy.perception import Perceiver
from catchme.policy.settings import HeuristicSettings
from catchme.policy.types import Command, Perception, State

VARIANTS = ("full", "avoid", "focus")
PERCEPTIONS = ("as_flown", "as_python_controller", "as_written")


class MpcPolicy:
    """The PoC-histogram MPC (issue 5; docs/mpc.md).

    Parameters
    ----------
    settings : MpcSettings, optional
    variant : {"full", "avoid", "focus"}
        ``full``: detection and focus tracking, the yaw planned to keep the
        object in view (search rotation in SEARCH). ``avoid``: avoidance alone,
        no detection (``Perceiver(detect=False)``), yaw held. ``focus``: the
        counterpart of the heuristic's focus-only variant for the focus test:
        as ``full`` but without translation (no escape cost, obstacle rows at
        the range cap, the commanded vx, vy set to 0); only the yaw is planned.
    heuristic_settings : HeuristicSettings, optional
        For the perception and decision stages, the search rotation rate and
        the fallback. Default: the reading named by ``perception`` with
        ``histogram={"rows": settings.perception_rows}``.
    perception : {"as_flown", "as_python_controller", "as_written"}
        Which reading of the heuristic's stages the default
        ``heuristic_settings`` take: ``HeuristicSettings.as_flown`` (the C app
        of the thesis's flights; like for like with the ``thesis`` policies),
        ``HeuristicSettings.as_python_controller`` (the Python controller's
        histogram and decision, the reading the ``thesis`` label flies in the
        focus protocol) or ``HeuristicSettings.as_written`` (the prose
        reading, the MPC's perception before issue 13).
    solver : "osqp" or object
        ``"osqp"``: ``OsqpSolver(settings)``. An object: anything with
        ``solve(params) -> SolveResult``, e.g. the generated embedded C
        solver ``catchme.codegen.policy_solver.CSolverAdapter(settings)`` (built by
        the caller: ``mpc`` never imports ``codegen``).
    wedges : WedgeSettings, optional
        The blind-wedge keeper (``catchme.mpc.wedges``; off by default, docs/mpc.md
        "Blind gaps"): after the tracked object (full) or a closing segment
        (avoid) was seen, the yaw reference puts the nearest sensor axis on
        it, in place of the search rotation or the held heading.

    Notes
    -----
    The hover-setpoint interface gives the policy no velocity feedback, so the
    velocity and yaw-rate estimate is the model's response to the commands sent
    (an open-loop observer), kept in the world frame with the measured yaw and
    rotated into the body frame at each frame.

    Every frame the heuristic's decision stage (``catchme.policy.decision.Decider``)
    runs on the same perception, as in the C app: its ``avoiding`` goes to
    ``Perceiver.end_frame`` (with the as-flown ``FocusExit.QUIET_FRAMES``
    quiet frames end FOCUS) and its velocity is the fallback. On a failed
    solve (status not solved, a raising solver, a result that is not a
    ``SolveResult``, a non-finite command) the command is that velocity with
    zero yaw rate; ``diagnostics()["fallback"]`` flags the step and
    ``["fallbacks"]`` counts them. ``diagnostics()["command_before_safety"]``
    is the bounded command (vx, vy, yaw rate) the safety layer was given, the
    flown one its output. The command's planar speed is at most
    ``max_speed`` (the vector is scaled, its direction kept) and its yaw
    rate within ``max_yaw_rate``, fallback included.
    """

    def __init__(self, settings: MpcSettings | None = None, variant: str = "full",
                 heuristic_settings: HeuristicSettings | None = None, solver="osqp",
                 perception: str = "as_flown", wedges: WedgeSettings | None = None):
        self.settings = settings or MpcSettings()
        if variant not in VARIANTS:
            raise ValueError(f"MpcPolicy: variant must be one of {VARIANTS}, got {variant!r}")
        if perception not in PERCEPTIONS:
            raise ValueError(f"MpcPolicy: perception must be one of {PERCEPTIONS}, got {perception!r}")
        self.variant, self.perception_reading = variant, perception
        reading = getattr(HeuristicSettings, perception)
        rows = tuple(self.settings.perception_rows)
        self.heuristic_settings = heuristic_settings or reading(histogram={"rows": rows})
        self.perceiver = Perceiver(self.heuristic_settings, detect=variant != "avoid")
        self.decider = Decider(self.heuristic_settings)
        if isinstance(solver, str) and solver == "osqp":
            self.solver = OsqpSolver(self.settings)
        elif hasattr(solver, "solve"):
            self.solver = solver
        else:
            raise ValueError(f"MpcPolicy: unknown solver {solver!r}")
        self.inputs = InputGuard(self.settings.model.dt)
        self.safety = SafetyLayer(self.settings.safety)
        self.wedges = WedgeKeeper(wedges)
        self.fallbacks = 0
        self.reset()

    def reset(self) -> None:
        """Forget everything but the counters of a policy's lifetime (fallbacks)."""
        self.perceiver.reset()
        self.inputs.reset()
        self.safety.reset()
        self.wedges.reset()
        self.decider.reset()
        self.decision: Decision | None = None
        self._v_world = np.zeros(2)
        self._r = 0.0
        self._omega = 0.0
        self._last_obj: tuple | None = None  # (filtered world bearing, t, sensor)
        self._escape = -1  # last escape segment (body frame of its frame), -1 none
        self._escape_yaw = 0.0
        self._free_prev: np.ndarray | None = None
        self._closing = np.zeros(N_SEGMENTS)
        self._want_world = np.zeros(2)
        self.command = Command()
        self.command_before_safety: Command | None = None
        self.perception: Perception | None = None
        self.result: SolveResult | None = None
        self.params: np.ndarray | None = None
        self.used_fallback = False

    def start_focus(self, sensor: int) -> None:
        """Begin the next flight in FOCUS on ``sensor`` (0-3); call after
        :meth:`reset` (:meth:`catchme.policy.perception.Perceiver.start_focus`)."""
        self.perceiver.start_focus(sensor)

    @property
    def state(self) -> State:
        return self.perceiver.state

    def _observe(self, yaw: float, elapsed: float) -> tuple[np.ndarray, float]:
        """Advance the open-loop estimate by the last command; body-frame v, r."""
        s, c = self.settings.model, self.command
        a_v = math.exp(-elapsed / s.tau_v)
        a_r = math.exp(-elapsed / s.tau_yaw)
        cy, sy = math.cos(yaw), math.sin(yaw)
        u_w = np.array([cy * c.vx - sy * c.vy, sy * c.vx + cy * c.vy])
        self._v_world = a_v * self._v_world + (1 - a_v) * u_w
        self._r = a_r * self._r + (1 - a_r) * c.yaw_rate
        vb = np.array([cy * self._v_world[0] + sy * self._v_world[1],
                       -sy * self._v_world[0] + cy * self._v_world[1]])
        return vb, self._r

    def _yaw_reference(self, p: Perception, yaw: float, t: float):
        """(view_on, ref0, ref_rate): what the yaw should follow.

        In FOCUS an alpha-beta filter tracks the object's world bearing
        ``yaw + bearing`` (gains ``bearing_alpha``, ``omega_filter``): the
        reference is the filtered bearing from the sensor's centre and its
        rate. A frame without the object extrapolates the filter.
        """
        s = self.settings.yaw
        if self.variant == "avoid":  # no detection: hold the heading, or sweep the blind wedges
            return False, 0.0, s.avoid_yaw_rate
        if self.state is State.SEARCH:
            self._last_obj, self._omega = None, 0.0
            return False, 0.0, self.heuristic_settings.machine.search_yaw_rate
        tr = p.tracked
        if self._last_obj is not None:  # predict
            theta, t0, sensor = self._last_obj
            theta = theta + self._omega * (t - t0)
        if tr is not None:
            meas = yaw + tr.bearing
            if self._last_obj is None or self._last_obj[2] != tr.sensor:
                theta, self._omega = meas, 0.0
            else:
                e = wrap(meas - theta)
                dt = max(t - self._last_obj[1], 1e-3)
                theta = theta + s.bearing_alpha * e
                self._omega = float(np.clip(self._omega + s.omega_filter * e / dt, -s.omega_max, s.omega_max))
            self._last_obj = (wrap(theta), t, tr.sensor)  # wrapped: float32 (the C) keeps its resolution
        elif self._last_obj is None:
            return False, 0.0, 0.0
        else:
            self._last_obj = (wrap(theta), t, self._last_obj[2])
        sensor = self._last_obj[2]
        return True, wrap(theta - yaw - SENSOR_ANGLES[sensor]), self._omega

    def _previous_escape(self, yaw: float) -> int | None:
        """The last escape segment, re-expressed in the current body frame."""
        if self._escape < 0:
            return None
        a = SEGMENT_ANGLES[self._escape] + self._escape_yaw - yaw
        return int(np.floor((a % (2 * math.pi)) / (2 * math.pi / N_SEGMENTS))) % N_SEGMENTS

    def _expected(self, yaw: float) -> np.ndarray:
        """The last command the MPC asked for (before the layer), in the current body frame."""
        w = self._want_world
        cy, sy = math.cos(yaw), math.sin(yaw)
        return np.array([cy * w[0] + sy * w[1], -sy * w[0] + cy * w[1]])

    def _bounded(self, cmd: Command) -> Command:
        """Planar speed scaled to at most ``max_speed``, yaw rate clipped; hover if non-finite."""
        m = self.settings.model
        vx, vy, wz = cmd.vx, cmd.vy, cmd.yaw_rate
        if not all(math.isfinite(x) for x in (vx, vy, wz)):
            return Command()
        speed = math.hypot(vx, vy)
        if speed > m.max_speed:
            vx, vy = vx * m.max_speed / speed, vy * m.max_speed / speed
        return Command(float(vx), float(vy), float(np.clip(wz, -m.max_yaw_rate, m.max_yaw_rate)))

    def step(self, frames, yaw, t) -> Command:
        """One control step at a new frame set.

        Parameters
        ----------
        frames : array_like, shape (4, 8, 8)
            Distances (m), NaN (or any invalid value) for invalid zones.
        yaw : float
            The drone's yaw estimate (rad, CCW).
        t : float
            Frame time (s).

        Returns
        -------
        Command
            Body-frame vx, vy (m/s) and yaw rate (rad/s), finite and bounded.
        """
        s = self.settings
        yaw, t, elapsed = self.inputs.clean(yaw, t)
        p = self.perceiver.update(frames, yaw, t)
        v, r = self._observe(yaw, elapsed)
        view_on, ref0, ref_rate = self._yaw_reference(p, yaw, t)
        tr = p.tracked
        if self.variant == "focus":  # yaw only: nothing to escape, no obstacle rows
            free, weights, self._escape = np.full(N_SEGMENTS, np.inf), np.zeros(N_SEGMENTS), -1
        else:
            free = p.free_distance
            e = s.escape
            self._closing = segment_closing(free, self._free_prev, v, elapsed, self._closing, e)
            self._free_prev = free
            weights, self._escape, _ = escape_weights(
                p.smoothed, free, self._previous_escape(yaw), e, ttc_threat(free, self._closing, e, v),
                self._closing, range_cap=s.constraints.range_cap, moving_sector=s.constraints.moving_sector)
        self._escape_yaw = yaw
        if self.variant != "focus":  # a threat seen stays out of the blind wedges (catchme.mpc.wedges)
            seen = tr.bearing if tr is not None else (
                closing_bearing(self._closing, free, self.wedges.settings, r) if self.variant == "avoid" else None)
            keep = self.wedges.update(yaw, t, seen)
            if keep is not None and not view_on:  # FOCUS with the object keeps its own reference
                ref0, ref_rate = keep, 0.0
        d = self.decision = self.decider.step(p.smoothed, p.blind)  # the fallback; ends FOCUS (as flown)
        self.perceiver.end_frame(d.avoiding)
        # the safety layer (mpc/safety.py) remembers this frame where the zones look (not the
        # perception's segments); with constraints.layer_rows its bounds are the QP's first rows
        seen = seen_free(p.frames, s.perception_rows)
        self.safety.remember(seen, yaw, self._v_world, elapsed)
        vel_bound, yaw_lim = None, None
        if s.constraints.layer_rows and self.variant != "focus":  # focus: no translation, the layer idle
            want = self._expected(yaw)
            c = s.constraints
            speed = max(math.hypot(*want), math.hypot(self.command.vx, self.command.vy)) + c.layer_speed_margin
            vel_bound, yaw_lim = qp_bounds(seen, self.safety.memory, yaw, s.safety, body_velocity(self._v_world, yaw),
                                           want, speed, c.layer_tighten, VEL_BOUND_CAP, c.layer_near,
                                           c.layer_near_speed)
        self.params = pack(s, v, r, self.command.as_array(), p.smoothed, p.blind, free,
                           None if tr is None else tr.position, None if tr is None else tr.velocity,
                           view_on, ref0, ref_rate, weights, vel_bound=vel_bound, yaw_lim=yaw_lim)
        try:
            res = self.solver.solve(self.params)
        except Exception as e:  # noqa: BLE001 - a plug-in solver's failure is a fallback, not a crash
            res = SolveResult(np.full(NU, np.nan), np.zeros(0), f"raised: {type(e).__name__}: {e}", False, 0, 0.0)
        if not isinstance(res, SolveResult):
            res = SolveResult(np.full(NU, np.nan), np.zeros(0), f"returned {type(res).__name__}", False, 0, 0.0)
        u = _command(res)
        if u is None:
            self.fallbacks += 1
            self.used_fallback = True
            cmd = Command(d.vx, d.vy, 0.0)
        else:
            self.used_fallback = False
            cmd = Command(float(u[0]), float(u[1]), float(u[2]))
        if self.variant == "focus":
            cmd = Command(0.0, 0.0, cmd.yaw_rate)
        cmd = self._bounded(cmd)
        # the safety layer's command (mpc/safety.py), on the MPC's command and the fallback alike
        self.command_before_safety = cmd
        cy, sy = math.cos(yaw), math.sin(yaw)
        self._want_world = np.array([cy * cmd.vx - sy * cmd.vy, sy * cmd.vx + cy * cmd.vy])
        cmd = Command(*map(float, self.safety.command(cmd.as_array(), seen, yaw, self._v_world)))
        self.perception, self.result, self.command = p, res, cmd
        return cmd

    def diagnostics(self) -> dict:
        """The last step's internals, for logs and plots."""
        p, res = self.perception, self.result
        tr = None if p is None else p.tracked
        sl = None if self.params is None else self.params
        return {
            "state": self.state.value,
            "moving_sensor": self.perceiver.moving_sensor,
            "just_detected": self.perceiver.just_detected,
            "smoothed": None if p is None else p.smoothed.copy(),
            "tracked_bearing": None if tr is None else tr.bearing,
            "tracked_distance": None if tr is None else tr.distance,
            "solve_status": None if res is None else res.status,
            "solve_iterations": None if res is None else res.iterations,
            "solve_time": None if res is None else res.solve_time,
            "slack_obstacle": None if res is None or self.used_fallback else float(res.z[-2]),
            "slack_view": None if res is None or self.used_fallback else float(res.z[-1]),
            "escape_segment": self._escape,
            "fallback": self.used_fallback,
            "avoiding": None if self.decision is None else self.decision.avoiding,
            "fallbacks": self.fallbacks,
            "safety_active": self.safety.active,
            "safety_rules": None if self.safety.rules is None else dict(self.safety.rules),
            "command_before_safety": None if self.command_before_safety is None
            else (self.command_before_safety.vx, self.command_before_safety.vy, self.command_before_safety.yaw_rate),
            "params": None if sl is None else sl.copy(),
        }


def _command(res: SolveResult):
    """The first command (vx, vy, yaw rate) of a solve, or None when it is not
    usable: not ok, the wrong shape or not finite."""
    try:
        u = np.asarray(res.z, dtype=float).ravel()
    except (TypeError, ValueError):
        return None
    if not res.ok or u.size < NU or not np.all(np.isfinite(u[:NU])):
        return None
    return u[:NU]
