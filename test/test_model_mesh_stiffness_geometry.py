"""Tests of gear_dynamics.model.mesh_stiffness_geometry (mesh stiffness from geometry).

Independent published reference values
--------------------------------------
ISO 6336-1:2006 (Calculation of load capacity of spur and helical gears - Part 1), clause
9 "Tooth stiffness parameters c' and c_gamma", Method B:

* theoretical single stiffness of a solid steel spur pair, N/(mm um)::

      1/c'_th = q' = 0.04723 + 0.15551/z_n1 + 0.25791/z_n2 - 0.00635 x1 - 0.11654 x1/z_n1
                     - 0.00193 x2 - 0.24188 x2/z_n2 + 0.00529 x1^2 + 0.00182 x2^2

  (coefficients C1..C9 of the standard; the same numbers are used in public ISO 6336
  implementations, e.g. ddjokic/python-gearbox ``standards/iso.py``);
* single stiffness c' = c'_th C_M C_R C_B cos(beta), C_M = 0.8 (theory-to-measurement
  correction), C_R = 1 (solid gear body), C_B = [1 + 0.5 (1.2 - h_fP/m_n)][1 - 0.02 (20 -
  alpha_n)] = 0.975 for the h_fP = 1.25 m_n, 20 deg basic rack;
* mean mesh stiffness c_gamma_alpha = c' (0.75 eps_alpha + 0.25) (eps_alpha >= 1.2).

c' is the maximum stiffness of one tooth pair (single contact, near the pitch point),
c_gamma_alpha the mean of the mesh stiffness over a mesh period, both per mm of face width.
They are empirical values calibrated on measurements, not a potential-energy model, so they
are an independent check of both the single-pair and the mesh level. Tolerance 15 %: the
standard itself applies C_M = 0.8, i.e. a 20 % gap between elastic theory and measured
stiffness, and analytical models (with their choice of fillet/foundation model and bore)
typically sit 5-15 % from ISO. Measured agreement (reported in the assertion messages):
single pair +12.6 %, mean mesh +10.6 %.

Reference pair: Tian X. (2004), MSc thesis, University of Alberta, "Dynamic simulation for
system response of gearbox including localized gear faults" (also Wu, Zuo & Parey, J. Sound
Vib. 317 (2008) 608-624; Liang, Zuo & Pandey, Mech. Mach. Theory 76 (2014) 20-38):
z = 19/48, m = 3.2 mm, alpha = 20 deg, b = 16 mm, E = 2.068e11 Pa, nu = 0.3. Its published
single/double-zone stiffness numbers could not be retrieved here (only page openings of the
papers were accessible), so the comparison uses ISO 6336-1 on that pair.

AMT paper pair (the two-speed AMT helical pair study: z = 17/48, m_n = 2.5 mm,
beta = 17.08 deg, published mean 2.229e8 N/m, face width not given): order-of-magnitude
check only, with an assumed 20 mm face width (not tuned).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import quad

from gear_dynamics.model.mesh_stiffness_geometry import (
    SAINSOT_2004_COEFFICIENTS,
    GearPairGeometry,
    MeshStiffnessCurve,
    fourier_eval,
    mesh_stiffness_at,
    mesh_stiffness_curve,
    single_pair_stiffness_per_width,
    tooth_compliance_terms,
)

E_STEEL = 2.068e11
NU = 0.3


def tian_pair(**kw) -> GearPairGeometry:
    base = dict(module_m=3.2e-3, teeth_pinion=19, teeth_gear=48, face_width_m=16e-3,
                pressure_angle_deg=20.0, youngs_modulus_Pa=E_STEEL, poisson_ratio=NU)
    base.update(kw)
    return GearPairGeometry(**base)


def closed_form_contact_ratio(m, z1, z2, alpha_deg, ha=1.0):
    """Textbook eps_alpha of a standard (x = 0) spur pair at standard centre distance."""
    a = math.radians(alpha_deg)
    r1, r2 = z1 * m / 2, z2 * m / 2
    rb1, rb2 = r1 * math.cos(a), r2 * math.cos(a)
    ra1, ra2 = r1 + ha * m, r2 + ha * m
    return (math.sqrt(ra1**2 - rb1**2) + math.sqrt(ra2**2 - rb2**2) - (r1 + r2) * math.sin(a)) / (
        math.pi * m * math.cos(a))


def iso6336_single_and_mesh_stiffness(z1, z2, b_mm, eps_alpha, x1=0.0, x2=0.0, alpha_n_deg=20.0, h_fP=1.25):
    """ISO 6336-1:2006 Method B c' and c_gamma_alpha times face width, N/m (spur, solid)."""
    q = (0.04723 + 0.15551 / z1 + 0.25791 / z2 - 0.00635 * x1 - 0.11654 * x1 / z1
         - 0.00193 * x2 - 0.24188 * x2 / z2 + 0.00529 * x1**2 + 0.00182 * x2**2)
    c_th = 1.0 / q                                   # N/(mm um)
    C_M, C_R = 0.8, 1.0
    C_B = (1 + 0.5 * (1.2 - h_fP)) * (1 - 0.02 * (20.0 - alpha_n_deg))
    c_single = c_th * C_M * C_R * C_B                # N/(mm um), cos(beta) = 1
    c_gamma = c_single * (0.75 * eps_alpha + 0.25)
    to_N_per_m = b_mm * 1e6                          # N/(mm um) * mm = N/um = 1e6 N/m
    return c_single * to_N_per_m, c_gamma * to_N_per_m


# ----------------------------------------------------------------------------- published


def test_tian_pair_against_iso6336_single_and_mesh_stiffness():
    g = tian_pair()
    c = mesh_stiffness_curve(g, n_phase=512)
    k_single_iso, k_mesh_iso = iso6336_single_and_mesh_stiffness(19, 48, 16.0, c.contact_ratio_transverse)
    # ISO c' = 2.053e8 N/m, c_gamma_alpha = 3.047e8 N/m for this pair
    assert k_single_iso == pytest.approx(2.053e8, rel=2e-3)
    assert k_mesh_iso == pytest.approx(3.047e8, rel=2e-3)

    L = np.linspace(0.0, c.contact_ratio_transverse * g.base_pitch_transverse_m, 2001)
    k_pair_max = float(np.max(single_pair_stiffness_per_width(g, L))) * g.face_width_m
    dev_single = k_pair_max / k_single_iso - 1.0
    dev_mesh = c.mean_N_per_m / k_mesh_iso - 1.0
    assert abs(dev_single) < 0.15, (f"max single-pair stiffness {k_pair_max:.4g} vs ISO c'b {k_single_iso:.4g}: "
                                    f"{dev_single:+.1%}")
    assert abs(dev_mesh) < 0.15, (f"mean mesh stiffness {c.mean_N_per_m:.4g} vs ISO c_gamma b {k_mesh_iso:.4g}: "
                                  f"{dev_mesh:+.1%}")
    # the single-contact zone of the mesh curve is the single-pair stiffness
    single_zone = c.stiffness_N_per_m[c.pairs_in_contact == 1]
    assert np.max(single_zone) == pytest.approx(k_pair_max, rel=0.01)


def test_sainsot_coefficients_are_the_published_table():
    """Sainsot, Velex & Duverger 2004 table (L*, M*, P*, Q* rows; A..F columns)."""
    expected = {
        "L": (-5.574e-5, -1.9986e-3, -2.3015e-4, 4.7702e-3, 0.0271, 6.8045),
        "M": (60.111e-5, 28.100e-3, -83.431e-4, -9.9256e-3, 0.1624, 0.9086),
        "P": (-50.952e-5, 185.50e-3, 0.0538e-4, 53.300e-3, 0.2895, 0.9236),
        "Q": (-6.2042e-5, 9.0889e-3, -4.0964e-4, 7.8297e-3, -0.1472, 0.6904),
    }
    np.testing.assert_allclose(SAINSOT_2004_COEFFICIENTS, np.array(list(expected.values())), rtol=0, atol=0)


def test_hertz_term_is_the_standard_line_contact_form():
    """Yang & Sun 1985: k_h = pi E L / (4 (1 - nu^2)) (2.856e9 N/m for b = 16 mm)."""
    g = tian_pair()
    from gear_dynamics.model.mesh_stiffness_geometry import _pair_compliance_terms
    t = _pair_compliance_terms(g, np.array([0.005]))
    k_h = g.face_width_m / t["h"]
    assert k_h == pytest.approx(math.pi * E_STEEL * 16e-3 / (4 * (1 - NU**2)), rel=1e-12)
    assert k_h == pytest.approx(2.856e9, rel=1e-3)


def test_amt_paper_pair_order_of_magnitude():
    """AMT paper: mean 2.229e8 N/m (face width unknown; 20 mm assumed, not tuned)."""
    g = GearPairGeometry(module_m=2.5e-3, teeth_pinion=17, teeth_gear=48, face_width_m=20e-3,
                         helix_angle_deg=17.08)
    c = mesh_stiffness_curve(g)
    ratio = c.mean_N_per_m / 2.229e8
    assert 1 / 3 < ratio < 3, f"mean {c.mean_N_per_m:.4g} N/m vs published 2.229e8 (x{ratio:.2f})"


# ----------------------------------------------------------------------------- geometry


@pytest.mark.parametrize("z1,z2,m", [(19, 48, 3.2e-3), (25, 25, 2e-3), (17, 80, 5e-3), (60, 90, 1.5e-3)])
def test_contact_ratio_matches_closed_form(z1, z2, m):
    g = GearPairGeometry(module_m=m, teeth_pinion=z1, teeth_gear=z2, face_width_m=10e-3)
    c = mesh_stiffness_curve(g, n_phase=64)
    assert c.contact_ratio_transverse == pytest.approx(closed_form_contact_ratio(m, z1, z2, 20.0), rel=1e-12)
    assert c.contact_ratio_overlap == 0.0


def test_spur_load_sharing_and_phase_origin():
    g = tian_pair()
    c = mesh_stiffness_curve(g, n_phase=1000)
    eps = c.contact_ratio_transverse
    assert set(np.unique(c.pairs_in_contact)) == {1, 2}
    # phase 0: a new pair has just entered at A -> double contact for a fraction eps - 1
    assert c.pairs_in_contact[0] == 2
    assert np.mean(c.pairs_in_contact == 2) == pytest.approx(eps - 1.0, abs=2e-3)
    assert np.mean(c.pairs_in_contact) == pytest.approx(eps, abs=2e-3)
    # double zone is the sum of two single-pair stiffnesses one base pitch apart
    p_b = g.base_pitch_transverse_m
    s = 0.1 * p_b
    k2 = (single_pair_stiffness_per_width(g, s) + single_pair_stiffness_per_width(g, s + p_b)) * g.face_width_m
    assert mesh_stiffness_at(g, 0.1 * 2 * math.pi) == pytest.approx(float(k2), rel=1e-12)
    dbl = c.stiffness_N_per_m[c.pairs_in_contact == 2]
    sgl = c.stiffness_N_per_m[c.pairs_in_contact == 1]
    assert dbl.min() > 1.5 * sgl.max()


def test_helical_total_contact_ratio_is_transverse_plus_overlap():
    beta = 17.08
    g = GearPairGeometry(module_m=2.5e-3, teeth_pinion=17, teeth_gear=48, face_width_m=20e-3,
                         helix_angle_deg=beta)
    c = mesh_stiffness_curve(g, n_phase=256)
    eps_beta = 20e-3 * math.sin(math.radians(beta)) / (math.pi * 2.5e-3)
    assert c.contact_ratio_overlap == pytest.approx(eps_beta, rel=1e-12)
    assert c.contact_ratio_total == pytest.approx(c.contact_ratio_transverse + eps_beta, rel=1e-12)
    # the phase-averaged number of tooth pairs in contact anywhere on the face width
    # (the count is exact geometry, independent of the slicing; fine phase grid)
    phi = 2 * math.pi * np.arange(4000) / 4000
    _, pairs = mesh_stiffness_at(g, phi, n_slices=1, return_pairs=True)
    assert np.mean(pairs) == pytest.approx(c.contact_ratio_total, abs=1e-3)
    assert np.mean(c.pairs_in_contact) == pytest.approx(c.contact_ratio_total, abs=1e-2)
    # transverse contact ratio of the helical pair from its transverse section
    m_t = 2.5e-3 / math.cos(math.radians(beta))
    a_t = math.atan(math.tan(math.radians(20)) / math.cos(math.radians(beta)))
    r1, r2 = 17 * m_t / 2, 48 * m_t / 2
    rb1, rb2 = r1 * math.cos(a_t), r2 * math.cos(a_t)
    ra1, ra2 = r1 + 2.5e-3, r2 + 2.5e-3
    eps_a = (math.sqrt(ra1**2 - rb1**2) + math.sqrt(ra2**2 - rb2**2) - (r1 + r2) * math.sin(a_t)) / (
        math.pi * m_t * math.cos(a_t))
    assert c.contact_ratio_transverse == pytest.approx(eps_a, rel=1e-12)


def test_integer_overlap_ratio_flattens_the_ripple():
    beta = 15.0
    b = math.pi * 3.2e-3 / math.sin(math.radians(beta))       # eps_beta = 1 exactly
    hel = mesh_stiffness_curve(tian_pair(face_width_m=b, helix_angle_deg=beta), n_phase=256, n_slices=40)
    spur = mesh_stiffness_curve(tian_pair(face_width_m=b), n_phase=256)
    assert hel.contact_ratio_overlap == pytest.approx(1.0, rel=1e-12)
    r_hel = hel.peak_to_peak_N_per_m / hel.mean_N_per_m
    r_spur = spur.peak_to_peak_N_per_m / spur.mean_N_per_m
    assert r_spur > 0.4
    assert r_hel < 0.05 and r_hel < r_spur / 10, (r_hel, r_spur)
    # a non-integer overlap ratio leaves a clearly larger ripple than the integer one
    half = mesh_stiffness_curve(tian_pair(face_width_m=0.5 * b, helix_angle_deg=beta), n_phase=256, n_slices=40)
    assert half.peak_to_peak_N_per_m / half.mean_N_per_m > 3 * r_hel


def test_slice_count_converges_and_one_slice_per_width_scales():
    g = tian_pair(helix_angle_deg=20.0, face_width_m=30e-3)
    k20 = mesh_stiffness_curve(g, 128, 20).mean_N_per_m
    k80 = mesh_stiffness_curve(g, 128, 80).mean_N_per_m
    assert k20 == pytest.approx(k80, rel=2e-3)
    # spur stiffness is proportional to face width
    assert mesh_stiffness_curve(tian_pair(face_width_m=32e-3), 64).mean_N_per_m == pytest.approx(
        2 * mesh_stiffness_curve(tian_pair(), 64).mean_N_per_m, rel=1e-12)


def test_normal_and_transverse_directions():
    g = tian_pair(helix_angle_deg=20.0, face_width_m=30e-3)
    kn = mesh_stiffness_curve(g, 64, direction="normal").stiffness_N_per_m
    kt = mesh_stiffness_curve(g, 64, direction="transverse").stiffness_N_per_m
    np.testing.assert_allclose(kn, kt / math.cos(g.beta_b_rad) ** 2, rtol=1e-12)
    spur = tian_pair()
    np.testing.assert_allclose(mesh_stiffness_curve(spur, 64, direction="normal").stiffness_N_per_m,
                               mesh_stiffness_curve(spur, 64, direction="transverse").stiffness_N_per_m)
    with pytest.raises(ValueError, match="direction"):
        mesh_stiffness_curve(spur, 64, direction="axial")


# ----------------------------------------------------------------------------- periodicity, Fourier


@pytest.mark.parametrize("beta", [0.0, 17.08])
def test_stiffness_is_periodic_over_one_mesh_period(beta):
    g = tian_pair(helix_angle_deg=beta, face_width_m=20e-3)
    phi = np.linspace(0.013, 2 * math.pi - 0.013, 97)
    k = mesh_stiffness_at(g, phi)
    np.testing.assert_allclose(mesh_stiffness_at(g, phi + 2 * math.pi), k, rtol=1e-12)
    np.testing.assert_allclose(mesh_stiffness_at(g, phi - 6 * math.pi), k, rtol=1e-12)
    # helical: continuous across the wrap 2 pi -> 0 (no jump at the period boundary)
    if beta:
        eps = 1e-6
        assert mesh_stiffness_at(g, 2 * math.pi - eps) == pytest.approx(mesh_stiffness_at(g, eps), rel=0.02)


def test_fourier_reconstruction_matches_the_curve():
    for g in (tian_pair(), tian_pair(helix_angle_deg=17.08, face_width_m=20e-3)):
        for n in (256, 255):
            c = mesh_stiffness_curve(g, n_phase=n)
            k0, a, b = c.fourier(n // 2)
            assert k0 == pytest.approx(c.mean_N_per_m, rel=1e-12)
            np.testing.assert_allclose(fourier_eval(k0, a, b, c.mesh_phase_rad), c.stiffness_N_per_m,
                                       rtol=1e-9)
        # a truncated series is its least-squares approximation: error falls with H
        k = c.stiffness_N_per_m
        errs = [np.sqrt(np.mean((fourier_eval(*c.fourier(h), c.mesh_phase_rad) - k) ** 2)) for h in (1, 5, 25)]
        assert errs[0] > errs[1] > errs[2]
    # first harmonic against a direct projection
    c = mesh_stiffness_curve(tian_pair(), n_phase=256)
    k0, a, b = c.fourier(3)
    assert a[0] == pytest.approx(2 * np.mean(c.stiffness_N_per_m * np.cos(c.mesh_phase_rad)), rel=1e-10)
    assert b[0] == pytest.approx(2 * np.mean(c.stiffness_N_per_m * np.sin(c.mesh_phase_rad)), rel=1e-10)
    with pytest.raises(ValueError, match="n_harmonics"):
        c.fourier(129)


# ----------------------------------------------------------------------------- integrals


def test_tooth_integrals_match_scipy_quad():
    """Independent re-derivation in x with scipy.integrate.quad (incl. the root-to-base piece)."""
    g = tian_pair()
    for gear in (g._mesh()["g1"], g._mesh()["g2"]):
        r_b, r_f, a2 = gear["r_b"], gear["r_f"], gear["alpha_2"]
        G = E_STEEL / (2 * (1 + NU))
        for tan_c in (0.12, 0.35, 0.55):
            if math.hypot(1.0, tan_c) * r_b > gear["r_a"] or math.hypot(1.0, tan_c) * r_b < max(r_b, r_f):
                continue
            t = tooth_compliance_terms(gear, np.array([tan_c]), E_STEEL, NU, 0.5 * r_f)
            a1 = tan_c - a2
            Xc = r_b * (math.cos(a1) + (a1 + a2) * math.sin(a1))
            hc = r_b * ((a1 + a2) * math.cos(a1) - math.sin(a1))

            def profile(al):
                return r_b * ((al + a2) * math.cos(al) - math.sin(al)), r_b * (math.cos(al) + (al + a2) * math.sin(al))

            def integrand(al, kind):
                hx, X = profile(al)
                dX = r_b * (al + a2) * math.cos(al)
                if kind == "b":
                    return (math.cos(a1) * (Xc - X) - math.sin(a1) * hc) ** 2 / (E_STEEL * 2 / 3 * hx**3) * dX
                if kind == "s":
                    return 1.2 * math.cos(a1) ** 2 / (G * 2 * hx) * dX
                return math.sin(a1) ** 2 / (E_STEEL * 2 * hx) * dX

            lo = -a2 if r_f < r_b else math.tan(math.acos(r_b / r_f)) - a2
            for kind in ("b", "s", "a"):
                val = quad(integrand, lo, a1, args=(kind,), epsabs=0, epsrel=1e-13, limit=200)[0]
                if r_f < r_b:   # straight piece between root and base circle, integrated in X
                    hr = r_b * math.sin(a2)
                    X0, X1 = math.sqrt(r_f**2 - hr**2), r_b * math.cos(a2)
                    f = {"b": lambda X: (math.cos(a1) * (Xc - X) - math.sin(a1) * hc) ** 2 / (E_STEEL * 2 / 3 * hr**3),
                         "s": lambda X: 1.2 * math.cos(a1) ** 2 / (G * 2 * hr),
                         "a": lambda X: math.sin(a1) ** 2 / (E_STEEL * 2 * hr)}[kind]
                    val += quad(f, X0, X1, epsabs=0, epsrel=1e-13)[0]
                assert t[kind][0] == pytest.approx(val, rel=1e-9), (gear["z"], tan_c, kind)


def test_base_circle_above_root_circle_is_handled():
    """z = 60/80 at 20 deg: base circle below the root circle (r_b < r_f); the beam is built in at the root."""
    g = GearPairGeometry(module_m=2e-3, teeth_pinion=60, teeth_gear=80, face_width_m=10e-3)
    m = g._mesh()
    assert m["g1"]["r_b"] < m["g1"]["r_f"] and m["g2"]["r_b"] < m["g2"]["r_f"]
    c = mesh_stiffness_curve(g, 128)
    assert np.all(np.isfinite(c.stiffness_N_per_m)) and np.all(c.stiffness_N_per_m > 0)
    # per unit width it is in the usual 10-30 N/(mm um) band
    assert 10e6 < c.mean_N_per_m / 10.0 < 30e6


# ----------------------------------------------------------------------------- validation


@pytest.mark.parametrize("field_name,value", [
    ("module_m", -1.0), ("module_m", 0.0), ("teeth_pinion", 3), ("teeth_gear", 12.5),
    ("face_width_m", 0.0), ("pressure_angle_deg", 60.0), ("helix_angle_deg", 50.0),
    ("poisson_ratio", 0.6), ("youngs_modulus_Pa", -2e11), ("addendum_coeff", 3.0),
    ("profile_shift_pinion", 2.0), ("bore_radius_pinion_m", 1.0), ("bore_radius_gear_m", -0.01),
    ("module_m", float("nan")), ("face_width_m", "16 mm"),
])
def test_bad_input_names_the_field(field_name, value):
    with pytest.raises(ValueError) as err:
        tian_pair(**{field_name: value})
    msg = str(err.value)
    assert field_name in msg and "expected" in msg and repr(value) in msg


def test_interference_is_refused():
    with pytest.raises(ValueError, match="interference"):
        GearPairGeometry(module_m=2e-3, teeth_pinion=8, teeth_gear=120, face_width_m=10e-3)


def test_geometry_is_frozen():
    g = tian_pair()
    with pytest.raises(dataclasses.FrozenInstanceError):
        g.module_m = 1.0  # type: ignore[misc]


def test_curve_arrays_follow_the_requested_resolution():
    # (speed is not asserted here: timings belong to bench/, not to unit tests)
    g = GearPairGeometry(module_m=2.5e-3, teeth_pinion=17, teeth_gear=48, face_width_m=20e-3,
                         helix_angle_deg=17.08)
    c = mesh_stiffness_curve(g, n_phase=256, n_slices=20)
    assert isinstance(c, MeshStiffnessCurve) and c.n_slices == 20
    assert c.stiffness_N_per_m.shape == c.mesh_phase_rad.shape == c.pairs_in_contact.shape == (256,)


def test_profile_shift_sets_the_operating_centre_distance():
    """inv(alpha_w) = inv(alpha) + 2 tan(alpha) (x1 + x2)/(z1 + z2), a_w = a cos(alpha)/cos(alpha_w)."""
    from scipy.optimize import brentq
    g = tian_pair(profile_shift_pinion=0.4, profile_shift_gear=0.2)
    a = math.radians(20.0)
    target = math.tan(a) - a + 2 * math.tan(a) * 0.6 / 67
    a_w = brentq(lambda t: math.tan(t) - t - target, 0.1, 0.8, xtol=1e-15)
    m = g._mesh()
    assert m["alpha_w"] == pytest.approx(a_w, rel=1e-12)
    assert m["centre"] == pytest.approx(3.2e-3 * 67 / 2 * math.cos(a) / math.cos(a_w), rel=1e-12)
    # positive shift on both: shorter path of contact than the unshifted pair, still > 1
    c0 = mesh_stiffness_curve(tian_pair(), 64)
    c1 = mesh_stiffness_curve(g, 64)
    assert 1.0 < c1.contact_ratio_transverse < c0.contact_ratio_transverse
