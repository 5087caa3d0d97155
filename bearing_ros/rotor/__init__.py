"""The rotor drop, free of ROS: a rigid rotor held by AMBs falls onto its two auxiliary bearings (docs/drop.md).

parameters (the rotor) -> dynamics (equations of motion, the compiled stepper, on model.rotor_contact,
model.transient and model.thermal) -> whirl (backward whirl from an orbit) -> drop (the simulator and its result)
-> recording (the drop as a recording in the node's layout). Above model/ and recording/; nothing below imports it.
"""
from .drop import DropOptions, DropResult, DropSimulator, simulate_drop
from .parameters import PLANE_NAMESPACES, PLANES, RotorParameters, load_rotor_file
from .whirl import WhirlCriterion, WhirlEvent, backward_whirl

__all__ = ['DropOptions', 'DropResult', 'DropSimulator', 'PLANES', 'PLANE_NAMESPACES', 'RotorParameters',
           'WhirlCriterion', 'WhirlEvent', 'backward_whirl', 'load_rotor_file', 'simulate_drop']
