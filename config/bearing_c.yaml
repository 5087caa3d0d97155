# Bearing C: every bearing parameter of bearing_ros (SI units).
# Generated from bearing_ros.model.parameters; a custom bearing is a copy of this file with other values.
/**:
  ros__parameters:
    name: C
    inner_race_radius_m: 0.04  # inner race radius R at the ball contact [m]; Table 1 of the paper
    inner_race_thickness_m: 0.005  # inner race thickness d; the rotor touches the bore at R - d [m]; Table 1 of the paper
    inner_race_width_m: 0.02  # inner race axial width [m]; Table 1 of the paper
    inner_race_inertia_kg_m2: 0.000258  # polar inertia I_I of the inner race [kg m^2]; Table 1 of the paper
    ball_radius_m: 0.0034  # ball radius r [m]; Table 1 of the paper
    ball_mass_kg: 0.0013  # mass m_b of one ball [kg]; Table 1 of the paper
    ball_count: 30  # number of balls N (40 full complement, 30 with separator); Table 1 of the paper
    rotor_race_clearance_m: 0.00075  # radial clearance c between rotor and race bore [m]; Table 1 of the paper
    youngs_modulus_pa: 228000000000.0  # Young's modulus E of races and balls [Pa]; Table 1 of the paper
    rotor_race_friction: 0.1  # sliding friction coefficient mu at the rotor-race contact; Table 1 of the paper
    poisson_ratio: 0.3  # Poisson's ratio of bearing steel; bearing steel
    has_separator: true  # true: balls in a separator (C, D); false: full complement (A, B); paper text
    separator_mass_kg: 0.005  # separator mass m_c, as a thin ring at the pitch radius [kg]; chosen: a light polymer/brass separator of this size
    inner_groove_conformity: 0.52  # inner groove radius / ball diameter; Harris, Rolling Bearing Analysis: typical deep-groove value
    outer_groove_conformity: 0.52  # outer groove radius / ball diameter; Harris, Rolling Bearing Analysis: typical deep-groove value
    race_bending_thickness_m: 0.0  # ring thickness used for bending stiffness (a plain rectangle from the bore outwards); 0 = automatic: the grooved section, the inner_race_thickness_m ring less a 0.2 D deep ball groove (see load_distribution.race_section) [m]; chosen
    internal_clearance_m: 0.0  # radial internal clearance between balls and races [m]; chosen: zero clearance, as in the Stribeck reference
    race_mounting: flexible  # flexible: race loaded by the rotor through its bore (auxiliary bearing); rigid: shaft-mounted race (comparison); paper text
    traction_model: dry  # traction law at ball-race contacts (paper Fig. 3a dry, 3b EHL); paper text
    ball_race_friction: 0.25  # dry: Coulomb coefficient at ball-race contacts (gross sliding); MODEL_NOTES range 0.1-0.3 for dry steel
    creep_coefficient: 100.0  # dry: linear creep slope d(T/P)/d(slip ratio); Kalker: G a b C11 / P ~ 100-200 for these Hertz contacts at 100-1000 N
    high_speed_friction_fraction: 0.25  # dry contacts: Coulomb coefficient at high sliding speed over its low-speed value (velocity weakening by flash heating; 1 = constant Coulomb friction); chosen: dry steel friction falls with sliding speed (Bowden & Tabor; Montgomery 1976)
    friction_weakening_speed_m_s: 30.0  # dry contacts: sliding speed at which the Coulomb coefficient has fallen half-way to its high-speed value [m/s]; chosen
    ehl_limiting_traction: 0.06  # EHL: limiting traction coefficient of the lubricant; MODEL_NOTES range 0.05-0.1
    ehl_slip_speed_m_s: 0.5  # EHL: sliding speed at which traction reaches tanh(1) of its limit [m/s]; chosen
    ball_ball_friction: 0.3  # friction coefficient at ball-ball contacts (full complement); chosen: dry steel 0.1-0.3; lubricated lower
    ball_separator_friction: 0.15  # friction coefficient at ball-pocket contacts (separator); chosen
    sliding_reference_speed_m_s: 0.05  # sliding speed over which ball-ball and ball-pocket friction rises linearly to its Coulomb value (micro-slip) [m/s]; chosen
    idle_drag_torque_n_m: 0.005  # drag torque of seals and lubricant on the free-running race (W = 0) [N m]; chosen: order of a small sealed bearing's running torque
    idle_viscous_drag_n_m_s: 2.0e-06  # speed-proportional part of the idle drag torque [N m s]; chosen
    minimum_rolling_speed_m_s: 0.05  # floor on the rolling speed used in creep ratios [m/s]; chosen
