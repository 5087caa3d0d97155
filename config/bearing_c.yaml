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
    ring_closure: clearance  # full-complement ring closure of the quasi-static model: clearance = the ring's real circumferential clearance, per-ball orbit speeds and Hertz ball-ball contacts (the default; agrees with direct integration); rigid = one cage speed and one open contact, min H = 0 (the paper's closure). Bearings with a separator (has_separator) are closed by the separator and ignore it; docs/validation.md, the clearance default (issue 11)
    ball_race_friction: 0.25  # dry: Coulomb coefficient at ball-race contacts (gross sliding); docs/model.md "Traction": range 0.1-0.3 for dry steel
    creep_coefficient: 100.0  # dry: linear creep slope d(T/P)/d(slip ratio); Kalker: G a b C11 / P ~ 100-200 for these Hertz contacts at 100-1000 N
    high_speed_friction_fraction: 0.25  # dry contacts: Coulomb coefficient at high sliding speed over its low-speed value (velocity weakening by flash heating; 1 = constant Coulomb friction); chosen: dry steel friction falls with sliding speed (Bowden & Tabor; Montgomery 1976)
    friction_weakening_speed_m_s: 30.0  # dry contacts: sliding speed at which the Coulomb coefficient has fallen half-way to its high-speed value [m/s]; chosen
    ehl_limiting_traction: 0.06  # EHL: limiting traction coefficient of the lubricant; docs/model.md "Traction": range 0.05-0.1
    ehl_slip_speed_m_s: 0.5  # EHL: sliding speed at which traction reaches tanh(1) of its limit [m/s]; chosen
    ball_ball_friction: 0.3  # friction coefficient at ball-ball contacts (full complement); chosen: dry steel 0.1-0.3; lubricated lower
    ball_separator_friction: 0.15  # friction coefficient at ball-pocket contacts (separator); chosen
    sliding_reference_speed_m_s: 0.05  # sliding speed over which ball-ball and ball-pocket friction rises linearly to its Coulomb value (micro-slip) [m/s]; chosen
    idle_drag_torque_n_m: 0.005  # drag torque of seals and lubricant on the free-running race (W = 0) [N m]; chosen: order of a small sealed bearing's running torque
    idle_viscous_drag_n_m_s: 2.0e-06  # speed-proportional part of the idle drag torque [N m s]; chosen
    minimum_rolling_speed_m_s: 0.05  # floor on the rolling speed used in creep ratios [m/s]; chosen
    ambient_temperature_k: 293.15  # ambient temperature: the fixed node of the thermal network, the start temperature of every body and the temperature at which the cold clearances hold [K]; chosen: 20 C machine room
    steel_density_kg_m3: 7840.0  # density of the races, balls and journal sleeve (100Cr6 / 52100) [kg/m^3]; Thermca library thermca/lib/solids.py, 100Cr6 (THERMAL_AND_LIFE_NOTES)
    steel_specific_heat_j_kg_k: 461.0  # specific heat of 100Cr6 at 20 C, held constant (it rises about 0.1 %/K: the lumped rise is over-predicted by about 5 % at 100 K, 13 % at 300 K) [J/(kg K)]; Thermca library thermca/lib/solids.py, 100Cr6 (THERMAL_AND_LIFE_NOTES)
    steel_conductivity_w_m_k: 33.0  # thermal conductivity of 100Cr6 (Peclet numbers of the rotor-race heat partition) [W/(m K)]; Thermca library thermca/lib/solids.py, 100Cr6 (THERMAL_AND_LIFE_NOTES)
    thermal_expansion_per_k: 1.15e-05  # linear thermal expansion coefficient of races, balls and journal [1/K]; 52100 bearing steel 11.5-12.5e-6 /K (THERMAL_AND_LIFE_NOTES, recalled); low end
    separator_specific_heat_j_kg_k: 380.0  # specific heat of the separator, lumped with the balls [J/(kg K)]; brass ~380 J/(kg K) (handbook value, recalled); a polymer separator ~1500
    outer_race_thickness_m: 0.005  # outer race radial thickness outside its raceway (radius R + 2r); its width is inner_race_width_m [m]; chosen: equal to the inner race thickness d (Table 1 gives no outer race)
    journal_thickness_m: 0.005  # radial thickness of the rotor's touchdown sleeve (journal) inside its surface radius R - d - c [m]; chosen
    journal_width_m: 0.03  # axial width of the touchdown sleeve [m]; chosen: wider than the race (20 mm) to allow axial float
    journal_rotor_conductance_w_k: 10.0  # sleeve to rotor shaft conductance (shrink fit); the shaft is a heat sink at ambient [W/K]; estimate: fit contact conductance 2e3 W/(m^2 K) over the sleeve bore 2 pi x 29.25 mm x 30 mm = 5.5e-3 m^2
    ball_race_conductance_speed_rad_s: 1000.0  # race speed at which the speed-dependent ball-race conductance (Schaeffler) is evaluated and then held fixed, so the network stays linear [rad/s]; chosen: mid-range of a touchdown (the conductance is -14 % at 100 rad/s, +6 % at 3000 rad/s, -53 % at rest)
    outer_race_fit_conductance_w_m2_k: 5000.0  # contact conductance of the outer race to housing fit, over the outer race's outside cylinder [W/(m^2 K)]; steel interfaces ~4e3-3e4 W/(m^2 K) (Incropera, contact resistance table, recalled); low end for a slip fit
    housing_mass_kg: 2.0  # mass of the bearing housing (one lumped node) [kg]; estimate: cast-iron ring 150 mm OD x 30 mm around the outer race
    housing_specific_heat_j_kg_k: 460.0  # specific heat of the housing [J/(kg K)]; Thermca library, cast iron GJL-300 (THERMAL_AND_LIFE_NOTES)
    housing_surface_area_m2: 0.03  # housing surface exposed to the surroundings (convection, radiation) [m^2]; estimate: outer cylinder and faces of the 150 mm x 30 mm ring
    housing_convection_w_m2_k: 10.0  # convection coefficient housing to air (not used in vacuum) [W/(m^2 K)]; natural convection in air 2-25 W/(m^2 K) (Incropera, recalled)
    housing_emissivity: 0.3  # emissivity of the housing surface (radiation, linearised at ambient); machined / lightly oxidised cast iron 0.2-0.6 (recalled)
    housing_mount_conductance_w_k: 2.0  # conductance of the housing into the machine frame (at ambient) [W/K]; chosen
    machine_in_vacuum: false  # true: no convection, the housing loses heat by radiation and its mount only; chosen: a machine in air
    cold_internal_clearance_m: 2.0e-05  # radial internal clearance of the mounted bearing at ambient, for the thermal growth and seizure prediction only (internal_clearance_m is the mechanical model's, zero by choice) [m]; ISO 5753-1 Normal group (CN), deep-groove bearings, bore over 65 to 80 mm: 10-30 um (recalled; SKF catalogue table); mid value
    material_limit_temperature_k: 473.15  # temperature of the journal, a race or the balls above which the steel's properties no longer hold and the model's state is outside its validity (material_limit): 52100 is tempered at about 160-180 C and softens for good above about 175-200 C [K]; THERMAL_AND_LIFE_NOTES "Limits" (recalled; '400 F can anneal the ring and ball materials', read); the top of the softening range, 200 C
    rotor_race_heat_partition: blok  # split of the rotor-race sliding heat between journal and inner race: blok = equal-material Blok/Jaeger partition by the surface speeds relative to the contact (Tian-Kennedy form); fixed = journal_heat_fraction; Blok 1937 / Jaeger 1942 (recalled); Tian & Kennedy, J. Tribology 116 (1994) (recalled)
    journal_heat_fraction: 0.5  # journal share of the rotor-race heat when rotor_race_heat_partition = fixed; chosen: equal split
    support_stiffness_n_m: 50000000.0  # radial stiffness of the housing and its mount behind the outer race, in series with the bearing's own load-deflection and the journal-bore line contact [N/m]; estimate: auxiliary bearing housings 1e7-1e8 N/m (ROTOR_DROP_NOTES); machine data
    support_damping_n_s_m: 3500.0  # radial damping of the support, a dashpot beside support_stiffness_n_m [N s/m]; estimate: damping ratio 5 % of 25 kg on 5e7 N/m, 2 x 0.05 x sqrt(5e7 x 25) (ROTOR_DROP_NOTES: a few %); machine data
