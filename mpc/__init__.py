"""The PoC-histogram MPC (issue 5): a small condensed QP coupling yaw focus
with planar velocity, built with CasADi, solved with OSQP (docs/mpc.md)."""
from catchme.mpc.settings import MpcSettings
from catchme.mpc.qp import N_PARAMS, PARAMS, build, layout, n_params, param_slices
from catchme.mpc.packing import pack
from catchme.mpc.solver import OsqpSolver, kkt_residuals, qp_function, qp_vectors
from catchme.mpc.policy import MpcPolicy

__all__ = ["MpcPolicy", "MpcSettings", "N_PARAMS", "n_params", "OsqpSolver", "PARAMS", "build", "kkt_residuals",
           "layout", "pack", "param_slices", "qp_function", "qp_vectors"]
