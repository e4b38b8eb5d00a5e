"""Control core: the head-on-IABs plant, per-step schedule QP, time-domain simulation and the
closed loop with a simulated tracker (DESIGN.md "Dynamics"; docs/control.md;
docs/model/dynamics.md).

Pure numeric: numpy / scipy / osqp / cvxpy; SI units; no file or terminal I/O.
"""
