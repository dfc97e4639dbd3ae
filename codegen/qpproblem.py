"""A parametric QP with constant matrices, the generator's input.

``min 1/2 x'Px + q'x  s.t.  l <= Ax <= u`` with P and A constant; q, l and u
come from a parameter vector p through a CasADi Function ``pack: p -> (q, l,
u)``, which is generated as C too. Its sources are ``catchme.codegen.problem`` (the
registry: the MPC's QP and the documented test QP).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

INF = 1e30  # OSQP's infinity, finite in float32


@dataclass
class QpProblem:
    """A parametric QP with constant matrices.

    Attributes
    ----------
    name : str
        Short identifier (``"mpc"`` or ``"test"``).
    P, A : numpy.ndarray
        Dense copies of the constant Hessian (n, n) and constraint matrix (m, n).
    pack : casadi.Function
        ``p -> (q, l, u)``; SX, so it can be generated as C.
    p_lo, p_hi, p_nominal : numpy.ndarray
        Range each parameter is clamped to in C, and the value a NaN becomes.
    sample : callable
        ``sample(rng, k) -> (k, n_p)`` array of plausible parameter vectors.
    n_out : int
        Leading entries of x that form the command (all of x for a test QP).
    row_blocks : dict
        Block name -> slice of rows (for a per-row rho); empty: one block.
    rho : tuple or None
        ``(base, {block: multiplier})``, the per-row rho found offline
        (``admm.search_rho``); None: ``admm.tune_rho`` picks one scalar.
    """

    name: str
    P: np.ndarray
    A: np.ndarray
    pack: ca.Function
    p_lo: np.ndarray
    p_hi: np.ndarray
    p_nominal: np.ndarray
    sample: object = field(repr=False)
    n_out: int = 0
    row_blocks: dict = field(default_factory=dict)
    rho: tuple | None = None

    def rho_rows(self, base: float, mult: dict | None = None) -> np.ndarray:
        """Per-row rho: ``base`` times each block's multiplier (1 if absent)."""
        r = np.full(self.m, float(base))
        for name, k in (mult or {}).items():
            r[self.row_blocks[name]] *= k
        return r

    @property
    def n(self) -> int:
        return self.P.shape[0]

    @property
    def m(self) -> int:
        return self.A.shape[0]

    @property
    def n_p(self) -> int:
        return self.p_lo.size

    def vectors(self, params: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, l, u) for one parameter vector, or stacked (k, .) for k of them."""
        params = np.atleast_2d(params)
        out = self.pack.map(params.shape[0])(params.T)
        q, l, u = (np.ascontiguousarray(np.asarray(o).T) for o in out)
        return (q[0], l[0], u[0]) if params.shape[0] == 1 else (q, l, u)
