"""Pin the Stokes/Mueller sign conventions of simcore's optics against NIST SCATMECH (pySCATMECH).

Our own Mueller calculus for one facet reflection -- incident xyxy frame -> facet s/p frame
(:func:`frame_rotation` + :func:`rotation_mueller`) -> Fresnel Mueller matrix
(:func:`mueller_reflect` + :func:`fresnel_mueller_matrix`) -> exit xyxy frame, times
``D(h) / (4 cos t_i cos t_o)`` -- must equal SCATMECH's ``Facet_BRDF_Model`` Mueller BRDF in all 16
elements at in-plane, out-of-plane and grazing geometries, for conductors and dielectrics (incl.
Brewster).  Each classic slip (s3 handedness, the rotation sense / s2 sign, the exit frame, the p axis
after reflection, the r_p sign) is applied with ``monkeypatch`` and must make the comparison fail.
The tracer itself is pinned by a near-flat facet (specular Mueller matrix = SCATMECH's Fresnel
matrix) and by an out-of-plane Mueller run with s-polarised input (signs of s1, s2, s3).
"""

import numpy as np
import pytest

from needs import require_module  # noqa: E402

require_module("pySCATMECH")
require_module("SCATPY")

from pySCATMECH.mueller import JonesMueller, JonesStokes  # noqa: E402

from simcore import frames  # noqa: E402
from simcore.optics import fresnel as fr  # noqa: E402
from simcore.optics import mueller as mu  # noqa: E402
from simcore.reference import microfacet as mf  # noqa: E402
from simcore.reference import scatmech as sc  # noqa: E402

WL = 400.0
SILVER = 0.5 + 2.1j  # the paper's case (400 nm)
GOLD_670 = 0.111117685 + 3.999543366j  # McPeak at 670 nm
ALUMINIUM_450 = 0.489220122 + 4.778319404j  # McPeak at 450 nm
MATERIALS = [SILVER, GOLD_670, ALUMINIUM_450, 1.5, 2.4, 1.3]
BREWSTER_15 = float(np.degrees(np.arctan(1.5)))  # 56.31 deg

# (theta_i, theta_o, phi_o) in degrees: in-plane forward/backward, out of plane (45, 135, -100),
# grazing exit (80, 85) and grazing incidence (80), near-normal, Brewster specular for n = 1.5
GEOMETRIES = [
    (40.0, 40.0, 0.0), (40.0, 20.0, 0.0), (40.0, 60.0, 180.0), (40.0, 50.0, 45.0), (40.0, 30.0, 135.0),
    (40.0, 55.0, -100.0), (60.0, 80.0, 0.0), (40.0, 80.0, 45.0), (20.0, 85.0, -30.0), (80.0, 70.0, 20.0),
    (80.0, 80.0, -60.0), (10.0, 25.0, -60.0), (BREWSTER_15, BREWSTER_15, 0.0), (BREWSTER_15, 50.0, 30.0),
]
ALPHA = 0.3
TOL = 1e-9  # relative to m00


# ----------------------------------------------------------------------------- our calculus
def beckmann_d(cos_h, alpha):
    c2 = cos_h * cos_h
    return np.exp(-(1 - c2) / c2 / alpha**2) / (np.pi * alpha**2 * c2 * c2)


def assembled_facet_mueller(n, alpha, ti, to, po, frame="xyxy"):
    """Facet-reflection Mueller BRDF from simcore's primitives, looked up at call time (monkeypatchable)."""
    d_in = frames.incident_direction(ti)
    w_out = frames.direction_from_angles(to, po)
    axis = frames.xy_axis if frame == "xyxy" else frames.ps_axis
    e_in, e_out = axis(d_in), axis(w_out)
    wi = -d_in
    h = (wi + w_out) / np.linalg.norm(wi + w_out)
    cos_d = float(wi @ h)
    s_axis = mu.plane_of_incidence_axis(d_in, h, e_in)
    r_in = mu.rotation_mueller(*mu.frame_rotation(e_in, s_axis, d_in))
    r_out = mu.rotation_mueller(*mu.frame_rotation(s_axis, e_out, w_out))
    m_f = mu.fresnel_mueller_matrix(mu.mueller_reflect(cos_d, n))
    scale = beckmann_d(h[2], alpha) / (4 * np.cos(np.radians(ti)) * np.cos(np.radians(to)))
    return r_out @ m_f @ r_in * scale


def max_rel_deviation(n, geometries=GEOMETRIES, frame="xyxy"):
    worst = 0.0
    for ti, to, po in geometries:
        ref = sc.facet_mueller_brdf(n, ALPHA, ti, to, po, WL, shadowed=False, frame=frame)
        ours = assembled_facet_mueller(n, ALPHA, ti, to, po, frame)
        worst = max(worst, float(np.abs(ours - ref).max() / ref[0, 0]))
    return worst


# ----------------------------------------------------------------------------- pins
@pytest.mark.parametrize("n", MATERIALS, ids=lambda n: f"n={n}")
@pytest.mark.parametrize("frame", ["xyxy", "psps"])
def test_facet_mueller_all_16_elements_match_scatmech(n, frame):
    for ti, to, po in GEOMETRIES:
        ref = sc.facet_mueller_brdf(n, ALPHA, ti, to, po, WL, shadowed=False, frame=frame)
        ours = assembled_facet_mueller(n, ALPHA, ti, to, po, frame)
        assert ref[0, 0] > 0
        np.testing.assert_allclose(ours, ref, rtol=0, atol=TOL * ref[0, 0], err_msg=f"{n} at {(ti, to, po)} in {frame}")


def test_geometries_exercise_every_element():
    """The geometry set is not degenerate: every element (except m03, m30) is non-zero somewhere."""
    big = np.zeros((4, 4))
    for n in (SILVER, 1.5):
        for ti, to, po in GEOMETRIES:
            ref = sc.facet_mueller_brdf(n, ALPHA, ti, to, po, WL, shadowed=False)
            big = np.maximum(big, np.abs(ref / ref[0, 0]))
    mask = np.ones((4, 4), bool)
    mask[0, 3] = mask[3, 0] = False  # no circular diattenuation / polarisance in single reflection
    assert np.all(big[mask] > 1e-3), big
    assert np.all(big[~mask] < 1e-12)


@pytest.mark.parametrize("n", MATERIALS, ids=lambda n: f"n={n}")
def test_flat_fresnel_mueller_matches_scatmech_psps(n):
    theta = np.array([0.0, 10.0, 30.0, 40.0, BREWSTER_15, 60.0, 75.0, 85.0, 89.0])
    ref = sc.fresnel_mueller_reflection(n, theta, frame="psps")
    ours = mu.fresnel_mueller_matrix(mu.mueller_reflect(np.cos(np.radians(theta)), np.asarray(n, complex)))
    np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-10)
    # and it is JonesMueller(diag(r_s, r_p)) with simcore's Born & Wolf amplitudes
    r_s, r_p, *_ = fr.fresnel_amplitudes(np.cos(np.radians(theta)), np.asarray(n, complex))
    for k in range(len(theta)):
        np.testing.assert_allclose(ours[k], np.asarray(JonesMueller(np.diag([r_s[k], r_p[k]]))), atol=1e-12)


@pytest.mark.parametrize("n_below,n_above", [(1.0, 1.5), (2.4, 1.5), (GOLD_670, 1.5)],
                         ids=["glass-air (TIR)", "coat 1.5 over 2.4", "gold under a 1.5 coat"])
def test_relative_media_fresnel_mueller_matches_scatmech(n_below, n_above):
    """Interfaces inside a stack (eta = n_below / n_above), incl. total internal reflection, whose
    retardance gives the circular polarisation of multiple scattering: the sign of S is pinned here."""
    theta = np.array([0.0, 20.0, 40.0, 41.5, 42.5, 60.0, 80.0])
    ref = sc.fresnel_mueller_reflection(n_below, theta, frame="psps", n_incident=n_above)
    eta = np.full(theta.shape, complex(n_below) / n_above)
    ours = mu.fresnel_mueller_matrix(mu.mueller_reflect(np.cos(np.radians(theta)), eta))
    np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-8)  # SCATMECH's "12i" stack adds ~1e-9
    if n_below == 1.0:
        assert np.all(np.abs(ref[theta > 42.0, 2, 3]) > 0.05)  # TIR: retardance, circular from linear


def test_silver_40deg_against_the_closed_form():
    """Silver at 40 deg against the textbook amplitudes (Born & Wolf, exp(-i w t), Im cos_t >= 0):
    m00 = A/2, m01 = B/2, m22 = C/2, m23 = -S/2 = +Im(r_s r_p*), m32 = -m23 with A = |r_s|^2 + |r_p|^2,
    B = |r_s|^2 - |r_p|^2, C = 2 Re(r_s* r_p), S = 2 Im(r_s* r_p) (docs/scatmech_conventions.md:
    0.70087, 0.06805, -0.62426, +0.31126)."""
    c = np.cos(np.radians(40.0))
    cos_t = np.sqrt(1 - (1 - c * c) / SILVER**2)
    cos_t = -cos_t if cos_t.imag < 0 else cos_t
    r_s, r_p = (c - SILVER * cos_t) / (c + SILVER * cos_t), (SILVER * c - cos_t) / (SILVER * c + cos_t)
    a, b = abs(r_s) ** 2 + abs(r_p) ** 2, abs(r_s) ** 2 - abs(r_p) ** 2
    cc, ss = 2 * np.real(np.conj(r_s) * r_p), 2 * np.imag(np.conj(r_s) * r_p)
    m = mu.fresnel_mueller_matrix(mu.mueller_reflect(c, SILVER))
    np.testing.assert_allclose([m[0, 0], m[0, 1], m[2, 2], m[2, 3], m[3, 2]], [a / 2, b / 2, cc / 2, -ss / 2, ss / 2],
                               rtol=0, atol=1e-12)
    assert m[2, 3] > 0 > m[2, 2]  # the sign of S


def test_stokes_handedness_and_s2_sign():
    """s3 > 0 for the Jones vector (1, i) (field turns from e_x to e_y, SCATMECH's 'LCP');
    s2 > 0 for linear light along (e_x + e_y)/sqrt2; rotating the frame by +45 deg about k turns
    (1, 0, 1, 0) into (1, 1, 0, 0)."""
    np.testing.assert_allclose(np.asarray(JonesStokes([1, 1j])), [2, 0, 0, 2])
    np.testing.assert_allclose(np.asarray(JonesStokes([1, 1])), [2, 0, 2, 0])
    assert mu.STOKES_S3_SIGN * 2 * np.imag(1 * np.conj(1j)) == pytest.approx(2.0)  # s3 = 2 Im(E_x* E_y)
    k = np.array([0.0, 0.0, 1.0])
    ex = np.array([1.0, 0.0, 0.0])
    ex45 = np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    c2, s2 = mu.frame_rotation(ex, ex45, k)
    state = np.array([1.0, 0.0, 1.0, 0.0])[:, None]
    np.testing.assert_allclose(mu.rotate_stokes(state, c2, s2)[:, 0], [1, 1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(mu.rotation_mueller(c2, s2) @ state[:, 0], [1, 1, 0, 0], atol=1e-12)


def test_sensor_frame_is_scatmech_xyxy_and_incident_frame_is_plus_y():
    th = np.array([1.0, 20.0, 45.0, 70.0, 89.0])[:, None]
    ph = np.array([-170.0, -100.0, -30.0, 0.0, 45.0, 135.0])[None, :]
    w = frames.direction_from_angles(*np.broadcast_arrays(th, ph))
    np.testing.assert_allclose(frames.xy_axis(w), sc.scatmech_basis(*np.broadcast_arrays(th, ph), "xyxy"), atol=1e-12)
    np.testing.assert_allclose(frames.ps_axis(w), sc.scatmech_basis(*np.broadcast_arrays(th, ph), "psps"), atol=1e-12)
    for ti in (10.0, 40.0, 80.0):
        # the sign of e_x is irrelevant for Stokes vectors and Mueller matrices: +-y
        np.testing.assert_allclose(np.abs(frames.xy_axis(frames.incident_direction(ti))), [0, 1, 0], atol=1e-12)
        np.testing.assert_allclose(sc.scatmech_basis(ti, 180.0, "xyxy", "incident"), [0, 1, 0], atol=1e-12)


def test_microfacet_module_matches_scatmech():
    """The analytic model's Mueller BRDF / G2 = SCATMECH's unshadowed facet model (all 16 elements)."""
    for n in (SILVER, 1.5):
        for ti, to, po in GEOMETRIES:
            m = mf.single_scatter_mueller_brdf(ti, to, po, n, ALPHA, frame="xy", g2="separable")
            wi = -frames.incident_direction(ti)
            wo = frames.direction_from_angles(to, po)
            g2 = mf.g2_separable(wi, wo, ALPHA)
            ref = sc.facet_mueller_brdf(n, ALPHA, ti, to, po, WL, shadowed=False, frame="xyxy")
            np.testing.assert_allclose(m / g2, ref, rtol=0, atol=1e-9 * ref[0, 0], err_msg=f"{n} {(ti, to, po)}")


# ----------------------------------------------------------------------------- mutations must fail
def _flip_s3(monkeypatch):
    monkeypatch.setattr(mu, "STOKES_S3_SIGN", -mu.STOKES_S3_SIGN)


def _flip_rotation_sense(monkeypatch):  # rotation by -phi instead of +phi (s2 sign slip)
    orig = mu.frame_rotation
    monkeypatch.setattr(mu, "frame_rotation", lambda a, b, k: (lambda c, s: (c, -s))(*orig(a, b, k)))


def _p_axis_after_reflection(monkeypatch):  # exit Stokes relative to e_y (p) instead of e_x
    orig = frames.xy_axis
    monkeypatch.setattr(frames, "xy_axis", lambda w: np.where(np.asarray(w)[..., 2:3] > 0, np.cross(w, orig(w)), orig(w)))


def _psps_exit_frame(monkeypatch):  # exit frame = psps while claiming xyxy (differs out of plane only)
    orig = frames.xy_axis
    monkeypatch.setattr(frames, "xy_axis", lambda w: np.where(np.asarray(w)[..., 2:3] > 0, frames.ps_axis(w), orig(w)))


def _naive_exit_frame(monkeypatch):  # e_x = normalise(y x w): the tempting but wrong "xy" axis
    orig = frames.xy_axis

    def naive(w):
        w = np.asarray(w, float)
        a = np.cross(np.array([0.0, 1.0, 0.0]), w)
        a = a / np.linalg.norm(a, axis=-1, keepdims=True)
        return np.where(w[..., 2:3] > 0, a, orig(w))

    monkeypatch.setattr(frames, "xy_axis", naive)


def _flip_rp(monkeypatch):  # the other r_p sign convention (r_p = +r_s at normal incidence): C, S -> -C, -S
    orig = mu.mueller_reflect
    monkeypatch.setattr(mu, "mueller_reflect", lambda c, e: (lambda a, b, cc, ss: (a, b, -cc, -ss))(*orig(c, e)))


def _left_handed_frame(monkeypatch):  # outgoing facet basis with e_y = e_x x k: flips s2, s3 after reflection
    orig = mu.fresnel_mueller_matrix
    flip = np.diag([1.0, 1.0, -1.0, -1.0])
    monkeypatch.setattr(mu, "fresnel_mueller_matrix", lambda coeffs: flip @ orig(coeffs))


MUTATIONS = {
    "s3 handedness": _flip_s3,
    "rotation sense (s2 sign)": _flip_rotation_sense,
    "p axis after reflection": _p_axis_after_reflection,
    "psps exit frame": _psps_exit_frame,
    "naive y x w exit frame": _naive_exit_frame,
    "r_p sign": _flip_rp,
    "left-handed Stokes frame at the exit": _left_handed_frame,
}


@pytest.mark.parametrize("name", list(MUTATIONS))
def test_every_sign_slip_fails_the_comparison(monkeypatch, name):
    assert max_rel_deviation(SILVER) < TOL  # unmutated: passes
    MUTATIONS[name](monkeypatch)
    worst = max(max_rel_deviation(SILVER), max_rel_deviation(1.5))
    assert worst > 1e-2, f"mutation {name!r} went undetected (max deviation {worst:.2e})"


# ----------------------------------------------------------------------------- the tracer
def _scene(alpha, sensor, mesh=None):
    from simcore.scene import scene_from_dict

    raw = {"name": "pin", "layers": [{"material": "conductor", "n": 0.5, "k": 2.1, "roughness": alpha}],
           "wavelengths_nm": [WL], "polarisation": "polarised", "sensor": {"resolution": sensor}}
    if mesh:
        raw["mesh"] = mesh
    return scene_from_dict(raw)


def _mueller_run(alpha, sensor, photons, seed=11, mesh=None):
    from simcore.engine import RunOptions
    from simcore.run import run_scene

    s = run_scene(_scene(alpha, sensor, mesh), RunOptions(theta_deg=40.0, photons=photons, seed=seed, mueller=True, workers=1))
    return s["_images"]["up"]["pol"]  # (2 orders, R, R, K, 4, 4)


def test_tracer_near_flat_facet_specular_mueller_matrix():
    """A near-flat silver surface (alpha = 0.005): the single-bounce Mueller reflectance equals
    SCATMECH's flat Fresnel Mueller matrix at 40 deg in all 16 elements; for 45-degree linear
    input the reflected light has s3 < 0 (m32 = -Im(r_s r_p*) < 0)."""
    pol = _mueller_run(0.005, 16, 4000, mesh={"size": 4000.0, "resolution": 64})  # slopes ~0.004: a coarse mesh will do
    r = pol.shape[1]
    single = pol[0, :, :, 0].sum(axis=(0, 1)) * (2.0 / r) ** 2  # hemispherical single-bounce reflectance
    assert pol[1].sum() == 0.0
    ref = sc.fresnel_mueller_reflection(SILVER, 40.0, frame="xyxy")
    np.testing.assert_allclose(single[0, 0], ref[0, 0], rtol=2e-3)
    np.testing.assert_allclose(single / single[0, 0], ref / ref[0, 0], atol=2e-3)
    out45 = single @ np.array([1.0, 0.0, 1.0, 0.0])
    ref45 = ref @ np.array([1.0, 0.0, 1.0, 0.0])  # s3/s0 = -0.4441
    assert out45[3] / out45[0] == pytest.approx(ref45[3] / ref45[0], abs=2e-3) and ref45[3] < 0
    assert out45[2] / out45[0] < 0  # silver at 40 deg: C = 2 Re(r_s r_p*) < 0


def _tracer_vs_scatmech(pol, sensor):
    """Max deviation of the tracer's single-scattering normalised Mueller matrices (lobe pixels)
    from SCATMECH's pixel-averaged ones, and both s-polarised-input Stokes vectors there."""
    from simcore.analysis.scatmech_compare import ScatmechCase, reference_mueller_image

    m = pol[0, :, :, 0]
    ref = reference_mueller_image(ScatmechCase("pin", SILVER, 0.3, 40.0, WL), sensor, n_sub=4)
    lobe = ref[..., 0, 0] > 0.3 * ref[..., 0, 0].max()
    mn = m[lobe] / m[lobe][:, :1, :1]
    rn = ref[lobe] / ref[lobe][:, :1, :1]
    s_in = np.array([1.0, 1.0, 0.0, 0.0])  # s-polarised: e_x = +y of the incident xyxy frame
    return float(np.abs(mn - rn).max()), mn @ s_in, rn @ s_in


def test_tracer_out_of_plane_mueller_and_s_polarised_signs():
    """alpha = 0.3 silver, Mueller run: per-pixel single-scattering Mueller matrices match SCATMECH
    in all 16 elements; s-polarised input gives the right signs of s1, s2 and s3 out of plane."""
    pol = _mueller_run(0.3, 16, 20000)
    dev, sim_s, ref_s = _tracer_vs_scatmech(pol, 16)
    assert dev < 0.05
    for k in (1, 2, 3):
        strong = np.abs(ref_s[:, k]) > 0.1
        assert strong.sum() >= 4, k
        assert np.all(np.sign(sim_s[strong, k]) == np.sign(ref_s[strong, k])), f"s{k} sign"
    assert np.abs(sim_s[:, 3]).max() > 0.3  # out of plane, s-input becomes elliptical: s3 tested


@pytest.mark.parametrize("mutation", ["s3 handedness", "p axis after reflection", "psps exit frame"])
def test_tracer_sign_slip_fails(monkeypatch, mutation):
    import simcore.tracer as tracer

    if mutation == "s3 handedness":
        _flip_s3(monkeypatch)
    else:
        orig = frames.xy_axis
        if mutation == "p axis after reflection":
            wrong = lambda w: np.where(np.asarray(w)[..., 2:3] > 0, np.cross(w, orig(w)), orig(w))  # noqa: E731
        else:
            wrong = lambda w: np.where(np.asarray(w)[..., 2:3] > 0, frames.ps_axis(w), orig(w))  # noqa: E731
        monkeypatch.setattr(tracer, "xy_axis", wrong)
    pol = _mueller_run(0.3, 16, 8000, seed=12)
    dev, _, _ = _tracer_vs_scatmech(pol, 16)
    assert dev > 0.2, f"tracer mutation {mutation!r} went undetected ({dev:.3f})"
