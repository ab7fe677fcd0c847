"""Time-varying mesh stiffness of a spur or helical gear pair from its geometry.

Pure numpy/scipy; runs once when a model is compiled (never in an integration loop).
The result is periodic in the mesh phase ``Phi = teeth_pinion * pinion_angle`` and is
handed to the engine as a Fourier series in ``Phi`` (``MeshStiffnessCurve.fourier``).

Method (potential energy / "energy method")
-------------------------------------------
Each tooth is a non-uniform cantilever beam in the transverse section, built in at the
base circle (Yang & Lin 1987; Tian 2004), loaded at the contact point by the mesh force
along the line of action. Per tooth pair the compliances add in series exactly as in the
EV paper (the two-stage helical EV transmission study, its K_m formula)::

    1/k_pair = 1/k_h + sum_{c = pinion, gear} (1/k_a,c + 1/k_b,c + 1/k_f,c + 1/k_s,c)

* k_h  Hertzian contact, constant along the path: ``k_h = pi E L / (4 (1 - nu^2))``
  (Yang D.C.H., Sun Z.S., J. Mech. Trans. Autom. Des. 107 (1985) 529-535; as used by
  Tian 2004 and Liang, Zuo & Pandey 2014).
* k_b, k_s, k_a  bending, shear and axial compression of the tooth beam
  (Yang D.C.H., Lin J.Y., "Hertzian damping, tooth friction and bending elasticity in gear
  impact dynamics", J. Mech. Trans. Autom. Des. 109 (1987) 189-196; Tian X., MSc thesis,
  Univ. of Alberta 2004; Chaari F., Fakhfakh T., Haddar M., Eur. J. Mech. A/Solids 28
  (2009) 461-468; Liang X., Zuo M.J., Pandey M., Mech. Mach. Theory 76 (2014) 20-38)::

      1/k_b = int (cos(a1)(d - x) - sin(a1) h)^2 / (E I_x) dx,   I_x = 2 h_x^3 L / 3
      1/k_s = int 1.2 cos^2(a1) / (G A_x) dx,                   A_x = 2 h_x L
      1/k_a = int sin^2(a1) / (E A_x) dx,                       G = E / (2 (1 + nu))

  over the tooth from its built-in section to the contact point. The involute is
  parametrised by ``alpha`` in [-alpha_2, alpha_1] (alpha_2 = half tooth angle on the base
  circle, alpha_1 = load angle at the contact, the angle between the force and the normal
  to the tooth centre line): ``h_x = r_b((alpha + alpha_2) cos(alpha) - sin(alpha))``,
  ``x = r_b((alpha + alpha_2) sin(alpha) + cos(alpha) - cos(alpha_2))``,
  ``dx = r_b (alpha + alpha_2) cos(alpha) dalpha``; d, h are x and h_x at alpha_1.
  Base circle below the root circle (z > ~42 at 20 deg): the beam is built in at the root
  circle, the integral starts where the involute meets the root circle. Root circle below
  the base circle: the piece between root and base circle is a straight-sided beam of
  half thickness ``r_b sin(alpha_2)`` (Chen Z., Shao Y., Eng. Fail. Anal. 18 (2011)
  2149-2164; Liang et al. 2014), integrated in closed form.
* k_f  fillet-foundation (gear body) flexibility of Sainsot P., Velex P., Duverger O.,
  "Contribution of gear body to tooth deflections - a new bidimensional analytical
  formula", J. Mech. Des. 126(4) (2004) 748-752::

      1/k_f = cos^2(a1) / (E L) * (L* (u_f/S_f)^2 + M* (u_f/S_f) + P* (1 + Q* tan^2(a1)))
      X*(h_f, theta_f) = A/theta_f^2 + B h_f^2 + C h_f/theta_f + D/theta_f + E h_f + F

  with h_f = r_f / r_bore, S_f = 2 r_f theta_f, u_f = distance along the tooth centre
  line from the root circle to where the line of action crosses it, and the table of that
  paper (coefficients in ``SAINSOT_2004_COEFFICIENTS``; the same numbers appear in public
  implementations, e.g. petrobras/ross ``gear_mesh_TVMS.py`` and the PHM-BGU gear model).
  Sainsot et al. fitted them for 1.4 <= h_f <= 7 and 0.01 <= theta_f <= 0.12 rad; pinions
  with fewer than ~25 teeth have theta_f above that range and the formula is extrapolated
  there (as every paper using it does). theta_f is the half angle of the tooth at the root
  circle where the rack-generated fillet meets it (basic rack dedendum ``dedendum_coeff``,
  tip radius ``cutter_tip_radius_coeff``; ISO 53 profile A: 1.25 m and 0.38 m).

Load sharing: the pairs in contact at a mesh phase act in parallel (sum of pair
stiffnesses); pair n sits ``n`` base pitches behind the newest one on the line of action.
Helical gears: the face width is cut into ``n_slices`` thin spur slices in the transverse
section (transverse module and pressure angle), slice k at axial position z_k lagging the
front face by ``z_k tan(beta_b)`` along the line of action; slice stiffnesses add (slice
integration method, as in the EV paper). Slices are uncoupled (no elastic coupling along
the face width), which overstates the ripple slightly for real helical teeth.

Phase origin and direction
--------------------------
``mesh_phase_rad = 0``: a new tooth pair enters contact at point A, the start of the
active line of action (gear tip circle, pinion flank root), on the front face (z = 0).
The phase grows with the pinion rotating so that contact moves from A toward B (the
pinion tip); one mesh period (2 pi) = one transverse base pitch of travel of the contact.

``direction``: "normal" (default) gives the stiffness along the normal line of action,
k_n = dF_n/d(delta_n), the form of the EV and AMT papers (F_n decomposed with
cos(alpha_n) cos(beta)); "transverse" gives k_t = dF_bt/d(delta_t) along the transverse
line of action (delta_t = r_b1 theta_1 - r_b2 theta_2 in the transverse plane).
k_n = k_t / cos^2(beta_b); identical for spur gears. For helical slices the Hertz line
length of a slice is dz / cos(beta_b) (normal plane); the beam terms act in the
transverse plane.

Assumptions
-----------
Both gears of one isotropic material (E, nu); plane-stress beam (E, not E/(1-nu^2)) as
Tian and Liang; frictionless, static, no tooth modifications, no manufacturing error;
linear Hertz term (load-independent); operating centre distance from the profile-shift
sum (zero-backlash mesh), tip circles ``r_p + m_n (addendum_coeff + x)`` without tip
shortening.

Accuracy
--------
The tooth integrals use a fixed ``N_GAUSS_LEGENDRE``-point Gauss-Legendre rule on
[alpha_lower, alpha_1] (integrands are smooth there); against scipy.integrate.quad the
per-pair compliance agrees to better than 1e-9 relative (checked in the tests). The
discretisation error of the curve is that of the sampling: ``n_phase`` points per mesh
period and ``n_slices`` slices (helical ripple is resolved to about 1/n_slices of the spur
step).

Reference pair of the AMT paper (z = 17/48, m_n = 2.5 mm, alpha_n = 20 deg,
beta = 17.08 deg; face width not given, ASSUMED 20 mm; bores assumed 0.5 r_f; E = 2.068e11,
nu = 0.3); published mean 2.229e8 N/m, amplitude 0.82e8 N/m. Produced by::

    .venv/bin/python -c "from gear_dynamics.model.mesh_stiffness_geometry import *; \
g = GearPairGeometry(module_m=2.5e-3, teeth_pinion=17, teeth_gear=48, face_width_m=20e-3, \
helix_angle_deg=17.08); c = mesh_stiffness_curve(g); k0, a, b = c.fourier(1); \
print(c.contact_ratio_transverse, c.contact_ratio_overlap, c.mean_N_per_m, (a[0]**2+b[0]**2)**0.5)"

gives eps_alpha = 1.535, eps_beta = 0.748, mean 4.48e8 N/m along the normal line of action
(4.14e8 N/m transverse) and a first-harmonic amplitude of 0.45e8 N/m. Same order of
magnitude as the published mean (2.0x higher), not tuned: the unknown face width scales the
mean linearly (the published mean corresponds to b = 10 mm here), and with eps_beta = 0.75
the published amplitude 0.82e8 N/m (37 % of the mean) is larger than the slice model's 10 %.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal, NamedTuple, TypedDict, overload

import numpy as np
import numpy.typing as npt

__all__ = [
    "GearPairGeometry",
    "MeshStiffnessCurve",
    "SAINSOT_2004_COEFFICIENTS",
    "N_GAUSS_LEGENDRE",
    "mesh_stiffness_curve",
    "mesh_stiffness_at",
    "single_pair_stiffness_per_width",
    "tooth_compliance_terms",
    "transverse_contact_ratio",
    "overlap_ratio",
    "fourier_eval",
]

#: Sainsot, Velex & Duverger (2004), J. Mech. Des. 126(4) 748-752, table of the
#: coefficients of X*(h_f, theta_f) = A/theta_f^2 + B h_f^2 + C h_f/theta_f + D/theta_f
#: + E h_f + F, rows L*, M*, P*, Q*; columns A, B, C, D, E, F.
SAINSOT_2004_COEFFICIENTS = np.array([
    #  A            B            C            D            E        F
    [-5.574e-5, -1.9986e-3, -2.3015e-4, 4.7702e-3, 0.0271, 6.8045],   # L*
    [60.111e-5, 28.100e-3, -83.431e-4, -9.9256e-3, 0.1624, 0.9086],   # M*
    [-50.952e-5, 185.50e-3, 0.0538e-4, 53.300e-3, 0.2895, 0.9236],    # P*
    [-6.2042e-5, 9.0889e-3, -4.0964e-4, 7.8297e-3, -0.1472, 0.6904],  # Q*
])

#: Gauss-Legendre nodes per tooth integral.
N_GAUSS_LEGENDRE = 48
_GL_X, _GL_W = np.polynomial.legendre.leggauss(N_GAUSS_LEGENDRE)


# one gear's transverse geometry (GearPairGeometry._gear): z, x, the circles r_p, r_b, r_a, r_f (m), the
# half tooth angle on the base circle alpha_2 and the root half angle theta_f (rad)
GearDims = dict[str, float]


class MeshDims(TypedDict):
    """The pair's mesh geometry (GearPairGeometry._mesh): lengths in m along the line of action."""
    g1: GearDims            # pinion
    g2: GearDims            # gear
    alpha_w: float          # working pressure angle, rad
    centre: float           # centre distance
    T1T2: float             # the line of action between the base-circle tangent points
    s_A: float              # start of contact, from T1
    s_B: float              # end of contact, from T1


class PairCompliance(TypedDict):
    """One tooth pair's compliances per unit width at contact positions (_pair_compliance_terms)."""
    beam: np.ndarray        # both teeth's axial, bending, shear and fillet compliances
    h: float                # Hertz compliance (spur form)
    inside: np.ndarray      # the position is on the path of contact
    pinion: dict[str, np.ndarray]   # tooth_compliance_terms of the pinion's tooth
    gear: dict[str, np.ndarray]


def _inv(a: float) -> float:
    """Involute function inv(a) = tan(a) - a (a in rad)."""
    value: float = np.tan(a) - a
    return value


def _inv_inverse(v: float) -> float:
    """Angle a (rad) with inv(a) = v (v >= 0), by Newton from a = (3 v)^(1/3)."""
    a = (3.0 * v) ** (1.0 / 3.0) if v > 0 else 0.0
    for _ in range(50):
        f = math.tan(a) - a - v
        step = f / (math.tan(a) ** 2 + 1e-300)
        a -= step
        if abs(step) < 1e-15:
            break
    return a


# --------------------------------------------------------------------------- inputs


def _bad(field_name: str, value: object, expected: str) -> ValueError:
    return ValueError(f"GearPairGeometry.{field_name} = {value!r}: expected {expected}")


@dataclass(frozen=True, kw_only=True)
class GearPairGeometry:
    """An external spur or helical gear pair, all lengths in m and angles in degrees.

    module_m            normal module m_n (m); the transverse module is m_n / cos(beta).
    teeth_pinion/gear   tooth numbers z1 (pinion, the driver whose angle sets the mesh
                        phase) and z2.
    face_width_m        common (effective) face width b (m).
    pressure_angle_deg  normal pressure angle of the basic rack alpha_n (deg).
    helix_angle_deg     reference helix angle beta (deg), 0 for spur; the sign (hand) does
                        not change the stiffness.
    addendum_coeff      tooth addendum h_a* (addendum = m_n (h_a* + x)).
    dedendum_coeff      basic-rack dedendum h_f* (dedendum = m_n (h_f* - x)); 1.25 standard.
    cutter_tip_radius_coeff  basic-rack tip radius rho_f* (m_n units), 0.38 (ISO 53 A);
                        only sets the root half angle theta_f of the Sainsot formula.
    profile_shift_pinion/gear  profile shift coefficients x1, x2; the operating centre
                        distance follows from x1 + x2 (zero backlash).
    youngs_modulus_Pa, poisson_ratio  material of both gears.
    bore_radius_pinion_m/gear_m  inner radius of the gear body (shaft bore) used by the
                        Sainsot fillet-foundation term (h_f = r_f / r_bore); None means
                        0.5 r_f (h_f = 2, a typical bore). Sensitivity (19/48 pair): the
                        mean stiffness is +7 % at h_f = 1.4 and -17 % at h_f = 3.3 (the
                        body is clamped at the bore, so a thicker body is more compliant).
    """

    module_m: float
    teeth_pinion: int
    teeth_gear: int
    face_width_m: float
    pressure_angle_deg: float = 20.0
    helix_angle_deg: float = 0.0
    addendum_coeff: float = 1.0
    dedendum_coeff: float = 1.25
    cutter_tip_radius_coeff: float = 0.38
    profile_shift_pinion: float = 0.0
    profile_shift_gear: float = 0.0
    youngs_modulus_Pa: float = 2.068e11
    poisson_ratio: float = 0.3
    bore_radius_pinion_m: float | None = None
    bore_radius_gear_m: float | None = None

    def __post_init__(self) -> None:
        self._check_ranges()
        self._check_bores()
        self._check_teeth()
        self._check_contact_on_involutes()

    def _number(self, name: str) -> float:
        """Field ``name`` as a float, refused unless a finite number."""
        v = getattr(self, name)
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) \
                or not math.isfinite(float(v)):
            raise _bad(name, v, "a finite number")
        return float(v)

    def _check_ranges(self) -> None:
        """Each input on its own: tooth numbers, module, widths, angles, coefficients and material in range."""
        number = self._number
        for name in ("teeth_pinion", "teeth_gear"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 5:
                raise _bad(name, v, "an integer number of teeth >= 5")
        if number("module_m") <= 0 or self.module_m > 1.0:
            raise _bad("module_m", self.module_m, "a module in m, 0 < m <= 1 (e.g. 2.5e-3)")
        if number("face_width_m") <= 0:
            raise _bad("face_width_m", self.face_width_m, "a face width in m > 0")
        if not 5.0 <= number("pressure_angle_deg") <= 35.0:
            raise _bad("pressure_angle_deg", self.pressure_angle_deg, "degrees in [5, 35]")
        if not 0.0 <= abs(number("helix_angle_deg")) <= 45.0:
            raise _bad("helix_angle_deg", self.helix_angle_deg, "degrees with |beta| <= 45")
        if not 0.5 <= number("addendum_coeff") <= 1.5:
            raise _bad("addendum_coeff", self.addendum_coeff, "a value in [0.5, 1.5] (1.0 standard)")
        if not number("dedendum_coeff") > self.addendum_coeff:
            raise _bad("dedendum_coeff", self.dedendum_coeff,
                       f"more than addendum_coeff = {self.addendum_coeff} (1.25 standard)")
        if not 0.0 <= number("cutter_tip_radius_coeff") <= 0.6:
            raise _bad("cutter_tip_radius_coeff", self.cutter_tip_radius_coeff, "a value in [0, 0.6]")
        for name in ("profile_shift_pinion", "profile_shift_gear"):
            if not -1.0 <= number(name) <= 1.5:
                raise _bad(name, getattr(self, name), "a profile shift coefficient in [-1, 1.5]")
        if not 1e9 <= number("youngs_modulus_Pa") <= 1e13:
            raise _bad("youngs_modulus_Pa", self.youngs_modulus_Pa, "Pa in [1e9, 1e13] (steel 2.068e11)")
        if not 0.0 <= number("poisson_ratio") < 0.5:
            raise _bad("poisson_ratio", self.poisson_ratio, "a value in [0, 0.5)")

    def _check_bores(self) -> None:
        """Bore radii, when given, > 0 and inside the root circle."""
        for name, z, x in (("bore_radius_pinion_m", self.teeth_pinion, self.profile_shift_pinion),
                           ("bore_radius_gear_m", self.teeth_gear, self.profile_shift_gear)):
            v = getattr(self, name)
            if v is None:
                continue
            r_f = self._gear(z, x)["r_f"]
            if self._number(name) <= 0 or v >= r_f:
                raise _bad(name, v, f"None or a bore radius in m with 0 < r < root radius {r_f:.6g}")

    def _check_teeth(self) -> None:
        """Each gear's tooth: a positive root radius, and not pointed at the tip."""
        for z, x, who in ((self.teeth_pinion, self.profile_shift_pinion, "pinion"),
                          (self.teeth_gear, self.profile_shift_gear, "gear")):
            g = self._gear(z, x)
            if g["r_f"] <= 0:
                raise _bad(f"teeth_{who}", z, "enough teeth for a positive root radius")
            if g["alpha_2"] - _inv(math.acos(g["r_b"] / g["r_a"])) <= 0:
                raise _bad(f"profile_shift_{who}", x, f"a shift that does not make the {who} tooth pointed")

    def _check_contact_on_involutes(self) -> None:
        """Mesh feasibility: the contact must stay on the involute of both teeth."""
        m = self._mesh()
        for who, s_start, g in (("pinion", m["s_A"], m["g1"]), ("gear", m["T1T2"] - m["s_B"], m["g2"])):
            if s_start <= 0:
                raise _bad(f"teeth_{who}", g["z"], "a pair without interference (mating tip cuts below "
                           f"the {who} base circle; use fewer teeth on the mate or a positive shift)")
            r_start = math.hypot(g["r_b"], s_start)
            if r_start < g["r_f"]:
                raise _bad(f"teeth_{who}", g["z"], f"a pair whose contact starts above the {who} root circle")

    # -- derived geometry (transverse section) --------------------------------------
    @property
    def beta_rad(self) -> float:
        return math.radians(self.helix_angle_deg)

    @property
    def alpha_t_rad(self) -> float:
        """Transverse pressure angle (rad)."""
        return math.atan(math.tan(math.radians(self.pressure_angle_deg)) / math.cos(self.beta_rad))

    @property
    def beta_b_rad(self) -> float:
        """Base helix angle (rad): tan(beta_b) = tan(beta) cos(alpha_t)."""
        return math.atan(abs(math.tan(self.beta_rad)) * math.cos(self.alpha_t_rad))

    @property
    def transverse_module_m(self) -> float:
        return self.module_m / math.cos(self.beta_rad)

    @property
    def base_pitch_transverse_m(self) -> float:
        return math.pi * self.transverse_module_m * math.cos(self.alpha_t_rad)

    def _gear(self, z: int, x: float) -> GearDims:
        m_n, m_t, a_t = self.module_m, self.transverse_module_m, self.alpha_t_rad
        a_n = math.radians(self.pressure_angle_deg)
        r_p = z * m_t / 2.0
        r_b = r_p * math.cos(a_t)
        r_a = r_p + m_n * (self.addendum_coeff + x)
        r_f = r_p - m_n * (self.dedendum_coeff - x)
        # half tooth angle on the base circle: s_t/(2 r_p) + inv(alpha_t), with the transverse
        # reference tooth thickness s_t = m_t (pi/2 + 2 x tan(alpha_n))
        alpha_2 = (math.pi / 2.0 + 2.0 * x * math.tan(a_n)) / z + float(_inv(a_t))
        # root half angle where the rack-generated fillet meets the root circle (transverse):
        # theta_f = pi/z - w_c / r_p, w_c = half width of the rack tip flat at the tip-round
        # junction; independent of the profile shift.
        rho = self.cutter_tip_radius_coeff * m_n
        w_c = (math.pi * m_t / 4.0 - (self.dedendum_coeff * m_n - rho) * math.tan(a_t)
               - rho / math.cos(a_t))
        theta_f = math.pi / z - w_c / r_p
        return dict(z=z, x=x, r_p=r_p, r_b=r_b, r_a=r_a, r_f=r_f, alpha_2=alpha_2, theta_f=theta_f)

    def _mesh(self) -> MeshDims:
        g1 = self._gear(self.teeth_pinion, self.profile_shift_pinion)
        g2 = self._gear(self.teeth_gear, self.profile_shift_gear)
        a_t = self.alpha_t_rad
        x_sum = self.profile_shift_pinion + self.profile_shift_gear
        inv_w = float(_inv(a_t)) + 2.0 * math.tan(math.radians(self.pressure_angle_deg)) * x_sum / (
            self.teeth_pinion + self.teeth_gear)
        a_w = _inv_inverse(inv_w) if x_sum != 0 else a_t
        centre = (g1["r_b"] + g2["r_b"]) / math.cos(a_w)
        T1T2 = centre * math.sin(a_w)
        s_A = T1T2 - math.sqrt(g2["r_a"] ** 2 - g2["r_b"] ** 2)   # from T1: start of contact
        s_B = math.sqrt(g1["r_a"] ** 2 - g1["r_b"] ** 2)          # from T1: end of contact
        return MeshDims(g1=g1, g2=g2, alpha_w=a_w, centre=centre, T1T2=T1T2, s_A=s_A, s_B=s_B)


def transverse_contact_ratio(geometry: GearPairGeometry) -> float:
    """eps_alpha = (length of the path of contact) / (transverse base pitch)."""
    m = geometry._mesh()
    ratio: float = (m["s_B"] - m["s_A"]) / geometry.base_pitch_transverse_m
    return ratio


def overlap_ratio(geometry: GearPairGeometry) -> float:
    """eps_beta = b sin|beta| / (pi m_n) = b tan(beta_b) / p_bt."""
    return geometry.face_width_m * math.sin(abs(geometry.beta_rad)) / (math.pi * geometry.module_m)


# --------------------------------------------------------------------------- tooth model


def tooth_compliance_terms(gear: GearDims, tan_alpha_c: npt.ArrayLike, E: float, nu: float,
                           r_bore: float) -> dict[str, np.ndarray]:
    """Per-unit-width compliances of one tooth, (m/N)*m, at contact pressure angles alpha_c.

    ``gear`` is ``GearPairGeometry._gear(...)`` (transverse geometry), ``tan_alpha_c`` the
    tangent of the pressure angle at the contact point (= roll length / r_b), any shape.
    Returns dict with arrays "a" (axial), "b" (bending), "s" (shear), "f" (Sainsot
    fillet foundation), each multiplied by the face width L (so divide by L to get m/N).
    Formulas and sources: module docstring.
    """
    tc = np.asarray(tan_alpha_c, dtype=float)
    r_b, a2 = gear["r_b"], gear["alpha_2"]
    G = E / (2.0 * (1.0 + nu))
    a1 = tc - a2                                          # load angle alpha_1
    ca, sa = np.cos(a1), np.sin(a1)
    d_c = r_b * ((a1 + a2) * sa + ca - math.cos(a2))      # contact height above the base point
    h_c = r_b * ((a1 + a2) * ca - sa)                     # half thickness at the contact
    load = _ToothLoad(alpha_1=a1, cos=ca, sin=sa, height=d_c, half_thickness=h_c)
    inv_a, inv_b, inv_s = _beam_compliances(gear, load, E, G)
    inv_f = _fillet_foundation_compliance(gear, load, E, r_bore)
    return {"a": inv_a, "b": inv_b, "s": inv_s, "f": inv_f}


class _ToothLoad(NamedTuple):
    """Where the mesh force acts on a tooth (arrays, one element per contact point): the load angle
    alpha_1 (rad), its cosine and sine, the contact's height above the base point and the tooth's half
    thickness there (m)."""
    alpha_1: np.ndarray
    cos: np.ndarray
    sin: np.ndarray
    height: np.ndarray
    half_thickness: np.ndarray


def _beam_compliances(gear: GearDims, load: _ToothLoad, E: float, G: float
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The tooth's axial, bending and shear compliances (per unit width) as a cantilever of variable
    section: the involute part by Gauss-Legendre, the straight-sided piece below the base circle in closed
    form."""
    r_b, r_f, a2 = gear["r_b"], gear["r_f"], gear["alpha_2"]
    a1, ca, sa, d_c, h_c = load
    if r_f >= r_b:
        alpha_lo = math.tan(math.acos(r_b / r_f)) - a2    # involute meets the root circle
        L_rect = 0.0
    else:
        alpha_lo = -a2
        h_r = r_b * math.sin(a2)
        L_rect = r_b * math.cos(a2) - math.sqrt(r_f ** 2 - h_r ** 2)
    # Gauss-Legendre on [alpha_lo, a1] for every contact point (last axis = nodes).
    half = 0.5 * (a1 - alpha_lo)[..., None]
    al = alpha_lo + half * (_GL_X + 1.0)
    w = half * _GL_W
    cos_al, sin_al = np.cos(al), np.sin(al)
    hx = r_b * ((al + a2) * cos_al - sin_al)
    xx = r_b * ((al + a2) * sin_al + cos_al - math.cos(a2))
    dx = r_b * (al + a2) * cos_al
    arm = ca[..., None] * (d_c[..., None] - xx) - sa[..., None] * h_c[..., None]
    inv_b = np.sum(w * arm ** 2 / (E * (2.0 / 3.0) * hx ** 3) * dx, axis=-1)
    inv_s = np.sum(w * 1.2 * ca[..., None] ** 2 / (G * 2.0 * hx) * dx, axis=-1)
    inv_a = np.sum(w * sa[..., None] ** 2 / (E * 2.0 * hx) * dx, axis=-1)
    if L_rect > 0.0:
        # straight-sided piece between root and base circle, x in [-L_rect, 0]
        I_r = (2.0 / 3.0) * h_r ** 3
        A_r = 2.0 * h_r
        u0 = d_c
        u1 = d_c + L_rect
        # int_{u0}^{u1} (ca u - sa h_c)^2 du
        inv_b = inv_b + (((ca * u1 - sa * h_c) ** 3 - (ca * u0 - sa * h_c) ** 3) / (3.0 * ca)) / (E * I_r)
        inv_s = inv_s + 1.2 * ca ** 2 * L_rect / (G * A_r)
        inv_a = inv_a + sa ** 2 * L_rect / (E * A_r)
    return inv_a, inv_b, inv_s


def _fillet_foundation_compliance(gear: GearDims, load: _ToothLoad, E: float, r_bore: float) -> np.ndarray:
    """The fillet-foundation compliance (per unit width) of Sainsot et al. 2004."""
    r_b, r_f, a2 = gear["r_b"], gear["r_f"], gear["alpha_2"]
    a1, ca, sa, _, h_c = load
    theta_f = gear["theta_f"]
    h_f = r_f / r_bore
    basis = np.array([1.0 / theta_f ** 2, h_f ** 2, h_f / theta_f, 1.0 / theta_f, h_f, 1.0])
    Ls, Ms, Ps, Qs = SAINSOT_2004_COEFFICIENTS @ basis
    X_c = r_b * (ca + (a1 + a2) * sa)                     # contact point, from the gear centre
    u_f = X_c - h_c * np.tan(a1) - r_f
    S_f = 2.0 * r_f * theta_f
    inv_f: np.ndarray = ca ** 2 / E * (Ls * (u_f / S_f) ** 2 + Ms * (u_f / S_f) + Ps * (1.0 + Qs * np.tan(a1) ** 2))
    return inv_f


def _bore(gear: GearDims, value: float | None) -> float:
    return 0.5 * gear["r_f"] if value is None else float(value)


def single_pair_stiffness_per_width(geometry: GearPairGeometry, s_from_A_m: npt.ArrayLike) -> np.ndarray:
    """Stiffness of one tooth pair per unit face width, (N/m)/m, in the transverse plane.

    ``s_from_A_m``: contact position along the transverse line of action measured from A
    (start of contact), m; positions outside [0, path length] give 0. The Hertz term here
    is the spur form pi E / (4 (1 - nu^2)); ``mesh_stiffness_at`` corrects it for helical
    slices.
    """
    inv = _pair_compliance_terms(geometry, s_from_A_m)
    k = 1.0 / (inv["beam"] + inv["h"])
    return np.where(inv["inside"], k, 0.0)


def _pair_compliance_terms(geometry: GearPairGeometry, s_from_A_m: npt.ArrayLike) -> PairCompliance:
    m = geometry._mesh()
    E, nu = geometry.youngs_modulus_Pa, geometry.poisson_ratio
    s = np.asarray(s_from_A_m, dtype=float)
    L_path = m["s_B"] - m["s_A"]
    inside = (s >= 0.0) & (s <= L_path)
    sc = np.clip(s, 0.0, L_path)
    s1 = m["s_A"] + sc                      # roll length on the pinion (from T1)
    s2 = m["T1T2"] - s1                     # roll length on the gear (from T2)
    g1, g2 = m["g1"], m["g2"]
    t1 = tooth_compliance_terms(g1, s1 / g1["r_b"], E, nu, _bore(g1, geometry.bore_radius_pinion_m))
    t2 = tooth_compliance_terms(g2, s2 / g2["r_b"], E, nu, _bore(g2, geometry.bore_radius_gear_m))
    beam = sum(t1[k] + t2[k] for k in ("a", "b", "s", "f"))
    inv_h = 4.0 * (1.0 - nu ** 2) / (math.pi * E)
    return {"beam": beam, "h": inv_h, "inside": inside, "pinion": t1, "gear": t2}


# --------------------------------------------------------------------------- mesh


@overload
def mesh_stiffness_at(geometry: GearPairGeometry, mesh_phase_rad: npt.ArrayLike, *, n_slices: int | None = None,
                      direction: str = "normal", return_pairs: Literal[False] = False) -> np.ndarray: ...


@overload
def mesh_stiffness_at(geometry: GearPairGeometry, mesh_phase_rad: npt.ArrayLike, *, n_slices: int | None = None,
                      direction: str = "normal", return_pairs: Literal[True]) -> tuple[np.ndarray, np.ndarray]: ...


def mesh_stiffness_at(geometry: GearPairGeometry, mesh_phase_rad: npt.ArrayLike, *, n_slices: int | None = None,
                      direction: str = "normal",
                      return_pairs: bool = False) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Mesh stiffness (N/m) at mesh phases ``mesh_phase_rad`` (any shape, 2 pi periodic).

    Phase origin, direction and method: module docstring. ``n_slices`` defaults to 1 for
    spur and 20 for helical gears. With ``return_pairs`` also returns the number of distinct
    tooth pairs in contact anywhere on the face width (exact, from the geometry).
    """
    if direction not in ("normal", "transverse"):
        raise ValueError(f"direction = {direction!r}: expected 'normal' or 'transverse'")
    helical = geometry.helix_angle_deg != 0.0
    if n_slices is None:
        n_slices = 20 if helical else 1
    if isinstance(n_slices, bool) or not isinstance(n_slices, (int, np.integer)) or n_slices < 1:
        raise ValueError(f"n_slices = {n_slices!r}: expected an integer >= 1")
    phi = np.asarray(mesh_phase_rad, dtype=float)
    p_b = geometry.base_pitch_transverse_m
    m = geometry._mesh()
    L_path = m["s_B"] - m["s_A"]
    b = geometry.face_width_m
    tb = math.tan(geometry.beta_b_rad)
    cb = math.cos(geometry.beta_b_rad)
    n_pairs = int(math.ceil((L_path + b * tb) / p_b)) + 1
    # position of the newest pair on the front face, in [0, p_b)
    s0 = np.mod(phi, 2.0 * math.pi) / (2.0 * math.pi) * p_b
    z = (np.arange(n_slices) + 0.5) / n_slices * b
    lag = z * tb                                                  # (n_slices,)
    n = np.arange(n_pairs)
    s = s0[..., None, None] + n[:, None] * p_b - lag[None, :]     # (..., n_pairs, n_slices)
    inside = (s >= 0.0) & (s <= L_path)
    inv = _pair_compliance_terms(geometry, s[inside])             # only the loaded slices
    # slice of width dz: beam compliances act in the transverse plane; Hertz line length
    # dz / cos(beta_b) in the normal plane -> transverse Hertz stiffness k_hn cos^2(beta_b),
    # i.e. per unit width 1/(k_h' cos(beta_b)) = inv_h / cos(beta_b)
    k_t = np.zeros(s.shape)
    k_t[inside] = (b / n_slices) / (inv["beam"] + inv["h"] / cb)
    k: np.ndarray = np.sum(k_t, axis=(-1, -2))
    if direction == "normal":
        k = k / cb ** 2
    if not return_pairs:
        return k
    front = s0[..., None] + n * p_b
    pairs = np.sum((front >= 0.0) & (front - b * tb <= L_path), axis=-1)
    return k, pairs


@dataclass(frozen=True)
class MeshStiffnessCurve:
    """Mesh stiffness over one mesh period, sampled uniformly (endpoint 2 pi excluded).

    mesh_phase_rad      (n,) phases 2 pi i / n, i = 0..n-1 (phase origin: module docstring)
    stiffness_N_per_m   (n,) mesh stiffness along the line of action (``direction``)
    pairs_in_contact    (n,) int, tooth pairs in contact anywhere on the face width
    contact_ratio_transverse, contact_ratio_overlap   eps_alpha, eps_beta from geometry
    mean_N_per_m        phase average of the stiffness (= Fourier k0)
    direction           "normal" or "transverse"
    n_slices            slices across the face width used
    """

    mesh_phase_rad: np.ndarray
    stiffness_N_per_m: np.ndarray
    pairs_in_contact: np.ndarray
    contact_ratio_transverse: float
    contact_ratio_overlap: float
    mean_N_per_m: float
    direction: str = "normal"
    n_slices: int = 1
    geometry: GearPairGeometry | None = field(default=None, repr=False)

    @property
    def contact_ratio_total(self) -> float:
        return self.contact_ratio_transverse + self.contact_ratio_overlap

    @property
    def peak_to_peak_N_per_m(self) -> float:
        return float(np.max(self.stiffness_N_per_m) - np.min(self.stiffness_N_per_m))

    def fourier(self, n_harmonics: int) -> tuple[float, np.ndarray, np.ndarray]:
        """(k0, a, b) with k(Phi) = k0 + sum_{j=1..H} a_j cos(j Phi) + b_j sin(j Phi), N/m.

        Discrete Fourier coefficients of the samples (trapezoid rule on the periodic grid,
        exact for the sampled trigonometric interpolant); the Nyquist term (j = n/2, n
        even) is halved so that H = n // 2 reproduces the samples exactly. The arrays fit
        ``gear_dynamics.model.fourier.FourierSeries(mean=k0, cos=a, sin=b)``.
        """
        n = len(self.stiffness_N_per_m)
        if isinstance(n_harmonics, bool) or not isinstance(n_harmonics, (int, np.integer)) \
                or not 0 <= n_harmonics <= n // 2:
            raise ValueError(f"n_harmonics = {n_harmonics!r}: expected an integer in [0, {n // 2}] "
                             f"(half the {n} phase samples)")
        c = np.fft.rfft(self.stiffness_N_per_m) / n
        k0 = float(c[0].real)
        a = 2.0 * c[1:n_harmonics + 1].real
        b = -2.0 * c[1:n_harmonics + 1].imag
        if n % 2 == 0 and n_harmonics == n // 2:
            a[-1] *= 0.5
            b[-1] = 0.0
        return k0, a, b


def fourier_eval(k0: float, cos_coeffs: Sequence[float] | np.ndarray, sin_coeffs: Sequence[float] | np.ndarray,
                 mesh_phase_rad: npt.ArrayLike) -> np.ndarray:
    """Evaluate k0 + sum_j a_j cos(j Phi) + b_j sin(j Phi) at ``mesh_phase_rad``."""
    phi = np.asarray(mesh_phase_rad, dtype=float)
    j = np.arange(1, len(cos_coeffs) + 1)
    ang = phi[..., None] * j
    k: np.ndarray = k0 + np.cos(ang) @ np.asarray(cos_coeffs) + np.sin(ang) @ np.asarray(sin_coeffs)
    return k


def mesh_stiffness_curve(geometry: GearPairGeometry, n_phase: int = 256, n_slices: int | None = None,
                         *, direction: str = "normal") -> MeshStiffnessCurve:
    """Sample the mesh stiffness over one mesh period (see ``mesh_stiffness_at``).

    ``n_phase`` samples per mesh period (>= 8); ``n_slices`` defaults to 1 (spur) or 20
    (helical). 256 phases x 20 slices take about 0.05 s.
    """
    if isinstance(n_phase, bool) or not isinstance(n_phase, (int, np.integer)) or n_phase < 8:
        raise ValueError(f"n_phase = {n_phase!r}: expected an integer >= 8")
    if n_slices is None:
        n_slices = 20 if geometry.helix_angle_deg != 0.0 else 1
    phi = 2.0 * math.pi * np.arange(n_phase) / n_phase
    k, pairs = mesh_stiffness_at(geometry, phi, n_slices=n_slices, direction=direction, return_pairs=True)
    return MeshStiffnessCurve(
        mesh_phase_rad=phi,
        stiffness_N_per_m=k,
        pairs_in_contact=pairs.astype(int),
        contact_ratio_transverse=transverse_contact_ratio(geometry),
        contact_ratio_overlap=overlap_ratio(geometry),
        mean_N_per_m=float(np.mean(k)),
        direction=direction,
        n_slices=int(n_slices),
        geometry=geometry,
    )
