"""The Cole-Keogh-Burrows auxiliary-bearing model, free of ROS.

parameters -> load_distribution (g(theta)) -> traction -> quasi_static (eqs. 1-9) -> accel_map -> transient.
"""
