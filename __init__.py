"""catchme: nano-drones that escape moving obstacles with four 8x8 ToF sensors.

One import name, a subpackage per room, each arrow one way:
:mod:`catchme.policy` (the thesis's heuristic) <- :mod:`catchme.mpc` (the MPC)
<- :mod:`catchme.codegen` (its embedded C) <- :mod:`catchme.eval` (simulator,
harness, studies, command line).
"""
__version__ = "0.1.0"
