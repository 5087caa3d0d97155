# Rotor example: every rotor parameter of bearing_ros's drop model (SI units).
# Generated from bearing_ros.rotor.parameters; a machine of your own is a copy with other values.
rotor:
  name: example
  mass_kg: 50.0  # rotor mass [kg]; estimate: the example machine (docs/drop.md "The example machine")
  transverse_inertia_kg_m2: 3.0  # moment of inertia about a transverse axis through the centre of mass [kg m^2]; estimate: the example machine (docs/drop.md "The example machine")
  polar_inertia_kg_m2: 0.25  # polar moment of inertia about the spin axis [kg m^2]; estimate: the example machine (docs/drop.md "The example machine")
  drive_end_position_m: 0.25  # axial position of the drive-end auxiliary bearing plane (the example's centre of mass lies towards the drive end, its coupling and impeller: that bearing carries 64 % of the weight) [m]; estimate: the example machine (docs/drop.md "The example machine")
  non_drive_end_position_m: -0.45  # axial position of the non-drive-end auxiliary bearing plane [m]; estimate: the example machine (docs/drop.md "The example machine")
  drive_end_clearance_m: 0.0  # rotor-race radial clearance at the drive end; 0 = the bearing's own rotor_race_clearance_m (the journal radius follows: bore radius - clearance) [m]; the bearing
  non_drive_end_clearance_m: 0.0  # rotor-race radial clearance at the non-drive end; 0 = the bearing's own [m]; the bearing
  machine_axis: horizontal  # horizontal: gravity loads the bearings; vertical: gravity acts along the axis (a thrust bearing carries it) and not in the bearing planes; estimate: the example machine (docs/drop.md "The example machine")
  gravity_m_s2: 9.80665  # gravitational acceleration [m/s^2]; standard gravity
  gravity_direction_rad: -1.5707963267948966  # direction of gravity in the bearing planes (horizontal machine), from +x counter-clockwise; -pi/2 = -y, the frame's y axis up [rad]; REP 103 frames
  unbalance_kg_m: 0.0  # unbalance: mass x eccentricity (ISO 21940 G6.3 for this rotor at 3066 rad/s is 1.0e-4 kg m) [kg m]; estimate: the example machine (docs/drop.md "The example machine")
  unbalance_phase_rad: 0.0  # angle of the unbalance from +x at the start [rad]; estimate: the example machine (docs/drop.md "The example machine")
  unbalance_position_m: 0.0  # axial position of the unbalance [m]; estimate: the example machine (docs/drop.md "The example machine")
  static_load_n: 0.0  # a static side load on the rotor at its centre of mass, beside gravity (process or magnetic pull; a vertical machine's only radial load), carried by the AMBs until they fail [N]; estimate: the example machine (docs/drop.md "The example machine")
  static_load_direction_rad: -1.5707963267948966  # direction of the static side load in the bearing planes, from +x counter-clockwise [rad]; estimate: the example machine (docs/drop.md "The example machine")
  drive_torque_n_m: 0.0  # motor torque on the spin during the drop (0: the drive is off and the rotor coasts on its bearings) [N m]; estimate: the example machine (docs/drop.md "The example machine")
  amb_drive_end_position_m: 0.15  # axial position of the drive-end AMB [m]; estimate: the example machine (docs/drop.md "The example machine")
  amb_non_drive_end_position_m: -0.35  # axial position of the non-drive-end AMB [m]; estimate: the example machine (docs/drop.md "The example machine")
  amb_stiffness_n_m: 2000000.0  # proportional gain of each AMB's PD control (net of the bearing's negative stiffness): the rigid-body modes at about 45 Hz [N/m]; estimate: the example machine (docs/drop.md "The example machine")
  amb_damping_n_s_m: 4000.0  # derivative gain of each AMB's PD control: damping ratio about 0.28 of the translational mode [N s/m]; estimate: the example machine (docs/drop.md "The example machine")
  amb_fail_time_s: 0.02  # the AMBs fail at this time; before it they hold the rotor centred and carry its weight (the integral action at equilibrium) [s]; estimate: the example machine (docs/drop.md "The example machine")
  amb_residual_fraction: 0.0  # fraction of the AMB force left after the failure (0: none); estimate: the example machine (docs/drop.md "The example machine")
  friction_regularisation_speed_m_s: 0.01  # slip speed below which the rotor-race friction falls linearly to zero (Coulomb above it); small against the drop's slip speeds of metres per second [m/s]; chosen (docs/drop.md "Friction")
