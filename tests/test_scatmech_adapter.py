"""Pin SCATMECH's conventions (frames, signs, roughness mapping) through simcore.reference.scatmech."""

import numpy as np
import pytest

from needs import require_module  # noqa: E402

require_module("pySCATMECH")
require_module("SCATPY")

from pySCATMECH.mueller import JonesMueller  # noqa: E402

from simcore.reference import scatmech as sc  # noqa: E402

SILVER = 0.5 + 2.1j  # silver at 400 nm, the paper's SCATMECH case
WL = 400.0


# ----------------------------------------------------------------------------- helpers
def omega(theta_deg, phi_deg):
    t, p = np.radians(theta_deg), np.radians(phi_deg)
    return np.stack(np.broadcast_arrays(np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)), -1)


def d_incident(theta_deg):
    t = np.radians(theta_deg)
    return np.array([np.sin(t), 0.0, -np.cos(t)])


def fresnel_np(cos_i, n):
    """Amplitude coefficients, exp(-iwt) convention (Im n >= 0, branch Im cos_t >= 0)."""
    cos_i = np.asarray(cos_i, complex)
    cos_t = np.sqrt(1 - (1 - cos_i**2) / n**2)
    cos_t = np.where(cos_t.imag < 0, -cos_t, cos_t)
    rs = (cos_i - n * cos_t) / (cos_i + n * cos_t)
    rp = (n * cos_i - cos_t) / (n * cos_i + cos_t)
    return rs, rp


def beckmann_microfacet_m00(n, alpha, theta_i, theta_o, phi_o):
    """Closed form F(iota) D(h) / (4 cos ti cos to), D(h) = exp(-tan^2/a^2)/(pi a^2 cos^4)."""
    wi = -d_incident(theta_i)
    wo = omega(theta_o, phi_o)
    h = wi + wo
    h = h / np.linalg.norm(h, axis=-1, keepdims=True)
    cos_h = h[..., 2]
    tan2 = (1 - cos_h**2) / cos_h**2
    D = np.exp(-tan2 / alpha**2) / (np.pi * alpha**2 * cos_h**4)
    rs, rp = fresnel_np(np.sum(wo * h, -1), n)
    F = 0.5 * (abs(rs) ** 2 + abs(rp) ** 2)
    return F * D / (4 * np.cos(np.radians(theta_i)) * np.cos(np.radians(theta_o)))


def lobe_grid(n_theta=30, n_phi=48):
    to = np.linspace(1.0, 88.0, n_theta)[:, None]
    po = np.linspace(-180.0, 180.0, n_phi, endpoint=False)[None, :] + 3.75
    return np.broadcast_arrays(to, po)


def mueller_rotation(e_from, e_to, k):
    """Mueller matrix re-expressing a Stokes vector from basis e_from to e_to (both ⊥ k)."""
    cos_a = np.sum(e_from * e_to, -1)
    sin_a = np.sum(np.cross(e_from, e_to) * k, -1)  # angle from e_from to e_to about k
    c2, s2 = np.cos(2 * np.arctan2(sin_a, cos_a)), np.sin(2 * np.arctan2(sin_a, cos_a))
    R = np.zeros(np.shape(cos_a) + (4, 4))
    R[..., 0, 0] = R[..., 3, 3] = 1
    R[..., 1, 1] = R[..., 2, 2] = c2
    R[..., 1, 2] = s2
    R[..., 2, 1] = -s2
    return R


GEOMS = [(40, 30, 20), (40, 50, -35), (10, 60, 120), (70, 20, 200), (25, 5, 90), (60, 75, -150)]


# ----------------------------------------------------------------------------- (a) bases
@pytest.mark.parametrize("frame", ["psps", "xyxy"])
@pytest.mark.parametrize("role", ["incident", "scattered"])
def test_basis_unit_perpendicular_right_handed(frame, role):
    th = np.array([0.0, 1e-9, 10, 40, 60, 89.9])[:, None]
    ph = np.array([0.0, 45, 90, 180, 200, -30])[None, :]
    ex, ey, k = sc.scatmech_frame(th, ph, frame, role)
    assert ex.shape == (6, 6, 3)
    np.testing.assert_allclose(np.linalg.norm(ex, axis=-1), 1, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(ey, axis=-1), 1, atol=1e-12)
    # within SCATMECH's on-axis threshold (|k_x|, |k_y| <= 1e-10 -> s = y exactly)
    np.testing.assert_allclose(np.sum(ex * k, -1), 0, atol=1e-9)
    np.testing.assert_allclose(np.cross(k, ex), ey, atol=1e-9)  # e_y = k x e_x
    np.testing.assert_allclose(sc.scatmech_basis(th, ph, frame, role), ex)


def test_bases_in_plane_of_incidence():
    th = np.array([5.0, 30, 60, 85])
    # incident beam (source at azimuth 180): both frames use s = +y
    for frame in ("psps", "xyxy"):
        np.testing.assert_allclose(sc.scatmech_basis(th, 180.0, frame, "incident"), [[0, 1, 0]] * 4, atol=1e-12)
        np.testing.assert_allclose(sc.scatmech_frame(th, 180.0, frame, "incident")[2], np.stack([d_incident(t) for t in th]), atol=1e-12)
    # exit directions: psps s = unit(z x k) flips across the normal, xyxy stays -y
    fwd_ps, fwd_xy = sc.scatmech_basis(th, 0.0, "psps"), sc.scatmech_basis(th, 0.0, "xyxy")
    bwd_ps, bwd_xy = sc.scatmech_basis(th, 180.0, "psps"), sc.scatmech_basis(th, 180.0, "xyxy")
    np.testing.assert_allclose(fwd_ps, [[0, 1, 0]] * 4, atol=1e-12)
    np.testing.assert_allclose(fwd_xy, -fwd_ps, atol=1e-12)  # xyxy = -psps for phi_o = 0
    np.testing.assert_allclose(bwd_xy, bwd_ps, atol=1e-12)  # xyxy = +psps for phi_o = 180
    np.testing.assert_allclose(fwd_xy, [[0, -1, 0]] * 4, atol=1e-12)
    np.testing.assert_allclose(bwd_xy, [[0, -1, 0]] * 4, atol=1e-12)
    # xyxy is continuous through the normal, psps is not
    np.testing.assert_allclose(sc.scatmech_basis(0.0, [0, 77, 180], "xyxy"), [[0, -1, 0]] * 3, atol=1e-12)


def test_xyxy_closed_form():
    to, po = lobe_grid(7, 9)
    t, p = np.radians(to), np.radians(po)
    c, s = np.cos(p), np.sin(p)
    e1 = np.stack([s * c * (1 - np.cos(t)), -(c**2 + np.cos(t) * s**2), np.sin(t) * s], -1)
    e2 = np.stack([s**2 + np.cos(t) * c**2, -s * c * (1 - np.cos(t)), -np.sin(t) * c], -1)
    ex, ey, _ = sc.scatmech_frame(to, po, "xyxy")
    np.testing.assert_allclose(ex, e1, atol=1e-12)
    np.testing.assert_allclose(ey, e2, atol=1e-12)


@pytest.mark.parametrize("ti,to,po", GEOMS)
def test_bases_reproduce_scatmech_frame_conversions(ti, to, po):
    """SCATMECH's own psps -> xyxy / psps -> plane conversions equal our basis vectors' projections."""
    J = {f: sc.facet_jones_brdf(SILVER, 0.3, ti, to, po, WL, frame=f) for f in ("psps", "xyxy")}
    M = {f: sc.facet_mueller_brdf(SILVER, 0.3, ti, to, po, WL, frame=f) for f in ("psps", "xyxy", "plane")}
    fi = {f: sc.scatmech_frame(ti, 180.0, f, "incident") for f in ("psps", "xyxy")}
    fo = {f: sc.scatmech_frame(to, po, f, "scattered") for f in ("psps", "xyxy")}
    Ri = np.array([[a @ b for b in fi["psps"][:2]] for a in fi["xyxy"][:2]])
    Ro = np.array([[a @ b for b in fo["psps"][:2]] for a in fo["xyxy"][:2]])
    np.testing.assert_allclose(J["xyxy"], Ro @ J["psps"] @ Ri.T, atol=1e-12 * abs(J["psps"]).max())
    Mo = mueller_rotation(fo["psps"][0], fo["xyxy"][0], fo["psps"][2])
    Mi = mueller_rotation(fi["xyxy"][0], fi["psps"][0], fi["psps"][2])
    np.testing.assert_allclose(M["xyxy"], Mo @ M["psps"] @ Mi, atol=1e-12 * M["psps"][0, 0])
    # "plane": e_x = unit(k_i x k_s) for both beams
    ki, ko = fi["psps"][2], fo["psps"][2]
    perp = np.cross(ki, ko) / np.linalg.norm(np.cross(ki, ko))
    Mo = mueller_rotation(fo["psps"][0], perp, ko)
    Mi = mueller_rotation(perp, fi["psps"][0], ki)
    np.testing.assert_allclose(M["plane"], Mo @ M["psps"] @ Mi, atol=1e-10 * M["psps"][0, 0])


@pytest.mark.parametrize("ti,to,po", GEOMS)
def test_psps_jones_from_first_principles(ti, to, po):
    """SCATMECH's psps Jones BRDF = sqrt(D/(4 cos ti cos to)) x vector Fresnel reflection off the
    facet h, projected on s = unit(z x k), p = k x s: pins the basis, p handedness, r_p sign and
    the exp(-iwt), n + ik (k > 0) convention."""
    alpha = 0.3
    ki, ko = d_incident(ti), omega(to, po)
    h = (ko - ki) / np.linalg.norm(ko - ki)
    rs, rp = fresnel_np(-ki @ h, SILVER)
    sl = np.cross(ki, h)
    sl /= np.linalg.norm(sl)
    pl_in, pl_out = np.cross(ki, sl), np.cross(ko, sl)
    si, pi_, _ = sc.scatmech_frame(ti, 180.0, "psps", "incident")
    so, po_, _ = sc.scatmech_frame(to, po, "psps", "scattered")
    J = np.zeros((2, 2), complex)
    for b, e_in in enumerate((si, pi_)):
        e_out = rs * (e_in @ sl) * sl + rp * (e_in @ pl_in) * pl_out
        J[:, b] = e_out @ so, e_out @ po_
    scale = np.sqrt(beckmann_microfacet_m00(SILVER, alpha, ti, to, po) / (0.5 * (abs(rs) ** 2 + abs(rp) ** 2)))
    Jsc = sc.facet_jones_brdf(SILVER, alpha, ti, to, po, WL, shadowed=False, frame="psps")
    np.testing.assert_allclose(Jsc, scale * J, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(np.asarray(JonesMueller(Jsc)), sc.facet_mueller_brdf(SILVER, alpha, ti, to, po, WL, shadowed=False, frame="psps"), atol=1e-12)


# ----------------------------------------------------------------------------- Fresnel signs
def test_fresnel_sign_and_time_conventions():
    rs, rp = sc.fresnel_coefficients(1.5, [0.0, 60.0])
    np.testing.assert_allclose(rs, [-0.2, -0.420204103], atol=1e-8)
    np.testing.assert_allclose(rp, [0.2, -0.042449235], atol=1e-8)  # r_p = -r_s at 0; past Brewster < 0
    rs, rp = sc.fresnel_coefficients(SILVER, 0.0)
    np.testing.assert_allclose(rs, (1 - SILVER) / (1 + SILVER), atol=1e-12)  # n + ik, k > 0
    th = np.array([0.0, 20, 40, 56.31, 70, 85])
    for n in (1.5, SILVER, 0.1377 + 3.7917j):
        rs, rp = sc.fresnel_coefficients(n, th)
        rs_np, rp_np = fresnel_np(np.cos(np.radians(th)), n)
        np.testing.assert_allclose(rs, rs_np, atol=1e-9)
        np.testing.assert_allclose(rp, rp_np, atol=1e-9)
        M = sc.fresnel_mueller_reflection(n, th)
        A, B = abs(rs) ** 2 + abs(rp) ** 2, abs(rs) ** 2 - abs(rp) ** 2
        C, S = 2 * np.real(np.conj(rs) * rp), 2 * np.imag(np.conj(rs) * rp)
        Z = np.zeros_like(A)
        ref = 0.5 * np.moveaxis(np.array([[A, B, Z, Z], [B, A, Z, Z], [Z, Z, C, -S], [Z, Z, S, C]]), -1, 0)
        np.testing.assert_allclose(M, ref, atol=1e-9)
    # total internal reflection (relative media: glass -> air)
    rs, rp = sc.fresnel_coefficients(1.0, 60.0, n_incident=1.5)
    np.testing.assert_allclose([abs(rs), abs(rp)], [1, 1], atol=1e-12)


def test_facet_specular_polarimetry_equals_flat_fresnel():
    for n in (1.5, SILVER):
        for ti in (20.0, 60.0):
            M = sc.facet_mueller_brdf(n, 0.2, ti, ti, 0.0, WL, shadowed=False)
            F = sc.fresnel_mueller_reflection(n, ti)
            np.testing.assert_allclose(M / M[0, 0], F / F[0, 0], atol=1e-12)


# ----------------------------------------------------------------------------- (b) alpha mapping
@pytest.mark.parametrize("alpha", [0.1, 0.3, 0.5])
@pytest.mark.parametrize("theta_i", [20.0, 60.0])
@pytest.mark.parametrize("n", [SILVER, 1.5])
def test_gaussian_slope_s_equals_beckmann_alpha(alpha, theta_i, n):
    to, po = lobe_grid()
    ref = beckmann_microfacet_m00(n, alpha, theta_i, to, po)
    m00 = sc.facet_mueller_brdf(n, alpha, theta_i, to, po, WL, shadowed=False)[..., 0, 0]
    lobe = ref >= 0.01 * ref.max()
    assert lobe.sum() > 20
    rel = np.abs(m00[lobe] / ref[lobe] - 1)
    assert rel.max() < 0.01  # observed ~1e-13: no extra factor
    # the test discriminates: the per-axis value s = alpha/sqrt2 would be far off on the lobe
    wrong = beckmann_microfacet_m00(n, alpha / np.sqrt(2), theta_i, to, po)
    assert np.abs(wrong[lobe] / m00[lobe] - 1).max() > 0.3


def smith_scatmech(theta_deg, alpha):
    """SCATMECH's Smith_Shadow_Function S(t) with w = alpha/sqrt2, written in alpha."""
    from math import erfc

    t = np.radians(theta_deg)
    if t == 0:
        return 1.0
    a = 1 / np.tan(t) / alpha
    lam = (np.exp(-a * a) / (a * np.sqrt(np.pi)) - erfc(a)) / 2  # Beckmann Smith Lambda
    return (1 - 0.5 * erfc(a)) / (1 + lam)


@pytest.mark.parametrize("alpha", [0.1, 0.3, 0.5])
def test_smith_shadow_w_is_per_axis_slope(alpha):
    assert sc.scatmech_roughness_parameters(alpha) == pytest.approx({"sdf.s": alpha, "shadow.w": alpha / np.sqrt(2)})
    for ti, to, po in [(40, 40, 0), (40, 70, 30), (60, 85, 0), (80, 80, 0), (10, 50, 170)]:
        shadowed = sc.facet_mueller_brdf(SILVER, alpha, ti, to, po, WL, shadowed=True, shadow="smith")
        bare = sc.facet_mueller_brdf(SILVER, alpha, ti, to, po, WL, shadowed=False)
        expected = smith_scatmech(ti, alpha) * smith_scatmech(to, alpha)
        np.testing.assert_allclose(shadowed, expected * bare, rtol=1e-9, atol=1e-15)
    # against the microfacet G1 = 1/(1 + Lambda) (simcore.reference.microfacet) SCATMECH's S carries
    # the extra numerator 1 - erfc(a)/2, a = cot(t)/alpha (0.797 at 80 deg for alpha = 0.3)
    from math import erfc

    from simcore.reference.microfacet import exit_directions, smith_lambda_beckmann

    for t in (40.0, 70.0, 85.0):
        g1 = 1.0 / (1.0 + smith_lambda_beckmann(exit_directions(t, 0.0), alpha))
        extra = 1.0 - 0.5 * erfc(1.0 / np.tan(np.radians(t)) / alpha)
        assert smith_scatmech(t, alpha) == pytest.approx(extra * g1, rel=1e-12)
        shadowed = sc.facet_mueller_brdf(SILVER, alpha, t, t, 0.0, WL, shadowed=True, shadow="smith")[0, 0]
        bare = sc.facet_mueller_brdf(SILVER, alpha, t, t, 0.0, WL, shadowed=False)[0, 0]
        assert shadowed / bare == pytest.approx((extra * g1) ** 2, rel=1e-9)


# ----------------------------------------------------------------------------- (c) silver case
def test_silver_400nm_alpha03_theta40():
    to, po = lobe_grid()
    M = sc.facet_mueller_brdf(SILVER, 0.3, 40.0, to, po, WL, shadowed=True, frame="xyxy")
    m00 = M[..., 0, 0]
    assert np.all(np.isfinite(M))
    lobe = m00 >= 0.01 * m00.max()
    assert np.all(m00[lobe] > 0)
    # single scattering: no circular diattenuation or circular polarisance
    assert np.abs(M[..., 0, 3]).max() < 1e-12 * m00.max()
    assert np.abs(M[..., 3, 0]).max() < 1e-12 * m00.max()
    # physical Mueller matrices (non-depolarising): degree of polarisation of the output <= 1
    S = M[..., :, 0]
    assert np.all(np.sqrt(np.sum(S[..., 1:] ** 2, -1)) <= S[..., 0] * (1 + 1e-9) + 1e-15)
    # mirror symmetry about the plane of incidence in xyxy: m00, m10 even, m20 odd in phi_o
    Mm = sc.facet_mueller_brdf(SILVER, 0.3, 40.0, to, -po, WL, shadowed=True, frame="xyxy")
    np.testing.assert_allclose(Mm[..., 0, 0], m00, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(Mm[..., 1, 0], M[..., 1, 0], rtol=1e-9, atol=1e-14)
    np.testing.assert_allclose(Mm[..., 2, 0], -M[..., 2, 0], rtol=1e-9, atol=1e-14)
    # the specular direction against the closed form: unshadowed = F(40) D(0) / (4 cos^2 40), D(0) =
    # 1/(pi alpha^2); m10/m00 = (|r_s|^2 - |r_p|^2)/(|r_s|^2 + |r_p|^2) (1.056029 and 0.097092)
    spec = sc.facet_mueller_brdf(SILVER, 0.3, 40.0, 40.0, 0.0, WL, shadowed=False)
    rs, rp = fresnel_np(np.cos(np.radians(40.0)), SILVER)
    f_unpol = 0.5 * (abs(rs) ** 2 + abs(rp) ** 2)
    assert spec[0, 0] == pytest.approx(f_unpol / (np.pi * 0.3**2) / (4 * np.cos(np.radians(40.0)) ** 2), rel=1e-9)
    s_pol = (abs(rs) ** 2 - abs(rp) ** 2) / (abs(rs) ** 2 + abs(rp) ** 2)
    assert spec[1, 0] / spec[0, 0] == pytest.approx(s_pol, rel=1e-9) and s_pol > 0  # partially s-polarised
    spec_sh = sc.facet_mueller_brdf(SILVER, 0.3, 40.0, 40.0, 0.0, WL, shadowed=True)
    assert spec_sh[0, 0] == pytest.approx(spec[0, 0] * smith_scatmech(40.0, 0.3) ** 2, rel=1e-9)


def test_below_horizon_and_bad_input():
    assert np.all(sc.facet_mueller_brdf(SILVER, 0.3, 40.0, 90.0, 0.0, WL) == 0)
    with pytest.raises(ValueError):
        sc.facet_mueller_brdf(SILVER, 0.0, 40.0, 40.0, 0.0, WL)
    with pytest.raises(ValueError):
        sc.facet_mueller_brdf(0.5 - 2.1j, 0.3, 40.0, 40.0, 0.0, WL)
    with pytest.raises(ValueError):
        sc.facet_mueller_brdf(SILVER, 0.3, 40.0, 40.0, 0.0, WL, frame="xy")
    with pytest.raises(ValueError):
        sc.scatmech_basis(10.0, 0.0, "plane")
