"""Prediction model: the flight loop's linearised response, discretised with
python-control, condensed over the horizon, and its LQR terminal weights.

State ``x = (px, py, vx, vy, psi, r)`` in the body frame frozen at the current
frame (an inertial frame for the horizon: position and yaw start at zero),
input ``u = (ux, uy, ur)`` the hover setpoint. Per axis
``v' = (u - v) / tau_v``, ``p' = v``; yaw ``r' = (ur - r) / tau_yaw``, ``psi' = r``.
"""
from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

from catchme.mpc.settings import MpcSettings

NX, NU = 6, 3
PX, PY, VX, VY, PSI, R = range(NX)


def continuous(settings: MpcSettings) -> control.StateSpace:
    """The continuous-time model as a ``control.StateSpace`` (outputs: the state)."""
    a = np.zeros((NX, NX))
    b = np.zeros((NX, NU))
    a[PX, VX] = a[PY, VY] = a[PSI, R] = 1.0
    a[VX, VX] = a[VY, VY] = -1.0 / settings.model.tau_v
    a[R, R] = -1.0 / settings.model.tau_yaw
    b[VX, 0] = b[VY, 1] = 1.0 / settings.model.tau_v
    b[R, 2] = 1.0 / settings.model.tau_yaw
    return control.ss(a, b, np.eye(NX), np.zeros((NX, NU)))


@dataclass(frozen=True)
class Prediction:
    """Condensed prediction ``x_k = Phi[k] x0 + Gamma[k] U`` for k = 0..N.

    Attributes
    ----------
    ad, bd : numpy.ndarray
        Zero-order-hold discretisation, shapes (6, 6) and (6, 3).
    phi : numpy.ndarray
        Shape (N+1, 6, 6), ``ad ** k``.
    gamma : numpy.ndarray
        Shape (N+1, 6, 3N); ``U = (u_0, ..., u_{N-1})`` stacked.
    p_v, p_yaw : numpy.ndarray
        LQR terminal weights: (1, 1) for each velocity axis, (2, 2) for (psi, r).
    """

    ad: np.ndarray
    bd: np.ndarray
    phi: np.ndarray
    gamma: np.ndarray
    p_v: np.ndarray
    p_yaw: np.ndarray


def prediction(settings: MpcSettings) -> Prediction:
    """Discretise (``control.c2d``, zero-order hold) and condense the model."""
    m, c = settings.model, settings.cost
    sysd = control.c2d(continuous(settings), m.dt, method="zoh")
    ad, bd = np.asarray(sysd.A), np.asarray(sysd.B)
    n = m.horizon
    phi = np.zeros((n + 1, NX, NX))
    gamma = np.zeros((n + 1, NX, NU * n))
    phi[0] = np.eye(NX)
    for k in range(1, n + 1):
        phi[k] = ad @ phi[k - 1]
        gamma[k] = ad @ gamma[k - 1]
        gamma[k][:, NU * (k - 1):NU * k] += bd
    # Terminal cost: the infinite-horizon LQR cost-to-go of the stage weights,
    # velocity axis (Q = w_v on v, R = w_u on u) and yaw error (Q = w_psi on
    # psi, R = w_r on ur); it stands in for the steps beyond the horizon.
    _, p_v, _ = control.dlqr(ad[VX:VX + 1, VX:VX + 1], bd[VX:VX + 1, 0:1], [[c.w_v]], [[c.w_u]])
    yi = [PSI, R]
    _, p_yaw, _ = control.dlqr(ad[np.ix_(yi, yi)], bd[yi, 2:3], np.diag([c.w_psi, 0.0]), [[c.w_r]])
    return Prediction(ad, bd, phi, gamma, np.asarray(p_v), np.asarray(p_yaw))


def propagate(x: np.ndarray, u: np.ndarray, settings: MpcSettings, pred: Prediction | None = None) -> np.ndarray:
    """One frame of the discrete model (the state estimate's update)."""
    pred = pred or prediction(settings)
    return pred.ad @ x + pred.bd @ u
