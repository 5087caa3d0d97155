"""Lumped thermal network of the auxiliary bearing and its journal, stepped exactly; thermal growth and seizure risk.

Five bodies, each one node at one temperature (K), and a fixed ambient (docs/model.md "Thermal model"):

====  ===========  ==================================================================================================
  0   journal      the rotor's touchdown sleeve (radius R - d - c, ``journal_thickness_m`` x ``journal_width_m``)
  1   inner race   the annulus R - d ... R, width ``inner_race_width_m`` (its inertia I_I agrees with Table 1 to 1 %)
  2   balls        all N balls lumped (N m_b), with the separator (``separator_mass_kg``) when there is one
  3   outer race   the annulus R + 2r ... R + 2r + ``outer_race_thickness_m``, width ``inner_race_width_m``
  4   housing      ``housing_mass_kg`` of ``housing_specific_heat_j_kg_k``
====  ===========  ==================================================================================================

Links (W/K): inner race - balls and balls - outer race, each twice the radial conductance of the running bearing
(Schaeffler 1993, as coded in Thermca ``lib/bearing.cond``: G = N 590 d_b^2 sqrt(ln(w (d_bore + d_b) / 2000) -
ln d_b + 7), two equal halves in series), evaluated once at ``ball_race_conductance_speed_rad_s`` so the network is
linear; outer race - housing through the fit (``outer_race_fit_conductance_w_m2_k`` x the outer race's outside
cylinder); housing - ambient (``housing_mount_conductance_w_k`` + convection h A in air + radiation
4 eps sigma A T_amb^3 linearised at ambient); journal - ambient (``journal_rotor_conductance_w_k``: the rotor shaft is
the heat sink). The journal and the inner race exchange no heat by conduction (their contact is intermittent); the
rotor-race sliding heat is split between them where it is made (:func:`journal_heat_fraction`).

With the heat inputs q (W) held over a step, C dT/dt = -G (T - T_amb) + q is linear: with the symmetric
S = C^-1/2 G C^-1/2 = V diag(lam) V^T (precomputed by :func:`thermal_constants`) and z = V^T C^1/2 (T - T_amb),
p = V^T C^-1/2 q, each mode is z_k(dt) = exp(-lam_k dt) z_k(0) + (1 - exp(-lam_k dt)) / lam_k p_k, so
:func:`thermal_step` is exact for any dt (a live loop and its offline replay with the same steps give the same
temperatures), and the heat lost to ambient over the step, g_amb . integral (T - T_amb) dt, is integrated exactly.

The hot functions (:func:`thermal_step`, :func:`internal_clearance_m`, :func:`rotor_clearance_m`,
:func:`time_to_zero_clearance_s`, :func:`journal_heat_fraction`, :func:`heat_inputs`) are written once in the numba
subset (:func:`.jit.jit`): tables are flat 1-D sequences (lists when interpreted), indexed ``a[i * n + j]``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .jit import RecordType, array, jit
from .parameters import BearingParameters

#: Node names, in the order of the temperature sequence.
NODES = ("journal", "inner_race", "balls", "outer_race", "housing")
JOURNAL, INNER_RACE, BALLS, OUTER_RACE, HOUSING = range(5)
NODE_COUNT = 5

STEFAN_BOLTZMANN_W_M2_K4 = 5.670374419e-8
#: Tian & Kennedy's constant in the flash temperature of a body moving at Peclet number Pe, ~ 1 / sqrt(1.273 + Pe).
TIAN_KENNEDY_CONSTANT = 1.273
#: Split (inner race, balls, outer race) of the idle drag heat (W = 0: seals and lubricant; transient's heat_rate_w):
#: seal lips on the inner race, lubricant shear at both races. Chosen.
IDLE_HEAT_SPLIT = (0.5, 0.0, 0.5)


def schaeffler_conductance_w_k(params: BearingParameters, speed_rad_s: float) -> float:
    """Radial thermal conductance of the running ball bearing, inner ring to outer ring, W/K (Schaeffler 1993 as
    coded in Thermca ``lib/bearing.cond``, SI inputs; the speed clamped at >= 1 rad/s; written for lubricated
    bearings, a dry or stalled one is probably lower)."""
    d_b = 2.0 * params.ball_radius_m
    d_i = 2.0 * params.bore_radius_m
    omega = max(abs(speed_rad_s), 1.0)
    return params.ball_count * 590.0 * d_b ** 2 * math.sqrt(math.log(omega * (d_i + d_b) / 2000.0)
                                                            - math.log(d_b) + 7.0)


@dataclass(frozen=True)
class Clearances:
    """Diameters and cold values of the thermal growth formulas, SI."""

    cold_internal_m: float          # radial internal clearance at ambient (ISO: D_o - D_i - 2 D_w)
    outer_raceway_diameter_m: float  # D_o = 2 (R + 2 r)
    inner_raceway_diameter_m: float  # D_i = 2 R
    ball_diameter_m: float           # D_w = 2 r
    cold_rotor_m: float              # rotor-race radial clearance c at ambient
    bore_radius_m: float             # R - d
    journal_radius_m: float          # R - d - c


class ThermalNetwork:
    """The five-node network of a bearing (module docstring): capacities, conductances, steady state, constants.

    Attributes (SI): ``mass_kg``, ``capacity_j_k`` (5,), ``links`` {(i, j): W/K}, ``ambient_conductance_w_k`` (5,),
    ``conductance_w_k`` the 5 x 5 matrix G of C dT/dt = -G (T - T_amb) + q, ``ambient_temperature_k``,
    ``bearing_conductance_w_k`` (Schaeffler, at the reference speed), ``clearances``.
    """

    def __init__(self, params: BearingParameters):
        self.params = p = params
        rho, c = p.steel_density_kg_m3, p.steel_specific_heat_j_kg_k
        r_j = p.rotor_radius_m
        journal = rho * math.pi * (r_j ** 2 - (r_j - p.journal_thickness_m) ** 2) * p.journal_width_m
        inner = rho * math.pi * (p.inner_race_radius_m ** 2 - p.bore_radius_m ** 2) * p.inner_race_width_m
        r_o = p.inner_race_radius_m + 2.0 * p.ball_radius_m
        r_oo = r_o + p.outer_race_thickness_m
        outer = rho * math.pi * (r_oo ** 2 - r_o ** 2) * p.inner_race_width_m
        balls = p.ball_count * p.ball_mass_kg
        separator = p.separator_mass_kg if p.has_separator else 0.0
        self.mass_kg = (journal, inner, balls + separator, outer, p.housing_mass_kg)
        self.capacity_j_k = np.array([journal * c, inner * c, balls * c + separator * p.separator_specific_heat_j_kg_k,
                                      outer * c, p.housing_mass_kg * p.housing_specific_heat_j_kg_k])
        self.bearing_conductance_w_k = schaeffler_conductance_w_k(p, p.ball_race_conductance_speed_rad_s)
        fit = p.outer_race_fit_conductance_w_m2_k * 2.0 * math.pi * r_oo * p.inner_race_width_m
        self.links = {(INNER_RACE, BALLS): 2.0 * self.bearing_conductance_w_k,
                      (BALLS, OUTER_RACE): 2.0 * self.bearing_conductance_w_k,
                      (OUTER_RACE, HOUSING): fit}
        t_amb = p.ambient_temperature_k
        self.radiation_w_k = (4.0 * p.housing_emissivity * STEFAN_BOLTZMANN_W_M2_K4 * p.housing_surface_area_m2
                              * t_amb ** 3)
        self.convection_w_k = 0.0 if p.machine_in_vacuum else p.housing_convection_w_m2_k * p.housing_surface_area_m2
        g_amb = np.zeros(NODE_COUNT)
        g_amb[JOURNAL] = p.journal_rotor_conductance_w_k
        g_amb[HOUSING] = p.housing_mount_conductance_w_k + self.convection_w_k + self.radiation_w_k
        self.ambient_conductance_w_k = g_amb
        g = np.diag(g_amb)
        for (i, j), value in self.links.items():
            g[i, i] += value
            g[j, j] += value
            g[i, j] -= value
            g[j, i] -= value
        self.conductance_w_k = g
        self.ambient_temperature_k = t_amb
        self.clearances = Clearances(p.cold_internal_clearance_m, 2.0 * r_o, 2.0 * p.inner_race_radius_m,
                                     2.0 * p.ball_radius_m, p.rotor_race_clearance_m, p.bore_radius_m, r_j)

    def steady_state(self, heat_w) -> np.ndarray:
        """Temperatures (K) under constant node heat inputs ``heat_w`` (5 values, W): G (T - T_amb) = q solved
        directly (needs a path to ambient from every heated node)."""
        return self.ambient_temperature_k + np.linalg.solve(self.conductance_w_k, np.asarray(heat_w, float))

    def eigen(self) -> tuple[np.ndarray, np.ndarray]:
        """(lam (5,) 1/s, V (5, 5)) with C^-1/2 G C^-1/2 = V diag(lam) V^T; eigenvalues below 1e-12 of the largest
        are set to 0 (a node without a path to ambient)."""
        s = 1.0 / np.sqrt(self.capacity_j_k)
        lam, vecs = np.linalg.eigh(s[:, None] * self.conductance_w_k * s[None, :])
        lam = np.where(lam < 1e-12 * max(float(np.max(lam)), 1e-300), 0.0, lam)
        return lam, vecs

    def time_constants_s(self) -> np.ndarray:
        """1 / lam of the network's modes, s (inf for a mode without loss), slowest first."""
        lam, _ = self.eigen()
        with np.errstate(divide="ignore"):
            return np.sort(np.where(lam > 0, 1.0 / np.where(lam > 0, lam, 1.0), np.inf))[::-1]

    def constants(self):
        """The constants of the hot functions (:func:`thermal_constants`)."""
        p = self.params
        lam, vecs = self.eigen()
        sqrt_c = np.sqrt(self.capacity_j_k)
        inv_sqrt_c = 1.0 / sqrt_c
        alpha = p.thermal_expansion_per_k
        cl = self.clearances
        # clearance = cold + sum_i weight_i (T_i - T_amb): free, uniform growth of each body (module docstring of
        # internal_clearance_m); per mode: h_k = sum_i weight_i C_i^-1/2 V_ik
        weights = np.zeros(NODE_COUNT)
        weights[INNER_RACE] = -alpha * cl.inner_raceway_diameter_m
        weights[BALLS] = -alpha * 2.0 * cl.ball_diameter_m
        weights[OUTER_RACE] = alpha * cl.outer_raceway_diameter_m
        mode_clearance = (weights * inv_sqrt_c) @ vecs
        mode_loss = (self.ambient_conductance_w_k * inv_sqrt_c) @ vecs
        # Blok partition: line contact of the journal in the bore, conformal radii, Hertz half-width b = b1 sqrt(W)
        e_star = p.youngs_modulus_pa / (2.0 * (1.0 - p.poisson_ratio ** 2))
        r_eff = cl.journal_radius_m * cl.bore_radius_m / (cl.bore_radius_m - cl.journal_radius_m)
        length = min(p.inner_race_width_m, p.journal_width_m)
        half_width_per_sqrt_n = math.sqrt(4.0 * r_eff / (math.pi * length * e_star))
        diffusivity = p.steel_conductivity_w_m_k / (p.steel_density_kg_m3 * p.steel_specific_heat_j_kg_k)
        holder = THERMAL_CONSTANTS.new()
        for name, value in (('ambient_k', float(self.ambient_temperature_k)), ('inv_sqrt_capacity', inv_sqrt_c),
                            ('sqrt_capacity', sqrt_c), ('mode_vectors', vecs.ravel()), ('mode_rates_per_s', lam),
                            ('mode_loss_w_per_k', mode_loss), ('clearance_weight_m_per_k', weights),
                            ('mode_clearance_m_per_k', mode_clearance),
                            ('cold_internal_clearance_m', float(cl.cold_internal_m)),
                            ('expansion_per_k', float(alpha)), ('cold_rotor_clearance_m', float(cl.cold_rotor_m)),
                            ('bore_radius_m', float(cl.bore_radius_m)),
                            ('journal_radius_m', float(cl.journal_radius_m)),
                            ('blok_partition', p.rotor_race_heat_partition == "blok"),
                            ('fixed_journal_fraction', float(p.journal_heat_fraction)),
                            ('peclet_per_m_s_sqrt_n', float(half_width_per_sqrt_n / (2.0 * diffusivity)))):
            THERMAL_CONSTANTS.set(holder, name, value.tolist() if isinstance(value, np.ndarray) else value)
        return THERMAL_CONSTANTS.record(holder)


#: the thermal network's constants as the hot functions read them (:func:`thermal_constants`); a record is passed by
#: reference, so a compiled call does not copy 16 fields and 7 arrays as a tuple would
THERMAL_CONSTANTS = RecordType('ThermalConstants', [
    ('ambient_k', np.float64),
    ('inv_sqrt_capacity', np.float64, NODE_COUNT),        # C^-1/2, K^1/2 J^-1/2 per node
    ('sqrt_capacity', np.float64, NODE_COUNT),            # C^1/2
    ('mode_vectors', np.float64, NODE_COUNT * NODE_COUNT),  # V row-major: node i of mode k at [i * 5 + k]
    ('mode_rates_per_s', np.float64, NODE_COUNT),         # lam
    ('mode_loss_w_per_k', np.float64, NODE_COUNT),        # sum_i g_amb_i C_i^-1/2 V_ik
    ('clearance_weight_m_per_k', np.float64, NODE_COUNT),  # d(internal clearance) / dT_i
    ('mode_clearance_m_per_k', np.float64, NODE_COUNT),   # the same per mode
    ('cold_internal_clearance_m', np.float64),
    ('expansion_per_k', np.float64),                      # alpha
    ('cold_rotor_clearance_m', np.float64),
    ('bore_radius_m', np.float64),                        # R - d
    ('journal_radius_m', np.float64),
    ('blok_partition', np.bool_),                         # rotor_race_heat_partition = blok (else fixed)
    ('fixed_journal_fraction', np.float64),               # journal_heat_fraction, for the fixed partition
    ('peclet_per_m_s_sqrt_n', np.float64),                # Pe / (V sqrt(W)) of the Blok partition
])


def thermal_constants(params: BearingParameters):
    """The constants of the hot functions, built once per bearing: a :data:`THERMAL_CONSTANTS` record (the record of
    a one-element holder, :class:`.jit.RecordType`)."""
    return ThermalNetwork(params).constants()


def initial_temperatures(constants):
    """A temperature sequence for :func:`thermal_step`: every node at ambient (K)."""
    return array([constants.ambient_k] * NODE_COUNT)


@jit
def _phi1(lam, dt):
    """(1 - exp(-lam dt)) / lam, = dt at lam = 0."""
    if lam <= 0.0:
        return dt
    return -math.expm1(-lam * dt) / lam


@jit
def _phi2(lam, dt):
    """(dt - (1 - exp(-lam dt)) / lam) / lam = integral over [0, dt] of (1 - exp(-lam t)) / lam dt, = dt^2 / 2 at 0."""
    x = lam * dt
    if x < 1e-2:
        return dt * dt * (0.5 - x / 6.0 + x * x / 24.0 - x * x * x / 120.0)
    return (dt + math.expm1(-x) / lam) / lam


@jit
def step_factors(constants, dt_s):
    """The per-mode factors of an exact step of ``dt_s`` (s): ((1 - exp(-lam_k dt)) / lam_k for k = 0..4, then the
    integrals of those over the step), a tuple of 10 floats; computed once for a step length used again and again
    (the monitor's sub-step)."""
    lam = constants.mode_rates_per_s
    return (_phi1(lam[0], dt_s), _phi1(lam[1], dt_s), _phi1(lam[2], dt_s), _phi1(lam[3], dt_s),
            _phi1(lam[4], dt_s), _phi2(lam[0], dt_s), _phi2(lam[1], dt_s), _phi2(lam[2], dt_s),
            _phi2(lam[3], dt_s), _phi2(lam[4], dt_s))


@jit
def thermal_step(temps, constants, dt_s, heat_journal_w, heat_inner_w, heat_balls_w, heat_outer_w):
    """Advance the node temperatures ``temps`` (K, length 5, in place: journal, inner race, balls, outer race,
    housing) exactly over ``dt_s`` (s, any length) with the heat inputs (W) held constant. Returns the heat lost to
    ambient over the step, J (exact integral of sum_i g_amb_i (T_i - T_amb))."""
    if not dt_s > 0.0:
        return 0.0
    return thermal_step_factored(temps, constants, step_factors(constants, dt_s), heat_journal_w, heat_inner_w,
                                 heat_balls_w, heat_outer_w)


@jit(inline=True)
def _scaled(temps, constants, heat_journal_w, heat_inner_w, heat_balls_w, heat_outer_w):
    """The state and the heat in the symmetric form: y = C^1/2 (T - T_amb) (5) and r = C^-1/2 q (4; the housing
    has no heat input), as a tuple (y0..y4, r0..r3)."""
    t_amb = constants.ambient_k
    isc = constants.inv_sqrt_capacity
    sc = constants.sqrt_capacity
    return (sc[0] * (temps[0] - t_amb), sc[1] * (temps[1] - t_amb), sc[2] * (temps[2] - t_amb),
            sc[3] * (temps[3] - t_amb), sc[4] * (temps[4] - t_amb), isc[0] * heat_journal_w, isc[1] * heat_inner_w,
            isc[2] * heat_balls_w, isc[3] * heat_outer_w)


@jit(inline=True)
def _mode(vecs, k, y0, y1, y2, y3, y4, r0, r1, r2, r3):
    """Mode ``k``'s coordinate z = V_k . y and forcing p = V_k . r (y, r from :func:`_scaled`; V row-major, node i of
    mode k at ``vecs[i * 5 + k]``)."""
    v0 = vecs[k]
    v1 = vecs[5 + k]
    v2 = vecs[10 + k]
    v3 = vecs[15 + k]
    v4 = vecs[20 + k]
    return v0 * y0 + v1 * y1 + v2 * y2 + v3 * y3 + v4 * y4, v0 * r0 + v1 * r1 + v2 * r2 + v3 * r3


@jit(inline=True)
def thermal_step_factored(temps, constants, factors, heat_journal_w, heat_inner_w, heat_balls_w, heat_outer_w):
    """:func:`thermal_step` with the step's :func:`step_factors` given: in the modal coordinates y = V^T C^1/2
    (T - T_amb) each mode decays as z(dt) = exp(-lam dt) z + (1 - exp(-lam dt)) / lam p, p = V^T C^-1/2 q."""
    t_amb = constants.ambient_k
    isc = constants.inv_sqrt_capacity
    vecs = constants.mode_vectors
    lam = constants.mode_rates_per_s
    mode_loss = constants.mode_loss_w_per_k
    y0, y1, y2, y3, y4, r0, r1, r2, r3 = _scaled(temps, constants, heat_journal_w, heat_inner_w, heat_balls_w,
                                                 heat_outer_w)
    a0 = 0.0
    a1 = 0.0
    a2 = 0.0
    a3 = 0.0
    a4 = 0.0
    loss = 0.0
    for k in range(5):
        v0 = vecs[k]
        v1 = vecs[5 + k]
        v2 = vecs[10 + k]
        v3 = vecs[15 + k]
        v4 = vecs[20 + k]
        z, p = _mode(vecs, k, y0, y1, y2, y3, y4, r0, r1, r2, r3)
        f1 = factors[k]
        z_end = (1.0 - lam[k] * f1) * z + f1 * p          # exp(-lam dt) = 1 - lam phi1
        loss += mode_loss[k] * (f1 * z + factors[5 + k] * p)
        a0 += v0 * z_end
        a1 += v1 * z_end
        a2 += v2 * z_end
        a3 += v3 * z_end
        a4 += v4 * z_end
    temps[0] = t_amb + isc[0] * a0
    temps[1] = t_amb + isc[1] * a1
    temps[2] = t_amb + isc[2] * a2
    temps[3] = t_amb + isc[3] * a3
    temps[4] = t_amb + isc[4] * a4
    return loss


@jit(inline=True)
def internal_clearance_m(temps, constants):
    """Radial internal clearance after thermal growth, m (ISO 5753 sense, D_o - D_i - 2 D_w; negative = preload).

    Each body grows freely and uniformly, every diameter by alpha (T - T_amb) (races free to expand: the outer race
    not constrained by its fit, the inner race not mounted on a shaft): G = G_cold + alpha [D_o dT_outer - D_i dT_inner
    - 2 D_w dT_balls], raceway diameters D_o = 2 (R + 2r), D_i = 2 R, ball diameter D_w = 2r (Harris & Kotzalas,
    Rolling Bearing Analysis, thermal change of clearance; recalled)."""
    t_amb = constants.ambient_k
    w = constants.clearance_weight_m_per_k
    g = constants.cold_internal_clearance_m
    for i in range(5):
        g += w[i] * (temps[i] - t_amb)
    return g


@jit(inline=True)
def rotor_clearance_m(temps, constants):
    """Rotor-race radial clearance after thermal growth, m: c + alpha [(R - d) dT_inner - r_journal dT_journal] (the
    bore grows with the inner race, the journal surface with the sleeve)."""
    t_amb = constants.ambient_k
    alpha = constants.expansion_per_k
    return constants.cold_rotor_clearance_m + alpha * (constants.bore_radius_m * (temps[1] - t_amb)
                                                       - constants.journal_radius_m * (temps[0] - t_amb))


@jit
def _clearance_path(t, g_const, g_lin, lam, c0, c1, c2, c3, c4):
    return (g_const + g_lin * t + c0 * math.exp(-lam[0] * t) + c1 * math.exp(-lam[1] * t)
            + c2 * math.exp(-lam[2] * t) + c3 * math.exp(-lam[3] * t) + c4 * math.exp(-lam[4] * t))


@jit
def time_to_zero_clearance_s(temps, constants, heat_journal_w, heat_inner_w, heat_balls_w, heat_outer_w, horizon_s):
    """With the present heat inputs (W) held, the time (s) until :func:`internal_clearance_m` reaches 0 along the
    exact solution; 0 if it is already <= 0, inf if it does not within ``horizon_s``.

    The clearance along the solution is G(t) = G_const + G_lin t + sum_k c_k exp(-lam_k t) (G_lin from modes without
    loss). It is sampled at horizon (j / 64)^2, j = 1..64 (fine early, where a touchdown moves it fastest), and the
    first sign change is bisected to 1e-9 of the horizon (about 110 evaluations)."""
    vecs = constants.mode_vectors
    lam = constants.mode_rates_per_s
    hk = constants.mode_clearance_m_per_k
    g_now = internal_clearance_m(temps, constants)
    if g_now <= 0.0:
        return 0.0
    if not horizon_s > 0.0:
        return math.inf
    y0, y1, y2, y3, y4, r0, r1, r2, r3 = _scaled(temps, constants, heat_journal_w, heat_inner_w, heat_balls_w,
                                                 heat_outer_w)
    g_const = constants.cold_internal_clearance_m
    g_lin = 0.0
    c0 = 0.0
    c1 = 0.0
    c2 = 0.0
    c3 = 0.0
    c4 = 0.0
    for k in range(5):
        z, p = _mode(vecs, k, y0, y1, y2, y3, y4, r0, r1, r2, r3)
        lk = lam[k]
        if lk > 0.0:
            z_inf = p / lk
            g_const += hk[k] * z_inf
            ck = hk[k] * (z - z_inf)
        else:
            g_const += hk[k] * z
            g_lin += hk[k] * p
            ck = 0.0
        if k == 0:
            c0 = ck
        elif k == 1:
            c1 = ck
        elif k == 2:
            c2 = ck
        elif k == 3:
            c3 = ck
        else:
            c4 = ck
    lo = 0.0
    hi = -1.0
    for j in range(1, 65):
        t = horizon_s * (j / 64.0) * (j / 64.0)
        if _clearance_path(t, g_const, g_lin, lam, c0, c1, c2, c3, c4) <= 0.0:
            hi = t
            break
        lo = t
    if hi < 0.0:
        return math.inf
    tol = 1e-9 * horizon_s
    for _ in range(100):
        if hi - lo <= tol:
            break
        mid = 0.5 * (lo + hi)
        if _clearance_path(mid, g_const, g_lin, lam, c0, c1, c2, c3, c4) <= 0.0:
            hi = mid
        else:
            lo = mid
    return hi


@jit(inline=True)
def journal_heat_fraction(constants, race_speed_rad_s, sync_speed_rad_s, force_n, whirl_speed_rad_s):
    """Share of the rotor-race sliding heat mu W (R - d)|Omega_sync - Omega| that goes into the journal (the rest
    into the inner race).

    ``rotor_race_heat_partition = blok``: Blok / Jaeger partition for two bodies of one material, each surface moving
    past the contact at V_i, in Tian & Kennedy's form valid at any Peclet number (flash temperature of a body ~
    q_i / sqrt(1.273 + Pe_i)): beta_journal = sqrt(1.273 + Pe_j) / (sqrt(1.273 + Pe_j) + sqrt(1.273 + Pe_r)),
    Pe = V b / (2 kappa), b the Hertz half-width of the journal in the bore at W. Relative to the contact point, which
    moves round the bore at the whirl speed w_w (rad/s, 0: the rotor pressed in one direction, as in the
    quasi-static model), the journal surface moves at V_j = |(R - d) Omega_sync - r_j w_w| and the race bore at
    V_r = (R - d)|Omega - w_w| (their difference is the sliding speed, whatever the whirl). ``fixed``: the parameter
    ``journal_heat_fraction``."""
    if not constants.blok_partition:
        return constants.fixed_journal_fraction
    bore = constants.bore_radius_m
    v_j = abs(bore * sync_speed_rad_s - constants.journal_radius_m * whirl_speed_rad_s)
    v_r = abs(bore * (race_speed_rad_s - whirl_speed_rad_s))
    scale = constants.peclet_per_m_s_sqrt_n * math.sqrt(force_n if force_n > 0.0 else 0.0)
    s_j = math.sqrt(1.273 + scale * v_j)
    s_r = math.sqrt(1.273 + scale * v_r)
    return s_j / (s_j + s_r)


@jit(inline=True)
def heat_inputs(internal_heat_w, contact_heat_w, inner_fraction, balls_fraction, journal_fraction):
    """Node heat inputs (journal, inner race, balls, outer race), W, from the heat inside the bearing (split by the
    map's ``heat_inner_fraction`` / ``heat_balls_fraction``, the outer race taking the rest) and the rotor-race
    contact heat (split by :func:`journal_heat_fraction`). Their sum is the two heats' sum."""
    q_journal = journal_fraction * contact_heat_w
    q_inner = (contact_heat_w - q_journal) + inner_fraction * internal_heat_w
    q_balls = balls_fraction * internal_heat_w
    q_outer = internal_heat_w - inner_fraction * internal_heat_w - q_balls
    return q_journal, q_inner, q_balls, q_outer
