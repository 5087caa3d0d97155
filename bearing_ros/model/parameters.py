"""Bearing parameters: Table 1 of Cole, Keogh & Burrows plus every choice the paper leaves open.

Every field is SI (m, kg, kg m^2, Pa, N, s, rad/s) and its unit is part of its name or of its spec.
Each field carries an allowed range; :func:`BearingParameters.from_mapping` validates every value and
raises :class:`ParameterError` naming the field, the value and the allowed range.

The presets A-D are the paper's four variants of the same high-speed deep-groove ball bearing:

- A: full complement (40 balls), dry contacts;      B: full complement (40 balls), EHL contacts;
- C: separator with 30 balls, dry contacts;        D: separator with 30 balls, EHL contacts.

They live as ROS 2 params files in ``config/bearing_{a,b,c,d}.yaml`` (``/**: ros__parameters``, any node name
and namespace);
:data:`PRESET_VALUES` holds the same numbers so the ROS-free core does not depend on the install layout,
and a test checks that the two agree.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import yaml


class ParameterError(ValueError):
    """A parameter value is outside its allowed range or of the wrong kind.

    The message names the parameter, the value given and what is allowed, in one line.
    """

    def __init__(self, name: str, value: Any, allowed: str):
        self.name = name
        self.value = value
        self.allowed = allowed
        super().__init__(f"parameter '{name}' = {value!r} is invalid: allowed {allowed}")


@dataclass(frozen=True)
class FieldSpec:
    """Unit, allowed range and provenance of one bearing parameter."""

    unit: str
    low: float | None = None
    high: float | None = None
    low_inclusive: bool = True
    high_inclusive: bool = True
    choices: tuple[str, ...] | None = None
    description: str = ""
    source: str = ""

    def allowed(self) -> str:
        if self.choices is not None:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        lo = "-inf" if self.low is None else f"{self.low:g}"
        hi = "inf" if self.high is None else f"{self.high:g}"
        lb = "[" if self.low_inclusive and self.low is not None else "("
        hb = "]" if self.high_inclusive and self.high is not None else ")"
        return f"{lb}{lo}, {hi}{hb} {self.unit}".rstrip()

    def check(self, name: str, value: Any) -> Any:
        if self.choices is not None:
            if not isinstance(value, str) or value not in self.choices:
                raise ParameterError(name, value, self.allowed())
            return value
        if self.unit == "bool":
            if not isinstance(value, bool):
                raise ParameterError(name, value, "true or false")
            return value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(name, value, self.allowed())
        if self.unit == "count":
            if int(value) != value:
                raise ParameterError(name, value, "a whole number in " + self.allowed())
            value = int(value)
        fvalue = float(value)
        if not math.isfinite(fvalue):
            raise ParameterError(name, value, self.allowed())
        if self.low is not None and (fvalue < self.low or (fvalue == self.low and not self.low_inclusive)):
            raise ParameterError(name, value, self.allowed())
        if self.high is not None and (fvalue > self.high or (fvalue == self.high and not self.high_inclusive)):
            raise ParameterError(name, value, self.allowed())
        return value if self.unit == "count" else fvalue


def _f(default, spec: FieldSpec):
    return field(default=default, metadata={"spec": spec})


TABLE1 = "Table 1 of the paper"


@dataclass(frozen=True)
class BearingParameters:
    """One auxiliary ball bearing, in SI units.

    Geometry and masses come from Table 1; traction, friction, separator and Hertz-contact values are the
    choices the paper leaves open (see docs/model.md "Calibration").
    """

    name: str = "A"
    # --- Table 1 -------------------------------------------------------------------------------------
    inner_race_radius_m: float = _f(0.040, FieldSpec(
        "m", 0.005, 1.0, low_inclusive=False, description="inner race radius R at the ball contact", source=TABLE1))
    inner_race_thickness_m: float = _f(0.005, FieldSpec(
        "m", 0.0, 0.5, low_inclusive=False, description="inner race thickness d; the rotor touches the bore at R - d",
        source=TABLE1))
    inner_race_width_m: float = _f(0.020, FieldSpec(
        "m", 0.0, 0.5, low_inclusive=False, description="inner race axial width", source=TABLE1))
    inner_race_inertia_kg_m2: float = _f(2.58e-4, FieldSpec(
        "kg m^2", 0.0, 10.0, low_inclusive=False, description="polar inertia I_I of the inner race", source=TABLE1))
    ball_radius_m: float = _f(0.0034, FieldSpec(
        "m", 0.0, 0.1, low_inclusive=False, description="ball radius r", source=TABLE1))
    ball_mass_kg: float = _f(0.0013, FieldSpec(
        "kg", 0.0, 10.0, low_inclusive=False, description="mass m_b of one ball", source=TABLE1))
    ball_count: int = _f(40, FieldSpec(
        "count", 3, 200, description="number of balls N (40 full complement, 30 with separator)", source=TABLE1))
    rotor_race_clearance_m: float = _f(0.00075, FieldSpec(
        "m", 0.0, 0.05, low_inclusive=False, description="radial clearance c between rotor and race bore",
        source=TABLE1))
    youngs_modulus_pa: float = _f(2.28e11, FieldSpec(
        "Pa", 1e9, 1e12, description="Young's modulus E of races and balls", source=TABLE1))
    rotor_race_friction: float = _f(0.1, FieldSpec(
        "", 0.0, 1.0, low_inclusive=False, description="sliding friction coefficient mu at the rotor-race contact",
        source=TABLE1))
    # --- choices left open by the paper ------------------------------------------------------------------
    poisson_ratio: float = _f(0.3, FieldSpec(
        "", 0.0, 0.5, high_inclusive=False, description="Poisson's ratio of bearing steel", source="bearing steel"))
    has_separator: bool = _f(False, FieldSpec(
        "bool", description="true: balls in a separator (C, D); false: full complement (A, B)", source="paper text"))
    separator_mass_kg: float = _f(0.0, FieldSpec(
        "kg", 0.0, 10.0, description="separator mass m_c, as a thin ring at the pitch radius",
        source="chosen: a light polymer/brass separator of this size"))
    inner_groove_conformity: float = _f(0.52, FieldSpec(
        "", 0.5, 0.7, low_inclusive=False, description="inner groove radius / ball diameter",
        source="Harris, Rolling Bearing Analysis: typical deep-groove value"))
    outer_groove_conformity: float = _f(0.52, FieldSpec(
        "", 0.5, 0.7, low_inclusive=False, description="outer groove radius / ball diameter",
        source="Harris, Rolling Bearing Analysis: typical deep-groove value"))
    race_bending_thickness_m: float = _f(0.0, FieldSpec(
        "m", 0.0, 0.5, description="ring thickness used for bending stiffness (a plain rectangle from the bore "
        "outwards); 0 = automatic: the grooved section, the inner_race_thickness_m ring less a 0.2 D deep ball "
        "groove (see load_distribution.race_section)", source="chosen"))
    internal_clearance_m: float = _f(0.0, FieldSpec(
        "m", 0.0, 1e-3, description="radial internal clearance between balls and races",
        source="chosen: zero clearance, as in the Stribeck reference"))
    race_mounting: str = _f("flexible", FieldSpec(
        "", choices=("flexible", "rigid"), description="flexible: race loaded by the rotor through its bore (auxiliary "
        "bearing); rigid: shaft-mounted race (comparison)", source="paper text"))
    traction_model: str = _f("dry", FieldSpec(
        "", choices=("dry", "ehl"), description="traction law at ball-race contacts (paper Fig. 3a dry, 3b EHL)",
        source="paper text"))
    ring_closure: str = _f("clearance", FieldSpec(
        "", choices=("clearance", "rigid"), description="full-complement ring closure of the quasi-static model: "
        "clearance = the ring's real circumferential clearance, per-ball orbit speeds and Hertz ball-ball contacts "
        "(the default; agrees with direct integration); rigid = one cage speed and one open contact, min H = 0 (the "
        "paper's closure). Bearings with a separator (has_separator) are closed by the separator and ignore it",
        source="docs/validation.md, the clearance default (issue 11)"))
    ball_race_friction: float = _f(0.25, FieldSpec(
        "", 0.0, 1.0, low_inclusive=False, description="dry: Coulomb coefficient at ball-race contacts (gross sliding)",
        source="docs/model.md \"Traction\": range 0.1-0.3 for dry steel"))
    creep_coefficient: float = _f(100.0, FieldSpec(
        "", 0.0, 1e4, low_inclusive=False, description="dry: linear creep slope d(T/P)/d(slip ratio)",
        source="Kalker: G a b C11 / P ~ 100-200 for these Hertz contacts at 100-1000 N"))
    high_speed_friction_fraction: float = _f(0.25, FieldSpec(
        "", 0.0, 1.0, low_inclusive=False, description="dry contacts: Coulomb coefficient at high sliding speed over "
        "its low-speed value (velocity weakening by flash heating; 1 = constant Coulomb friction)",
        source="chosen: dry steel friction falls with sliding speed (Bowden & Tabor; Montgomery 1976)"))
    friction_weakening_speed_m_s: float = _f(30.0, FieldSpec(
        "m/s", 0.0, 1e4, low_inclusive=False, description="dry contacts: sliding speed at which the Coulomb "
        "coefficient has fallen half-way to its high-speed value", source="chosen"))
    ehl_limiting_traction: float = _f(0.06, FieldSpec(
        "", 0.0, 1.0, low_inclusive=False, description="EHL: limiting traction coefficient of the lubricant",
        source="docs/model.md \"Traction\": range 0.05-0.1"))
    ehl_slip_speed_m_s: float = _f(0.5, FieldSpec(
        "m/s", 0.0, 100.0, low_inclusive=False, description="EHL: sliding speed at which traction reaches tanh(1) of "
        "its limit", source="chosen"))
    ball_ball_friction: float = _f(0.3, FieldSpec(
        "", 0.0, 1.0, description="friction coefficient at ball-ball contacts (full complement)",
        source="chosen: dry steel 0.1-0.3; lubricated lower"))
    ball_separator_friction: float = _f(0.1, FieldSpec(
        "", 0.0, 1.0, description="friction coefficient at ball-pocket contacts (separator)", source="chosen"))
    sliding_reference_speed_m_s: float = _f(0.05, FieldSpec(
        "m/s", 0.0, 100.0, low_inclusive=False, description="sliding speed over which ball-ball and ball-pocket "
        "friction rises linearly to its Coulomb value (micro-slip)", source="chosen"))
    idle_drag_torque_n_m: float = _f(0.005, FieldSpec(
        "N m", 0.0, 10.0, description="drag torque of seals and lubricant on the free-running race (W = 0)",
        source="chosen: order of a small sealed bearing's running torque"))
    idle_viscous_drag_n_m_s: float = _f(2e-6, FieldSpec(
        "N m s", 0.0, 1.0, description="speed-proportional part of the idle drag torque", source="chosen"))
    minimum_rolling_speed_m_s: float = _f(0.05, FieldSpec(
        "m/s", 0.0, 100.0, low_inclusive=False, description="floor on the rolling speed used in creep ratios",
        source="chosen"))
    # --- thermal network (bearing_ros.model.thermal; docs/model.md "Thermal model") -----------------------
    # None of these changes the quasi-static solution: they are left out of the map's cache key
    # (mechanical_digest). Temperatures are K; the cold clearances hold at ambient_temperature_k.
    ambient_temperature_k: float = _f(293.15, FieldSpec(
        "K", 150.0, 600.0, description="ambient temperature: the fixed node of the thermal network, the start "
        "temperature of every body and the temperature at which the cold clearances hold",
        source="chosen: 20 C machine room"))
    steel_density_kg_m3: float = _f(7840.0, FieldSpec(
        "kg/m^3", 1000.0, 20000.0, description="density of the races, balls and journal sleeve (100Cr6 / 52100)",
        source="Thermca library thermca/lib/solids.py, 100Cr6 (THERMAL_AND_LIFE_NOTES)"))
    steel_specific_heat_j_kg_k: float = _f(461.0, FieldSpec(
        "J/(kg K)", 100.0, 2000.0, description="specific heat of 100Cr6 at 20 C, held constant (it rises about "
        "0.1 %/K: the lumped rise is over-predicted by about 5 % at 100 K, 13 % at 300 K)",
        source="Thermca library thermca/lib/solids.py, 100Cr6 (THERMAL_AND_LIFE_NOTES)"))
    steel_conductivity_w_m_k: float = _f(33.0, FieldSpec(
        "W/(m K)", 1.0, 500.0, description="thermal conductivity of 100Cr6 (Peclet numbers of the rotor-race heat "
        "partition)", source="Thermca library thermca/lib/solids.py, 100Cr6 (THERMAL_AND_LIFE_NOTES)"))
    thermal_expansion_per_k: float = _f(11.5e-6, FieldSpec(
        "1/K", 0.0, 1e-4, description="linear thermal expansion coefficient of races, balls and journal",
        source="52100 bearing steel 11.5-12.5e-6 /K (THERMAL_AND_LIFE_NOTES, recalled); low end"))
    separator_specific_heat_j_kg_k: float = _f(380.0, FieldSpec(
        "J/(kg K)", 100.0, 3000.0, description="specific heat of the separator, lumped with the balls",
        source="brass ~380 J/(kg K) (handbook value, recalled); a polymer separator ~1500"))
    outer_race_thickness_m: float = _f(0.005, FieldSpec(
        "m", 0.0, 0.5, low_inclusive=False, description="outer race radial thickness outside its raceway "
        "(radius R + 2r); its width is inner_race_width_m", source="chosen: equal to the inner race thickness d "
        "(Table 1 gives no outer race)"))
    journal_thickness_m: float = _f(0.005, FieldSpec(
        "m", 0.0, 0.5, low_inclusive=False, description="radial thickness of the rotor's touchdown sleeve (journal) "
        "inside its surface radius R - d - c", source="chosen"))
    journal_width_m: float = _f(0.030, FieldSpec(
        "m", 0.0, 1.0, low_inclusive=False, description="axial width of the touchdown sleeve", source="chosen: "
        "wider than the race (20 mm) to allow axial float"))
    journal_rotor_conductance_w_k: float = _f(10.0, FieldSpec(
        "W/K", 0.0, 1e4, description="sleeve to rotor shaft conductance (shrink fit); the shaft is a heat sink at "
        "ambient", source="estimate: fit contact conductance 2e3 W/(m^2 K) over the sleeve bore "
        "2 pi x 29.25 mm x 30 mm = 5.5e-3 m^2"))
    ball_race_conductance_speed_rad_s: float = _f(1000.0, FieldSpec(
        "rad/s", 1.0, 1e5, description="race speed at which the speed-dependent ball-race conductance (Schaeffler) "
        "is evaluated and then held fixed, so the network stays linear", source="chosen: mid-range of a touchdown "
        "(the conductance is -14 % at 100 rad/s, +6 % at 3000 rad/s, -53 % at rest)"))
    outer_race_fit_conductance_w_m2_k: float = _f(5000.0, FieldSpec(
        "W/(m^2 K)", 0.0, 1e6, description="contact conductance of the outer race to housing fit, over the outer "
        "race's outside cylinder", source="steel interfaces ~4e3-3e4 W/(m^2 K) (Incropera, contact resistance table, "
        "recalled); low end for a slip fit"))
    housing_mass_kg: float = _f(2.0, FieldSpec(
        "kg", 0.0, 1e4, low_inclusive=False, description="mass of the bearing housing (one lumped node)",
        source="estimate: cast-iron ring 150 mm OD x 30 mm around the outer race"))
    housing_specific_heat_j_kg_k: float = _f(460.0, FieldSpec(
        "J/(kg K)", 100.0, 3000.0, description="specific heat of the housing", source="Thermca library, cast iron "
        "GJL-300 (THERMAL_AND_LIFE_NOTES)"))
    housing_surface_area_m2: float = _f(0.03, FieldSpec(
        "m^2", 0.0, 100.0, description="housing surface exposed to the surroundings (convection, radiation)",
        source="estimate: outer cylinder and faces of the 150 mm x 30 mm ring"))
    housing_convection_w_m2_k: float = _f(10.0, FieldSpec(
        "W/(m^2 K)", 0.0, 1e4, description="convection coefficient housing to air (not used in vacuum)",
        source="natural convection in air 2-25 W/(m^2 K) (Incropera, recalled)"))
    housing_emissivity: float = _f(0.3, FieldSpec(
        "", 0.0, 1.0, description="emissivity of the housing surface (radiation, linearised at ambient)",
        source="machined / lightly oxidised cast iron 0.2-0.6 (recalled)"))
    housing_mount_conductance_w_k: float = _f(2.0, FieldSpec(
        "W/K", 0.0, 1e4, description="conductance of the housing into the machine frame (at ambient)",
        source="chosen"))
    machine_in_vacuum: bool = _f(False, FieldSpec(
        "bool", description="true: no convection, the housing loses heat by radiation and its mount only",
        source="chosen: a machine in air"))
    cold_internal_clearance_m: float = _f(20e-6, FieldSpec(
        "m", 0.0, 1e-3, description="radial internal clearance of the mounted bearing at ambient, for the thermal "
        "growth and seizure prediction only (internal_clearance_m is the mechanical model's, zero by choice)",
        source="ISO 5753-1 Normal group (CN), deep-groove bearings, bore over 65 to 80 mm: 10-30 um (recalled; "
        "SKF catalogue table); mid value"))
    material_limit_temperature_k: float = _f(473.15, FieldSpec(
        "K", 300.0, 1800.0, low_inclusive=False, description="temperature of the journal, a race or the balls above "
        "which the steel's properties no longer hold and the model's state is outside its validity "
        "(material_limit): 52100 is tempered at about 160-180 C and softens for good above about 175-200 C",
        source="THERMAL_AND_LIFE_NOTES \"Limits\" (recalled; '400 F can anneal the ring and ball materials', "
        "read); the top of the softening range, 200 C"))
    rotor_race_heat_partition: str = _f("blok", FieldSpec(
        "", choices=("blok", "fixed"), description="split of the rotor-race sliding heat between journal and inner "
        "race: blok = equal-material Blok/Jaeger partition by the surface speeds relative to the contact (Tian-"
        "Kennedy form); fixed = journal_heat_fraction", source="Blok 1937 / Jaeger 1942 (recalled); Tian & Kennedy, "
        "J. Tribology 116 (1994) (recalled)"))
    journal_heat_fraction: float = _f(0.5, FieldSpec(
        "", 0.0, 1.0, description="journal share of the rotor-race heat when rotor_race_heat_partition = fixed",
        source="chosen: equal split"))
    # --- the bearing's support (bearing_ros.model.rotor_contact: the rotor-race contact law of the rotor drop and
    # of the node's position input; docs/drop.md "Contact law"). The quasi-static model never reads them.
    support_stiffness_n_m: float = _f(5.0e7, FieldSpec(
        "N/m", 1e5, 1e10, description="radial stiffness of the housing and its mount behind the outer race, in "
        "series with the bearing's own load-deflection and the journal-bore line contact",
        source="estimate: auxiliary bearing housings 1e7-1e8 N/m (ROTOR_DROP_NOTES); machine data"))
    support_damping_n_s_m: float = _f(3.5e3, FieldSpec(
        "N s/m", 0.0, 1e7, description="radial damping of the support, a dashpot beside support_stiffness_n_m",
        source="estimate: damping ratio 5 % of 25 kg on 5e7 N/m, 2 x 0.05 x sqrt(5e7 x 25) (ROTOR_DROP_NOTES: "
        "a few %); machine data"))

    # ------------------------------------------------------------------------------------------------------
    @classmethod
    def field_specs(cls) -> dict[str, FieldSpec]:
        """Spec of every numeric/choice field (all fields but ``name``)."""
        return {f.name: f.metadata["spec"] for f in dataclasses.fields(cls) if "spec" in f.metadata}

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], base: "BearingParameters | None" = None) -> "BearingParameters":
        """Build validated parameters from ``values`` on top of ``base`` (default: bearing A).

        Unknown keys and out-of-range values raise :class:`ParameterError`.
        """
        base = base or preset("A")
        specs = cls.field_specs()
        updates: dict[str, Any] = {}
        for key, value in values.items():
            if key == "name":
                if not isinstance(value, str) or not value:
                    raise ParameterError(key, value, "a non-empty string")
                updates[key] = value
                continue
            if key not in specs:
                raise ParameterError(key, value, "a known bearing parameter (" + ", ".join(specs) + ")")
            updates[key] = specs[key].check(key, value)
        params = dataclasses.replace(base, **updates)
        params.check_consistency()
        return params

    def check_consistency(self) -> None:
        """Checks that involve more than one field."""
        if self.inner_race_thickness_m >= self.inner_race_radius_m:
            raise ParameterError("inner_race_thickness_m", self.inner_race_thickness_m,
                                 f"less than inner_race_radius_m = {self.inner_race_radius_m:g} m")
        if self.rotor_race_clearance_m >= self.inner_race_radius_m - self.inner_race_thickness_m:
            raise ParameterError("rotor_race_clearance_m", self.rotor_race_clearance_m,
                                 f"less than the bore radius {self.bore_radius_m:g} m")
        pitch = 2 * math.pi * self.pitch_radius_m
        if self.ball_count * 2 * self.ball_radius_m > pitch * (1 + 1e-9):
            raise ParameterError("ball_count", self.ball_count,
                                 f"at most {int(pitch / (2 * self.ball_radius_m))} balls of radius "
                                 f"{self.ball_radius_m:g} m on the pitch circle")
        if self.journal_thickness_m >= self.rotor_radius_m:
            raise ParameterError("journal_thickness_m", self.journal_thickness_m,
                                 f"less than the journal radius R - d - c = {self.rotor_radius_m:g} m")
        if self.race_bending_thickness_m > self.inner_race_thickness_m:
            raise ParameterError("race_bending_thickness_m", self.race_bending_thickness_m,
                                 f"at most inner_race_thickness_m = {self.inner_race_thickness_m:g} m (0 = automatic)")

    def to_mapping(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def digest(self) -> str:
        """SHA-256 of every physical parameter (``name`` excluded): the cache key of maps and load tables."""
        values = {k: v for k, v in self.to_mapping().items() if k != "name"}
        return hashlib.sha256(json.dumps(values, sort_keys=True).encode()).hexdigest()

    def mechanical_digest(self) -> str:
        """SHA-256 of the parameters of the quasi-static model (:data:`THERMAL_FIELDS`, :data:`SUPPORT_FIELDS` and
        ``name`` excluded): the acceleration map's key, so a change of a thermal or support parameter does not
        rebuild the map."""
        values = {k: v for k, v in self.to_mapping().items()
                  if k != "name" and k not in THERMAL_FIELDS and k not in SUPPORT_FIELDS}
        return hashlib.sha256(json.dumps(values, sort_keys=True).encode()).hexdigest()

    def replace(self, **changes: Any) -> "BearingParameters":
        """A validated copy with ``changes`` applied."""
        return BearingParameters.from_mapping(changes, base=self)

    # --- derived quantities (docs/model.md "Geometry and what follows") --------------------------------------
    @property
    def radius_ratio(self) -> float:
        """The radius ratio s = r / R."""
        return self.ball_radius_m / self.inner_race_radius_m

    @property
    def bore_radius_m(self) -> float:
        """R - d, the radius at which the rotor touches the race, m."""
        return self.inner_race_radius_m - self.inner_race_thickness_m

    @property
    def rotor_radius_m(self) -> float:
        """Default rotor journal radius R - d - c, m."""
        return self.bore_radius_m - self.rotor_race_clearance_m

    @property
    def pitch_radius_m(self) -> float:
        """Ball-centre radius R + r, m."""
        return self.inner_race_radius_m + self.ball_radius_m

    @property
    def ball_spacing_rad(self) -> float:
        """The ball spacing alpha = 2 pi / N, rad."""
        return 2 * math.pi / self.ball_count

    @property
    def ball_inertia_kg_m2(self) -> float:
        """I_b = 2/5 m_b r^2, kg m^2."""
        return 0.4 * self.ball_mass_kg * self.ball_radius_m ** 2

    @property
    def separator_inertia_kg_m2(self) -> float:
        """I_c = m_c (R + r)^2 (thin ring at the pitch radius), kg m^2; 0 without separator."""
        return self.separator_mass_kg * self.pitch_radius_m ** 2 if self.has_separator else 0.0

    @property
    def rolling_cage_ratio(self) -> float:
        """w_c / Omega for pure rolling on a fixed outer race: 1 / (2 (1 + s))."""
        return 1.0 / (2.0 * (1.0 + self.radius_ratio))

    @property
    def effective_inertia_kg_m2(self) -> float:
        """I_eff = I_I + N * 0.35 m_b R^2 + I_c (w_c/Omega)^2: kinetic energy of the rolling bearing over Omega^2/2.

        The ball term is m_b (R + r)^2 (w_c/Omega)^2 + I_b (R / 2r)^2 = m_b R^2 (1/4 + 1/10) exactly.
        """
        k = self.rolling_cage_ratio
        ball = self.ball_mass_kg * (self.pitch_radius_m * k) ** 2 + self.ball_inertia_kg_m2 * (
            self.inner_race_radius_m / (2 * self.ball_radius_m)) ** 2
        return self.inner_race_inertia_kg_m2 + self.ball_count * ball + self.separator_inertia_kg_m2 * k ** 2

    def max_acceleration(self, contact_force_n: float) -> float:
        """Omega_dot_max = mu W (R - d) / I_eff, rad/s^2: the acceleration with no internal loss."""
        return self.rotor_race_friction * contact_force_n * self.bore_radius_m / self.effective_inertia_kg_m2

    def sync_speed(self, rotor_speed_rad_s: float, rotor_radius_m: float | None = None) -> float:
        """Omega_sync = rotor speed * rotor radius / (R - d), rad/s: race speed for rolling contact with the rotor."""
        radius = self.rotor_radius_m if rotor_radius_m is None else rotor_radius_m
        return rotor_speed_rad_s * radius / self.bore_radius_m


#: Parameters of the thermal network only (bearing_ros.model.thermal); the quasi-static model never reads them.
THERMAL_FIELDS = frozenset((
    "ambient_temperature_k", "steel_density_kg_m3", "steel_specific_heat_j_kg_k", "steel_conductivity_w_m_k",
    "thermal_expansion_per_k", "separator_specific_heat_j_kg_k", "outer_race_thickness_m", "journal_thickness_m",
    "journal_width_m", "journal_rotor_conductance_w_k", "ball_race_conductance_speed_rad_s",
    "outer_race_fit_conductance_w_m2_k", "housing_mass_kg", "housing_specific_heat_j_kg_k", "housing_surface_area_m2",
    "housing_convection_w_m2_k", "housing_emissivity", "housing_mount_conductance_w_k", "machine_in_vacuum",
    "cold_internal_clearance_m", "material_limit_temperature_k", "rotor_race_heat_partition",
    "journal_heat_fraction"))

#: Parameters of the bearing's support (the rotor-race contact law, :mod:`.rotor_contact`); the quasi-static model
#: never reads them.
SUPPORT_FIELDS = frozenset(("support_stiffness_n_m", "support_damping_n_s_m"))


# The four bearings of the paper. config/bearing_[abcd].yaml hold the same values (checked by a test).
# Calibrated (README "Calibration") against findings 2 and 7 (A's collapse and stall), 1 and 6 (C/D), 5 and 7 (B).
# A's ball_race_friction 0.3 (0.25 under the rigid closure) is fitted to finding 2 under the clearance closure.
PRESET_VALUES: dict[str, dict[str, Any]] = {
    "A": {"name": "A", "ball_count": 40, "has_separator": False, "traction_model": "dry",
          "ball_race_friction": 0.3},
    "B": {"name": "B", "ball_count": 40, "has_separator": False, "traction_model": "ehl",
          "ball_ball_friction": 0.1},
    "C": {"name": "C", "ball_count": 30, "has_separator": True, "traction_model": "dry",
          "separator_mass_kg": 0.005, "ball_separator_friction": 0.15},
    "D": {"name": "D", "ball_count": 30, "has_separator": True, "traction_model": "ehl",
          "separator_mass_kg": 0.005, "ball_separator_friction": 0.1},
}


def preset(name: str) -> BearingParameters:
    """Parameters of bearing A, B, C or D of the paper."""
    key = name.upper()
    if key not in PRESET_VALUES:
        raise ParameterError("bearing", name, "A, B, C, D or the path of a params file")
    return dataclasses.replace(BearingParameters(), **PRESET_VALUES[key])


def load_params_file(path: str | Path, node_name: str = "bearing_node") -> BearingParameters:
    """Read a ROS 2 params file (``<node>: ros__parameters: {...}``) into validated parameters.

    Keys that are node parameters but not bearing parameters (``publish_rate`` etc.) are ignored here.
    The bearing is built on top of the preset named by ``name`` when that is A-D, else on bearing A.
    """
    path = Path(path)
    if not path.is_file():
        raise ParameterError("bearing", str(path), "A, B, C, D or the path of an existing params file")
    try:
        document = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        raise ParameterError("bearing", str(path), f"a YAML params file ({error.__class__.__name__})") from error
    section = _ros_parameters(document, node_name)
    if section is None:
        raise ParameterError("bearing", str(path), f"a params file with '{node_name}: ros__parameters:'")
    specs = BearingParameters.field_specs()
    values = {k: _rcl_scalar(v) for k, v in section.items() if k in specs or k == "name"}
    base_name = str(values.get("name", "A")).upper()
    base = preset(base_name) if base_name in PRESET_VALUES else preset("A")
    return BearingParameters.from_mapping(values, base=base)


def _rcl_scalar(value):
    """Numbers written without a dot (``2e-06``) are strings to PyYAML but doubles to ROS 2: read them as ROS does."""
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return value
    return value


def _ros_parameters(document: Any, node_name: str) -> dict | None:
    if not isinstance(document, dict):
        return None
    for key in (node_name, "/" + node_name, "/**"):
        entry = document.get(key)
        if isinstance(entry, dict) and isinstance(entry.get("ros__parameters"), dict):
            return entry["ros__parameters"]
    for entry in document.values():  # a namespaced node: the first section with ros__parameters
        if isinstance(entry, dict) and isinstance(entry.get("ros__parameters"), dict):
            return entry["ros__parameters"]
    return None


def resolve_bearing(spec: str) -> BearingParameters:
    """A preset letter (A-D) or the path of a params file."""
    if spec.upper() in PRESET_VALUES:
        return preset(spec)
    return load_params_file(spec)


def _yaml_number(value) -> str:
    """A number both PyYAML (YAML 1.1: a float needs a dot) and rcl's params parser read back exactly."""
    if isinstance(value, int):
        return str(value)
    text = repr(float(value))
    if "e" in text and "." not in text.split("e")[0]:
        mantissa, exponent = text.split("e")
        text = f"{mantissa}.0e{exponent}"
    return text


def params_file_text(params: BearingParameters, node_name: str = "/**") -> str:
    """A ROS 2 params file (``<node>: ros__parameters:``) holding every bearing parameter, with units. Keyed
    ``/**`` by default: it applies to a node of any name in any namespace (two bearings of one machine run as
    ``bearing_node`` in two namespaces)."""
    specs = BearingParameters.field_specs()
    lines = [f"# Bearing {params.name}: every bearing parameter of bearing_ros (SI units).",
             "# Generated from bearing_ros.model.parameters; "
             "a custom bearing is a copy of this file with other values.",
             f"{node_name}:", "  ros__parameters:", f"    name: {params.name}"]
    for key, spec in specs.items():
        value = getattr(params, key)
        text = ("true" if value else "false") if isinstance(value, bool) else (
            value if isinstance(value, str) else _yaml_number(value))
        unit = f" [{spec.unit}]" if spec.unit and spec.unit not in ("bool", "count") else ""
        lines.append(f"    {key}: {text}  # {spec.description}{unit}; {spec.source}")
    return "\n".join(lines) + "\n"
