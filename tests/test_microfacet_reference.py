"""The analytic single-scattering reference (simcore.reference.microfacet) and the tracer check.

Run with ``-s`` to see the comparison tables (albedos and the sensor-image statistics).
The two tracer comparisons (11 runs of 2e5 photons, 1 worker) are marked ``slow``: 15 s on an
idle 2-core machine, 25 s under the usual shared load; ``-m "not slow"`` skips them.
"""

import csv
import functools
import math
from pathlib import Path

import numpy as np
import pytest

from simcore.frames import frame_axis
from simcore.materials import MIRROR_ETA
from simcore.reference import microfacet as mf

SILVER = 0.5 + 2.1j  # silver at 400 nm (the paper's SCATMECH case)
REFERENCE_DATA = Path(__file__).resolve().parents[1] / "reference_data"


# ----------------------------------------------------------------------------- helpers
def _sphere_rule(n_theta, n_phi, theta_max):
    """Gauss-Legendre in theta on [0, theta_max] x midpoint rule in phi: directions and weights dw."""
    x, w = np.polynomial.legendre.leggauss(n_theta)
    th = 0.5 * theta_max * (x + 1.0)
    wt = 0.5 * theta_max * w * np.sin(th)
    ph = (np.arange(n_phi) + 0.5) * 2.0 * np.pi / n_phi
    th, ph = np.meshgrid(th, ph, indexing="ij")
    d = np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], axis=-1)
    return d, np.broadcast_to(wt[:, None] * (2.0 * np.pi / n_phi), th.shape)


def _h_rule(alpha_max, n_theta=200, n_phi=256):
    """Quadrature over facet normals covering the Beckmann support (tan t_h <= 6.5 alpha)."""
    return _sphere_rule(n_theta, n_phi, min(math.atan(6.5 * alpha_max), 0.5 * math.pi))


def _random_dirs(rng, n, zmin=0.05, zmax=0.98):
    z = rng.uniform(zmin, zmax, n)
    p = rng.uniform(0.0, 2.0 * np.pi, n)
    s = np.sqrt(1.0 - z * z)
    return np.stack([s * np.cos(p), s * np.sin(p), z], axis=-1)


# ----------------------------------------------------------------------------- distribution and masking
@pytest.mark.parametrize("ax,ay", [(0.05, 0.05), (0.3, 0.3), (1.0, 1.0), (1.5, 1.5), (0.1, 1.0), (0.3, 0.8)])
def test_ndf_normalised(ax, ay):
    h, dw = _h_rule(max(ax, ay))
    total = np.sum(mf.beckmann_ndf_aniso(h, ax, ay) * h[..., 2] * dw)
    assert abs(total - 1.0) < 1e-4, total
    if ax == ay:
        np.testing.assert_allclose(mf.beckmann_ndf(h[..., 2], ax), mf.beckmann_ndf_aniso(h, ax, ay), rtol=1e-12, atol=1e-300)


@pytest.mark.parametrize("ax,ay", [(0.1, 0.1), (0.5, 0.5), (1.0, 1.0), (0.1, 1.0)])
@pytest.mark.parametrize("theta_o_deg,phi_o_deg", [(20.0, 0.0), (60.0, 30.0), (80.0, 90.0)])
def test_smith_masking_identity(ax, ay, theta_o_deg, phi_o_deg):
    """Masking identity (Heitz 2014 sec. 3): integral G1(wo, h) max(0, wo.h) D(h) dw_h = cos t_o."""
    wo = mf.exit_directions(theta_o_deg, phi_o_deg)
    h, dw = _h_rule(max(ax, ay), n_theta=300, n_phi=360)
    proj = np.maximum(h @ wo, 0.0)
    total = np.sum(mf.smith_g1(wo, h, ax, ay) * proj * mf.beckmann_ndf_aniso(h, ax, ay) * dw)
    assert abs(total - wo[2]) < 1e-3, (total, wo[2])


def test_lambda_limits_and_projected_alpha():
    ax, ay = 0.2, 0.7
    assert mf.smith_lambda_beckmann(np.array([0.0, 0.0, 1.0]), ax, ay) == 0.0
    assert np.isinf(mf.smith_lambda_beckmann(np.array([1.0, 0.0, 0.0]), ax, ay))
    # anisotropic Lambda equals the isotropic one with the projected alpha (Heitz 2014 sec. 5)
    w = mf.exit_directions(70.0, 35.0)
    a_proj = math.sqrt((math.cos(math.radians(35)) * ax) ** 2 + (math.sin(math.radians(35)) * ay) ** 2)
    assert math.isclose(mf.smith_lambda_beckmann(w, ax, ay), mf.smith_lambda_beckmann(w, a_proj, a_proj), rel_tol=1e-12)
    # closed form at a = 1: (erf(1) - 1)/2 + exp(-1)/(2 sqrt(pi))
    t = math.atan(1.0 / 0.5)  # alpha = 0.5, a = 1/(alpha tan t) = 1
    w1 = np.array([math.sin(t), 0.0, math.cos(t)])
    expect = 0.5 * (math.erf(1.0) - 1.0) + math.exp(-1.0) / (2.0 * math.sqrt(math.pi))
    assert math.isclose(mf.smith_lambda_beckmann(w1, 0.5, 0.5), expect, rel_tol=1e-12)
    # height-correlated G2 >= separable G1 G1 (Heitz 2014 sec. 6)
    rng = np.random.default_rng(1)
    wi, wo = _random_dirs(rng, 200), _random_dirs(rng, 200)
    assert np.all(mf.g2_height_correlated(wi, wo, 0.5) >= mf.g2_separable(wi, wo, 0.5) - 1e-15)
    # transmission: B(1 + Li, 1) = 1/(1 + Li) when the other side is unmasked
    wd = wo * np.array([1, 1, -1])
    np.testing.assert_allclose(mf.g2_transmission(wi, np.array([0, 0, -1.0]), 0.5),
                               1.0 / (1.0 + mf.smith_lambda_beckmann(wi, 0.5)), rtol=1e-12)
    # ... and for transmission height correlation *lowers* G2: B(1+a, 1+b) <= 1/((1+a)(1+b))
    assert np.all(mf.g2_transmission(wi, wd, 0.5) <= mf.g2_transmission(wi, wd, 0.5, model="separable") * (1.0 + 1e-12))


# ----------------------------------------------------------------------------- Mueller BRDF
def test_m00_is_the_scalar_model():
    ti, to, po = np.meshgrid([0.0, 30.0, 65.0, 85.0], [5.0, 40.0, 75.0, 88.0], [0.0, 45.0, 120.0, 180.0], indexing="ij")
    for eta, ax, ay in ((1.5, 0.3, 0.3), (SILVER, 0.2, 0.6), (MIRROR_ETA, 0.5, 0.5)):
        for frame in ("xy", "ps"):
            m = mf.single_scatter_mueller_brdf(ti, to, po, eta, ax, ay, frame=frame)
            f = mf.single_scatter_brdf(ti, to, po, eta, ax, ay)
            np.testing.assert_allclose(m[..., 0, 0], f, rtol=1e-12, atol=1e-300)
    # and by hand: F_unpol D G2 / (4 cos cos) at one point
    wi, wo = -mf.incident_directions(50.0), mf.exit_directions(30.0, 20.0)
    h = (wi + wo) / np.linalg.norm(wi + wo)
    from simcore.optics.fresnel import fresnel_reflectance

    fs, fp = fresnel_reflectance(wi @ h, SILVER)
    d = math.exp(-(1 - h[2] ** 2) / h[2] ** 2 / 0.3**2) / (math.pi * 0.3**2 * h[2] ** 4)
    g = 1.0 / (1.0 + mf.smith_lambda_beckmann(wi, 0.3) + mf.smith_lambda_beckmann(wo, 0.3))
    expect = 0.5 * (fs + fp) * d * g / (4 * wi[2] * wo[2])
    assert math.isclose(mf.single_scatter_brdf(50.0, 30.0, 20.0, SILVER, 0.3), expect, rel_tol=1e-12)


@pytest.mark.parametrize("frame", ["xy", "ps"])
def test_reciprocity(frame):
    """m00(wi -> wo) = m00(wo -> wi); full matrix: M(wo -> wi) = Q M(wi -> wo)^T Q, Q = diag(1, 1, -1, 1)."""
    rng = np.random.default_rng(2)
    wi, wo = _random_dirs(rng, 300), _random_dirs(rng, 300)
    for eta in (1.5, SILVER):
        m1 = mf.mueller_brdf_directions(-wi, wo, eta, 0.3, 0.7, e_in=frame_axis(-wi, frame), e_out=frame_axis(wo, frame))
        m2 = mf.mueller_brdf_directions(-wo, wi, eta, 0.3, 0.7, e_in=frame_axis(-wo, frame), e_out=frame_axis(wi, frame))
        np.testing.assert_allclose(m1[..., 0, 0], m2[..., 0, 0], rtol=1e-10)
        q = np.diag([1.0, 1.0, -1.0, 1.0])
        np.testing.assert_allclose(q @ np.swapaxes(m1, -1, -2) @ q, m2, rtol=1e-9, atol=1e-12 * np.abs(m2).max())
    # isotropic surface, angles form
    a = mf.single_scatter_brdf(35.0, 70.0, 40.0, SILVER, 0.4)
    b = mf.single_scatter_brdf(70.0, 35.0, 40.0, SILVER, 0.4)
    assert math.isclose(a, b, rel_tol=1e-12)


def test_non_depolarising_and_physical():
    """One Fresnel reflection between rotations is a Mueller-Jones matrix.

    Gil-Bernabeu: tr(M^T M) = 4 m00^2; every fully polarised input leaves fully polarised;
    m00 >= |m_ij|.  (m00^2 = m01^2 + m02^2 + m03^2 holds only for an ideal polariser,
    F_s or F_p = 0, so it is checked only at Brewster's angle.)
    """
    rng = np.random.default_rng(3)
    ti = rng.uniform(0.0, 89.0, 400)
    to, po = rng.uniform(0.0, 89.0, 400), rng.uniform(-180.0, 180.0, 400)
    for eta in (1.5, SILVER, MIRROR_ETA, 2.4):
        for frame in ("xy", "ps"):
            m = mf.single_scatter_mueller_brdf(ti, to, po, eta, 0.4, 0.4, frame=frame)
            m00 = m[..., 0, 0]
            keep = m00 > 1e-12 * m00.max()
            mn = m[keep] / m00[keep][:, None, None]
            np.testing.assert_allclose(np.einsum("nij,nij->n", mn, mn), 4.0, atol=1e-9)
            assert np.all(np.abs(mn) <= 1.0 + 1e-12)
            pol = rng.normal(size=(mn.shape[0], 3))
            s_in = np.concatenate([np.ones((mn.shape[0], 1)), pol / np.linalg.norm(pol, axis=1, keepdims=True)], axis=1)
            s_out = np.einsum("nij,nj->ni", mn, s_in)
            np.testing.assert_allclose(np.linalg.norm(s_out[:, 1:], axis=1), s_out[:, 0], rtol=1e-9, atol=1e-12)
    # Brewster: half-vector angle = atan(1.5) in the plane of incidence -> ideal polariser
    tb = math.degrees(math.atan(1.5))
    m = mf.single_scatter_mueller_brdf(tb, tb, 0.0, 1.5, 0.3)
    assert math.isclose(m[0, 0] ** 2, m[0, 1] ** 2 + m[0, 2] ** 2 + m[0, 3] ** 2, rel_tol=1e-9)


def test_hard_cases_finite():
    """Hard cases: grazing, normal incidence, exact backscatter, Brewster, very smooth / very rough."""
    cases = [(89.9, 89.9, 0.0), (0.0, 0.0, 0.0), (60.0, 60.0, 180.0), (0.0, 45.0, 90.0), (89.9, 0.0, 0.0)]
    for ti, to, po in cases:
        for eta in (1.5, SILVER, MIRROR_ETA, 1.0 + 0j):
            for alpha in (0.01, 0.3, 4.0):
                for frame in ("xy", "ps"):
                    m = mf.single_scatter_mueller_brdf(ti, to, po, eta, alpha, frame=frame)
                    assert np.all(np.isfinite(m)) and m[0, 0] >= 0.0
                    s_out = m[:, 0]
                    assert s_out[0] + 1e-12 * abs(s_out[0]) >= np.linalg.norm(s_out[1:])
                t = mf.single_scatter_btdf(ti, to, po, 1.5, alpha)
                assert np.isfinite(t) and t >= 0.0
    # index-matched interface: no reflection
    assert mf.single_scatter_brdf(40.0, 40.0, 0.0, 1.0, 0.3) == 0.0
    assert mf.directional_albedo(40.0, 1.0, 0.3) == 0.0
    for t in (0.0, 89.9):
        for alpha in (0.01, 4.0):
            r = mf.directional_albedo(t, MIRROR_ETA, alpha)
            assert np.isfinite(r) and 0.0 < r <= 1.0 + 1e-9


# ----------------------------------------------------------------------------- albedo
def _albedo_by_adaptive_quadrature(theta, alpha, g2):
    """Single-scattering albedo of an isotropic Beckmann mirror, written out from the published
    closed forms and integrated over facet normals by scipy's adaptive quadrature (independent of
    simcore.reference.microfacet and of its slope-space rule): ``integral D(h) G2(wi, wo) (wi.h) /
    cos(theta) dw_h`` with ``wo = 2 (wi.h) h - wi`` (the mirror's F = 1).  D: Beckmann (Walter et al.
    2007, eq. 25); Lambda(a) = (erf(a) - 1)/2 + exp(-a^2)/(2 a sqrt(pi)), a = cot(t)/alpha (Heitz
    2014, eq. 72); G2 = 1/(1 + Li + Lo) (height-correlated, Heitz 2014 eq. 99) or 1/((1 + Li)(1 + Lo))."""
    from scipy import integrate

    st, ct = math.sin(theta), math.cos(theta)

    def lam(c):
        if c >= 1.0:
            return 0.0
        a = c / (alpha * math.sqrt(1.0 - c * c))
        return 0.5 * (math.erf(a) - 1.0) + math.exp(-a * a) / (2.0 * a * math.sqrt(math.pi))

    li = lam(ct)

    def integrand(phi, th):
        sh, ch = math.sin(th), math.cos(th)
        c = st * sh * math.cos(phi) + ct * ch  # wi . h
        wo_z = 2.0 * c * ch - ct
        if c <= 0.0 or wo_z <= 0.0:
            return 0.0
        d = math.exp(-((sh / ch) ** 2) / alpha**2) / (math.pi * alpha**2 * ch**4)
        lo = lam(wo_z)
        g = 1.0 / (1.0 + li + lo) if g2 == "height_correlated" else 1.0 / ((1.0 + li) * (1.0 + lo))
        return d * g * c / ct * sh

    # symmetric in the facet azimuth: twice the half range
    value, err = integrate.dblquad(integrand, 0.0, 0.5 * math.pi, 0.0, math.pi, epsabs=1e-9, epsrel=1e-9)
    return 2.0 * value, 2.0 * err


@pytest.mark.parametrize("alpha,theta", [(1.0, 1.0), (0.5, 1.5)])
def test_mirror_albedo_against_independent_quadrature(alpha, theta):
    """The slope-space albedo (both G2) equals an adaptive quadrature of the closed forms; at
    alpha = 1, theta = 1 rad: 0.7457 height-correlated, 0.7375 separable (printed with ``-s``)."""
    for g2 in ("height_correlated", "separable"):
        ref, err = _albedo_by_adaptive_quadrature(theta, alpha, g2)
        ours = mf.directional_albedo(math.degrees(theta), MIRROR_ETA, alpha, g2=g2)
        print(f"\nmirror alpha={alpha} theta={theta}rad single-scattering albedo, {g2}: {ours:.6f}"
              f" (adaptive quadrature {ref:.6f})")
        # 1e-5: the default rule's accuracy (test_albedo_quadrature_converges)
        assert abs(ours - ref) < 1e-5 + err, (g2, ours, ref, err)


def _heitz_random_walk_rows():
    with open(REFERENCE_DATA / "heitz2016_random_walk.csv") as f:
        return [r for r in csv.DictReader(f) if r["order"] == "1"]


@pytest.mark.parametrize("row", _heitz_random_walk_rows(),
                         ids=lambda r: f"{r['material']}-a{r['alpha']}-t{r['theta_deg']}")
def test_albedo_matches_heitz_released_random_walk(row):
    """Single scattering (order 1) of Heitz et al.'s released Smith random walk (10^7 walks a row)
    is the height-correlated model's albedo: reflected, and for the dielectric transmitted."""
    alpha, theta = float(row["alpha"]), float(row["theta_deg"])
    eta = MIRROR_ETA if row["material"] == "conductor_f1" else float(row["eta"])
    kinds = [("reflect", "R")] + ([("transmit", "T")] if row["material"] == "dielectric" else [])
    for kind, key in kinds:
        ours = mf.directional_albedo(theta, eta, alpha, kind=kind)
        ref, se = float(row[key]), float(row[key + "_se"])
        assert abs(ours - ref) < 4.0 * se + 1e-5, (kind, ours, ref, se)


@pytest.mark.parametrize("alpha", [0.05, 0.1, 0.5, 1.0, 1.5, (0.1, 1.0)])
@pytest.mark.parametrize("theta", [0.5, 1.0, 1.5])
def test_albedo_quadrature_converges(alpha, theta):
    ax, ay = (alpha, alpha) if np.isscalar(alpha) else alpha
    for eta, kind in ((MIRROR_ETA, "reflect"), (1.5, "transmit")):
        coarse = mf.directional_albedo(math.degrees(theta), eta, ax, ay, kind=kind, n_r=32, n_psi=64)
        default = mf.directional_albedo(math.degrees(theta), eta, ax, ay, kind=kind)
        fine = mf.directional_albedo(math.degrees(theta), eta, ax, ay, kind=kind, n_r=160, n_psi=768)
        assert abs(default - fine) < 1e-5, (kind, coarse, default, fine)
        assert abs(coarse - fine) < 2e-4, (kind, coarse, default, fine)


@pytest.mark.parametrize("alpha,theta_deg", [(0.5, 30.0), (0.8, 75.0)])
def test_albedo_equals_direction_integral(alpha, theta_deg):
    """The slope-space albedo equals integral f |cos t_o| dw_o of the BRDF/BTDF over directions
    (checks the reflection and refraction Jacobians of [W07] eqs. 14 and 17)."""
    d, dw = _sphere_rule(300, 400, 0.5 * math.pi)
    ti = np.full(d.shape[:-1], theta_deg)
    to = np.degrees(np.arccos(d[..., 2]))
    po = np.degrees(np.arctan2(d[..., 1], d[..., 0]))
    for eta in (MIRROR_ETA, 1.5):
        f = mf.single_scatter_brdf(ti, to, po, eta, alpha)
        r_dir = np.sum(f * d[..., 2] * dw)
        r_h = mf.directional_albedo(theta_deg, eta, alpha)
        assert abs(r_dir - r_h) < 1e-3 * max(r_h, 0.05), (eta, r_dir, r_h)
    ft = mf.single_scatter_btdf(ti, to, po, 1.5, alpha)
    t_dir = np.sum(ft * d[..., 2] * dw)
    t_h = mf.directional_albedo(theta_deg, 1.5, alpha, kind="transmit")
    assert abs(t_dir - t_h) < 1e-3, (t_dir, t_h)


def test_albedo_bounds():
    thetas = [0.0, 30.0, 60.0, 80.0, 89.0]
    q = {"n_r": 64, "n_psi": 192}
    prev = None
    for alpha in (1.5, 1.0, 0.5, 0.2, 0.05, 0.01):
        vals = np.array([mf.directional_albedo(t, MIRROR_ETA, alpha, **q) for t in thetas])
        assert np.all(vals <= 1.0 + 1e-9) and np.all(vals > 0.0)
        if prev is not None:  # smoother -> less shadowing (not at grazing incidence, where it is not monotonic)
            assert np.all(vals[:3] >= prev[:3] - 1e-9), (alpha, vals, prev)
        prev = vals
    assert np.all(1.0 - prev[:-1] < 1e-6)  # alpha = 0.01: single scattering is the whole mirror
    for alpha in (0.05, 0.25, 0.5, 1.0, 1.5):
        for t in thetas:
            for eta in (1.3, 2.4):
                r = mf.directional_albedo(t, eta, alpha, **q)
                tr = mf.directional_albedo(t, eta, alpha, kind="transmit", **q)
                assert 0.0 <= r and 0.0 <= tr and r + tr <= 1.0 + 1e-9, (alpha, t, eta, r, tr)
    # smooth dielectric limit: R + T -> 1 and R -> the Fresnel reflectance
    from simcore.optics.fresnel import fresnel_reflectance

    fs, fp = fresnel_reflectance(math.cos(0.5), 1.5)
    r = mf.directional_albedo(math.degrees(0.5), 1.5, 0.01)
    tr = mf.directional_albedo(math.degrees(0.5), 1.5, 0.01, kind="transmit")
    assert abs(r - 0.5 * (fs + fp)) < 1e-4 and abs(r + tr - 1.0) < 1e-4


# ----------------------------------------------------------------------------- the tracer check
ALBEDO_CASES = [(a, t) for a in (0.1, 0.3, 0.5) for t in (0.5, 1.0)]
ROUGH_CASES = [(a, t) for a in (0.75, 1.0) for t in (0.5, 1.0)]
PHOTONS = 200_000
PHOTON_SE_FACTOR = 4.0
#: The tracer's single-scattering albedo on a finite Gaussian heightfield is not exactly Smith's: a
#: heightfield is not a Smith microsurface, and the difference (a model bias, not photon noise)
#: grows with roughness.  Its budget comes from published heightfield simulations of the same
#: mirror, reference_data/heitz_energy_tables.csv (Wang et al. 2017, Tables 1-2).  Both of its
#: columns are heightfield values, not Smith-model ones: ``paper`` is Wang et al.'s heightfield
#: tracer, ``heitz`` is quoted from Heitz et al. 2016, who validate their Smith BSDFs against
#: "raytracing simulations of explicit random Beckmann surfaces"; at alpha = 1, theta = 1 rad the two
#: give Rs = 0.795 and 0.785 against Smith's 0.746, which Heitz et al.'s released random walk does
#: reproduce (test_albedo_matches_heitz_released_random_walk).  Budget of a case: the larger
#: |Rs - Smith's single-scattering albedo| of the two columns at the case's theta and the next
#: tabulated alpha >= the case's (the gap grows with alpha, checked in
#: ``_published_heightfield_gap``: 0.0005, 0.0103, 0.0328, 0.0477 at 0.5 rad and 0.0032, 0.0103,
#: 0.0261, 0.0493 at 1 rad for alpha = 0.25, 0.5, 0.75, 1), plus half the tables' last digit; four
#: photon standard errors on top.  For scale, this tracer's own tracer - Smith at 2e5 photons on
#: mesh seeds 7 (the default) / 8 / 9: alpha 0.3, 0.5 rad: +0.0007 / +0.0016 / +0.0024; alpha 0.5,
#: 1 rad: +0.0023 / +0.0054 / +0.0060; alpha 1.0, 1 rad: +0.0195 / +0.0308 / +0.0354.
TABLE_HALF_DIGIT = 5e-4


@functools.lru_cache(maxsize=None)
def _published_heightfield_gap(alpha, theta):
    """The model-bias budget of a mirror of roughness ``alpha`` at ``theta`` rad (see above)."""
    with open(REFERENCE_DATA / "heitz_energy_tables.csv") as f:
        rows = [r for r in csv.DictReader(f) if r["surface"] == "mirror" and r["quantity"] == "Rs"
                and "/" not in r["alpha"] and math.isclose(float(r["theta_rad"]), theta)]
    gap = {}
    for r in rows:
        smith = mf.directional_albedo(math.degrees(theta), MIRROR_ETA, float(r["alpha"]))
        gap[float(r["alpha"])] = max(abs(float(r[column]) - smith) for column in ("heitz", "paper"))
    alphas = sorted(gap)
    assert len(alphas) >= 2 and [gap[a] for a in alphas] == sorted(gap.values()), gap  # grows with alpha
    return gap[min(a for a in alphas if a >= alpha)] + TABLE_HALF_DIGIT


def _run_mirror(alpha, theta_rad, photons=PHOTONS, seed=1):
    from simcore.engine import RunOptions
    from simcore.run import run_scene
    from simcore.scene import scene_from_dict

    scene = scene_from_dict({
        "name": f"mirror_{alpha}", "layers": [{"material": "mirror", "roughness": alpha}],
        "wavelengths_nm": [540], "polarisation": "unpolarised", "sensor": {"resolution": 64},
    })
    return run_scene(scene, RunOptions(theta_deg=math.degrees(theta_rad), photons=photons, seed=seed, workers=1))


@pytest.fixture(scope="module")
def albedo_table():
    """Mirror runs: ~2e5 photons each, 1 worker, default mesh (the table is printed with ``-s``)."""
    rows = []
    for alpha, theta in ALBEDO_CASES + ROUGH_CASES:
        s = _run_mirror(alpha, theta)
        n = s["counters"]["hit"]
        r = s["energy"]["nonpol"]["R_single"][0]
        rows.append({
            "alpha": alpha, "theta": theta, "analytic": mf.directional_albedo(math.degrees(theta), MIRROR_ETA, alpha),
            "tracer": r, "se": math.sqrt(max(r * (1.0 - r), 1.0 / n) / n),  # mirror weights are exactly 1
            "lost": s["counters"]["lost_sideways"] / n, "mesh": (round(s["mesh"]["size"], 1), s["mesh"]["resolutions"][0]),
        })
    print("\n alpha theta   analytic   tracer +- se        diff     lost_sideways  mesh(size,res)")
    for w in rows:
        print(f" {w['alpha']:5.2f} {w['theta']:4.1f}  {w['analytic']:.5f}   {w['tracer']:.5f} +- {w['se']:.5f}  {w['tracer'] - w['analytic']:+.5f}   {w['lost']:.5f}   {w['mesh']}")
    return rows


def _albedo_tolerance(w):
    return PHOTON_SE_FACTOR * w["se"] + _published_heightfield_gap(w["alpha"], w["theta"])


@pytest.mark.slow
@pytest.mark.parametrize("cases", [ALBEDO_CASES, ROUGH_CASES], ids=["alpha<=0.5", "alpha>=0.75"])
def test_tracer_single_scattering_albedo(albedo_table, cases):
    """R_single of a mirror against the Smith single-scattering albedo: four photon standard
    errors plus the published heightfield-vs-Smith gap (``_published_heightfield_gap``)."""
    rows = [w for w in albedo_table if (w["alpha"], w["theta"]) in cases]
    assert len(rows) == len(cases)
    for w in rows:
        assert abs(w["tracer"] - w["analytic"]) < _albedo_tolerance(w), (w, _albedo_tolerance(w))


@pytest.mark.slow
def test_tracer_single_scattering_image():
    """Single-scattering Stokes image (silver, alpha 0.3, 40 deg) vs the pixel-averaged Mueller BRDF (xy frame)."""
    from simcore.optics.fresnel import fresnel_reflectance
    from simcore.engine import RunOptions
    from simcore.run import run_scene
    from simcore.scene import scene_from_dict
    from simcore.sensor import pixel_directions

    alpha, theta, res, photons, n_sub = 0.3, 40.0, 64, PHOTONS, 6
    scene = scene_from_dict({
        "name": "silver", "layers": [{"material": "conductor", "n": SILVER.real, "k": SILVER.imag, "roughness": alpha}],
        "wavelengths_nm": [400], "polarisation": "polarised", "sensor": {"resolution": res},
    })
    s = run_scene(scene, RunOptions(theta_deg=theta, photons=photons, seed=3, workers=1))
    img = s["_images"]["up"]["pol"][0][:, :, 0, :, 0]  # single order, (R, R, 4)
    n_hit = s["counters"]["hit"]
    pix_area = (2.0 / res) ** 2

    # analytic pixel averages, and the within-pixel spread of s1/s0, s2/s0 (sub-samples)
    an = mf.sensor_mueller_image(theta, SILVER, alpha, resolution=res, n_sub=n_sub)[..., :, 0]
    x, y, inside, cos_t = pixel_directions(res)
    wi = -mf.incident_directions(theta)
    w = np.stack([x, y, cos_t], axis=-1)
    h = (w + wi) / np.linalg.norm(w + wi, axis=-1, keepdims=True)
    f_s, f_p = fresnel_reflectance(np.clip(h @ wi, 0.0, 1.0), SILVER)
    f_unpol = 0.5 * (f_s + f_p)  # each single-scattered photon carries s0 = F_unpol(t_d) (conductor: p = 1)
    counts = an[..., 0] * n_hit * pix_area / f_unpol  # expected photons per pixel
    lobe = inside & (an[..., 0] >= 0.05 * an[..., 0].max())
    assert lobe.sum() > 200 and counts[lobe].min() > 5

    # s0: relative L2 error over the lobe vs. the Monte Carlo expectation (multinomial ~ Poisson counts)
    se0 = np.sqrt(counts) * f_unpol / (n_hit * pix_area)
    diff = img[..., 0] - an[..., 0]
    rel_l2 = math.sqrt(np.sum(diff[lobe] ** 2) / np.sum(an[lobe, 0] ** 2))
    rel_noise = math.sqrt(np.sum(se0[lobe] ** 2) / np.sum(an[lobe, 0] ** 2))
    chi2 = float(np.mean((diff[lobe] / se0[lobe]) ** 2))
    bias = float(np.sum(diff[lobe]) / np.sum(an[lobe, 0]))
    bias_se = math.sqrt(np.sum(se0[lobe] ** 2)) / np.sum(an[lobe, 0])

    # s1/s0, s2/s0: deterministic per exit direction for single scattering, so the Monte Carlo error is
    # the within-pixel spread of the ratio over the photons' positions in the pixel / sqrt(count)
    ratio_img = img[lobe][:, 1:3] / img[lobe][:, :1]
    ratio_an = an[lobe][:, 1:3] / an[lobe][:, :1]
    spread = _ratio_spread(theta, alpha, res, n_sub)[lobe]  # (P, 2)
    se_ratio = spread / np.sqrt(counts[lobe])[:, None]
    rms = np.sqrt(np.mean((ratio_img - ratio_an) ** 2, axis=0))
    rms_expect = np.sqrt(np.mean(se_ratio**2, axis=0))
    rms_signal = np.sqrt(np.mean(ratio_an**2, axis=0))
    s3_max = float(np.max(np.abs(img[..., 3])))
    print(f"\nsilver alpha={alpha} theta={theta}deg, {photons} photons, R={res}, mesh {s['mesh']['size']:.1f}/{s['mesh']['resolutions'][0]}:"
          f" lobe pixels {int(lobe.sum())} (>= 5 % of max)\n"
          f"  s0 relative L2 {rel_l2:.4f} (MC expectation {rel_noise:.4f}), chi2/pixel {chi2:.3f}, lobe-integrated bias {bias:+.4f} +- {bias_se:.4f}\n"
          f"  RMS d(s1/s0) {rms[0]:.2e} (MC {rms_expect[0]:.1e}; signal {rms_signal[0]:.3f}), RMS d(s2/s0) {rms[1]:.2e} (MC {rms_expect[1]:.1e}; signal {rms_signal[1]:.3f}), max|s3| {s3_max:.1e}")

    # tolerances from the Monte Carlo standard error only
    assert rel_l2 < 1.5 * rel_noise, (rel_l2, rel_noise)
    assert abs(bias) < 5.0 * bias_se, (bias, bias_se)
    assert np.all(rms < 5.0 * rms_expect + 1e-6), (rms, rms_expect)
    assert s3_max < 1e-12  # unpolarised input, one reflection: no circular polarisation


def _ratio_spread(theta, alpha, res, n_sub):
    """Within-pixel standard deviation of s1/s0 and s2/s0 of the analytic single-scattering BRDF, (R, R, 2)."""
    step = 2.0 / res
    off = (np.arange(n_sub) + 0.5) / n_sub
    xs = -1.0 + (np.arange(res)[:, None] + off[None, :]) * step
    ys = 1.0 - (np.arange(res)[:, None] + off[None, :]) * step
    x, y = np.broadcast_arrays(xs[None, :, None, :], ys[:, None, :, None])
    rho2 = x * x + y * y
    inside = rho2 < 1.0
    w = np.stack([x, y, np.sqrt(np.clip(1.0 - rho2, 0.0, 1.0))], axis=-1)
    w = np.where(inside[..., None], w, np.array([0.0, 0.0, 1.0]))
    d_in = mf.incident_directions(theta)
    m = mf.mueller_brdf_directions(np.broadcast_to(d_in, w.shape), w, SILVER, alpha)
    s0 = np.where(inside, m[..., 0, 0], 0.0)
    ratios = m[..., 1:3, 0] / np.where(s0 > 0, s0, 1.0)[..., None]
    wsum = s0.sum(axis=(2, 3))
    wn = s0 / np.where(wsum > 0, wsum, 1.0)[..., None, None]
    mean = np.einsum("ijab,ijabk->ijk", wn, ratios)
    var = np.einsum("ijab,ijabk->ijk", wn, (ratios - mean[:, :, None, None, :]) ** 2)
    return np.sqrt(var)
