"""Rotor parameters of the drop model: a rigid rotor on two auxiliary bearings, held by two AMBs until they fail.

Every field is SI and carries its unit, allowed range and source (:class:`.FieldSpec`, as the bearing parameters);
:meth:`RotorParameters.from_mapping` validates every value and raises :class:`.ParameterError` naming the field,
the value and the allowed range. Axial positions z are measured from the rotor's centre of mass along its axis,
positive towards the drive end. A rotor file is YAML with one mapping under ``rotor:`` (``config/rotor_example.yaml``).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import yaml

from bearing_ros.model.parameters import BearingParameters, FieldSpec, ParameterError

#: the bearing planes, in the order of every per-plane array of the drop model
PLANES = ('drive_end', 'non_drive_end')
#: their namespaces in a recording (one bearing_node each)
PLANE_NAMESPACES = ('/drive_end', '/non_drive_end')
STANDARD_GRAVITY_M_S2 = 9.80665


def _f(default, spec: FieldSpec):
    return field(default=default, metadata={"spec": spec})


EXAMPLE = "estimate: the example machine (docs/drop.md \"The example machine\")"


@dataclass(frozen=True)
class RotorParameters:
    """A rigid rotor with two bearing planes (drive end, non-drive end) and two AMB planes, in SI units."""

    name: str = "example"
    mass_kg: float = _f(50.0, FieldSpec(
        "kg", 0.0, 1e5, low_inclusive=False, description="rotor mass", source=EXAMPLE))
    transverse_inertia_kg_m2: float = _f(3.0, FieldSpec(
        "kg m^2", 0.0, 1e5, low_inclusive=False, description="moment of inertia about a transverse axis through "
        "the centre of mass", source=EXAMPLE))
    polar_inertia_kg_m2: float = _f(0.25, FieldSpec(
        "kg m^2", 0.0, 1e5, low_inclusive=False, description="polar moment of inertia about the spin axis",
        source=EXAMPLE))
    drive_end_position_m: float = _f(0.25, FieldSpec(
        "m", -10.0, 10.0, description="axial position of the drive-end auxiliary bearing plane (the example's centre "
        "of mass lies towards the drive end, its coupling and impeller: that bearing carries 64 % of the weight)",
        source=EXAMPLE))
    non_drive_end_position_m: float = _f(-0.45, FieldSpec(
        "m", -10.0, 10.0, description="axial position of the non-drive-end auxiliary bearing plane",
        source=EXAMPLE))
    drive_end_clearance_m: float = _f(0.0, FieldSpec(
        "m", 0.0, 0.05, description="rotor-race radial clearance at the drive end; 0 = the bearing's own "
        "rotor_race_clearance_m (the journal radius follows: bore radius - clearance)", source="the bearing"))
    non_drive_end_clearance_m: float = _f(0.0, FieldSpec(
        "m", 0.0, 0.05, description="rotor-race radial clearance at the non-drive end; 0 = the bearing's own",
        source="the bearing"))
    machine_axis: str = _f("horizontal", FieldSpec(
        "", choices=("horizontal", "vertical"), description="horizontal: gravity loads the bearings; vertical: "
        "gravity acts along the axis (a thrust bearing carries it) and not in the bearing planes", source=EXAMPLE))
    gravity_m_s2: float = _f(STANDARD_GRAVITY_M_S2, FieldSpec(
        "m/s^2", 0.0, 100.0, description="gravitational acceleration", source="standard gravity"))
    gravity_direction_rad: float = _f(-math.pi / 2, FieldSpec(
        "rad", -2 * math.pi, 2 * math.pi, description="direction of gravity in the bearing planes (horizontal "
        "machine), from +x counter-clockwise; -pi/2 = -y, the frame's y axis up", source="REP 103 frames"))
    unbalance_kg_m: float = _f(0.0, FieldSpec(
        "kg m", 0.0, 10.0, description="unbalance: mass x eccentricity (ISO 21940 G6.3 for this rotor at "
        "3066 rad/s is 1.0e-4 kg m)", source=EXAMPLE))
    unbalance_phase_rad: float = _f(0.0, FieldSpec(
        "rad", -2 * math.pi, 2 * math.pi, description="angle of the unbalance from +x at the start", source=EXAMPLE))
    unbalance_position_m: float = _f(0.0, FieldSpec(
        "m", -10.0, 10.0, description="axial position of the unbalance", source=EXAMPLE))
    static_load_n: float = _f(0.0, FieldSpec(
        "N", 0.0, 1e6, description="a static side load on the rotor at its centre of mass, beside gravity (process "
        "or magnetic pull; a vertical machine's only radial load), carried by the AMBs until they fail",
        source=EXAMPLE))
    static_load_direction_rad: float = _f(-math.pi / 2, FieldSpec(
        "rad", -2 * math.pi, 2 * math.pi, description="direction of the static side load in the bearing planes, from "
        "+x counter-clockwise", source=EXAMPLE))
    drive_torque_n_m: float = _f(0.0, FieldSpec(
        "N m", -1e5, 1e5, description="motor torque on the spin during the drop (0: the drive is off and the rotor "
        "coasts on its bearings)", source=EXAMPLE))
    amb_drive_end_position_m: float = _f(0.15, FieldSpec(
        "m", -10.0, 10.0, description="axial position of the drive-end AMB", source=EXAMPLE))
    amb_non_drive_end_position_m: float = _f(-0.35, FieldSpec(
        "m", -10.0, 10.0, description="axial position of the non-drive-end AMB", source=EXAMPLE))
    amb_stiffness_n_m: float = _f(2.0e6, FieldSpec(
        "N/m", 0.0, 1e10, description="proportional gain of each AMB's PD control (net of the bearing's negative "
        "stiffness): the rigid-body modes at about 45 Hz", source=EXAMPLE))
    amb_damping_n_s_m: float = _f(4.0e3, FieldSpec(
        "N s/m", 0.0, 1e8, description="derivative gain of each AMB's PD control: damping ratio about 0.28 of the "
        "translational mode", source=EXAMPLE))
    amb_fail_time_s: float = _f(0.02, FieldSpec(
        "s", 0.0, 3600.0, description="the AMBs fail at this time; before it they hold the rotor centred and carry "
        "its weight (the integral action at equilibrium)", source=EXAMPLE))
    amb_residual_fraction: float = _f(0.0, FieldSpec(
        "", 0.0, 1.0, description="fraction of the AMB force left after the failure (0: none)", source=EXAMPLE))
    friction_regularisation_speed_m_s: float = _f(0.01, FieldSpec(
        "m/s", 1e-5, 10.0, description="slip speed below which the rotor-race friction falls linearly to zero "
        "(Coulomb above it); small against the drop's slip speeds of metres per second", source="chosen "
        "(docs/drop.md \"Friction\")"))

    @classmethod
    def field_specs(cls) -> dict[str, FieldSpec]:
        """Spec of every field but ``name``."""
        return {f.name: f.metadata["spec"] for f in dataclasses.fields(cls) if "spec" in f.metadata}

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], base: "RotorParameters | None" = None) -> "RotorParameters":
        """Validated parameters from ``values`` on top of ``base`` (default: the example rotor); unknown keys and
        out-of-range values raise :class:`.ParameterError`."""
        specs = cls.field_specs()
        updates: dict[str, Any] = {}
        for key, value in values.items():
            if key == "name":
                if not isinstance(value, str) or not value:
                    raise ParameterError(key, value, "a non-empty string")
                updates[key] = value
                continue
            if key not in specs:
                raise ParameterError(key, value, "a known rotor parameter (" + ", ".join(specs) + ")")
            updates[key] = specs[key].check(key, value)
        params = dataclasses.replace(base or cls(), **updates)
        params.check_consistency()
        return params

    def check_consistency(self) -> None:
        """Checks across fields: distinct bearing and AMB planes."""
        if self.drive_end_position_m == self.non_drive_end_position_m:
            raise ParameterError("non_drive_end_position_m", self.non_drive_end_position_m,
                                 f"not equal to drive_end_position_m = {self.drive_end_position_m:g} m")
        if self.amb_drive_end_position_m == self.amb_non_drive_end_position_m:
            raise ParameterError("amb_non_drive_end_position_m", self.amb_non_drive_end_position_m,
                                 f"not equal to amb_drive_end_position_m = {self.amb_drive_end_position_m:g} m")

    def replace(self, **changes: Any) -> "RotorParameters":
        """A validated copy with ``changes`` applied."""
        return RotorParameters.from_mapping(changes, base=self)

    def to_mapping(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @property
    def plane_positions_m(self) -> tuple[float, float]:
        return (self.drive_end_position_m, self.non_drive_end_position_m)

    @property
    def clearances_m(self) -> tuple[float, float]:
        return (self.drive_end_clearance_m, self.non_drive_end_clearance_m)

    @property
    def lateral_gravity_m_s2(self) -> tuple[float, float]:
        """Gravity in the bearing planes, (g_x, g_y) m/s^2: 0 for a vertical machine."""
        if self.machine_axis == "vertical":
            return (0.0, 0.0)
        return (self.gravity_m_s2 * math.cos(self.gravity_direction_rad),
                self.gravity_m_s2 * math.sin(self.gravity_direction_rad))

    @property
    def static_load_xy_n(self) -> tuple[float, float]:
        """The static side load's components (F_x, F_y), N."""
        return (self.static_load_n * math.cos(self.static_load_direction_rad),
                self.static_load_n * math.sin(self.static_load_direction_rad))

    def plane_bearing(self, plane: int, bearing: BearingParameters) -> BearingParameters:
        """``bearing`` with this rotor's clearance at bearing plane ``plane`` (0 drive end, 1 non-drive end), checked
        against the bearing's bore: a clearance of 0 keeps the bearing's own."""
        clearance = self.clearances_m[plane]
        if clearance == 0.0:
            return bearing
        name = f"{PLANES[plane]}_clearance_m"
        if clearance >= bearing.bore_radius_m:
            raise ParameterError(name, clearance,
                                 f"less than the bore radius {bearing.bore_radius_m:g} m of bearing {bearing.name}")
        if bearing.journal_thickness_m >= bearing.bore_radius_m - clearance:
            raise ParameterError(name, clearance, f"at most {bearing.bore_radius_m - bearing.journal_thickness_m:g} m "
                                 f"(the journal sleeve of bearing {bearing.name} is {bearing.journal_thickness_m:g} m "
                                 "thick)")
        return bearing.replace(rotor_race_clearance_m=clearance)


def load_rotor_file(path: str | Path) -> RotorParameters:
    """Read a rotor file (YAML, the parameters under ``rotor:``) into validated parameters."""
    path = Path(path)
    if not path.is_file():
        raise ParameterError("rotor", str(path), "the path of an existing rotor file")
    try:
        document = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        raise ParameterError("rotor", str(path), f"a YAML rotor file ({error.__class__.__name__})") from None
    if not isinstance(document, dict) or not isinstance(document.get("rotor"), dict):
        raise ParameterError("rotor", str(path), "a YAML file with a mapping under 'rotor:'")
    return RotorParameters.from_mapping(document["rotor"])


def rotor_file_text(params: RotorParameters) -> str:
    """The rotor file of ``params`` (every field with its unit and source)."""
    lines = [f"# Rotor {params.name}: every rotor parameter of bearing_ros's drop model (SI units).",
             "# Generated from bearing_ros.rotor.parameters; a machine of your own is a copy with other values.",
             "rotor:", f"  name: {params.name}"]
    for key, spec in RotorParameters.field_specs().items():
        value = getattr(params, key)
        text = value if isinstance(value, str) else repr(float(value))
        unit = f" [{spec.unit}]" if spec.unit else ""
        lines.append(f"  {key}: {text}  # {spec.description}{unit}; {spec.source}")
    return "\n".join(lines) + "\n"
