"""The Cole-Keogh-Burrows auxiliary-bearing model, free of ROS; it imports nothing above it.

parameters -> contact (Hertz) -> load_distribution (g(theta), eq. 6) -> traction (eqs. 8-9) -> solution, closures
(ring closures) -> quasi_static (eqs. 1-9, SolverOptions) -> continuation -> accel_map -> transient;
direct (direct time integration of every ball) uses parameters, contact, load_distribution and traction.
"""
