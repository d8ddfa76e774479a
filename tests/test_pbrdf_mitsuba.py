"""A ``simcore pbrdf`` table in Mitsuba 3 (``scalar_spectral_polarized``, no LLVM needed).

One table is exported for a nearly smooth conductor (alpha = 0.1, n + ik = 0.5 + 2.1i, one
traced channel, a complex Fresnel phase so that the sign of s3 matters) from
``K_ANGLES`` incidence angles, and compared with simcore's own sensor images at two filled
and two other incidence angles.

The frame convention of every comparison with the sensor is simcore's sensor convention
(docs/conventions.md, section 6): rows in the exit direction's xyxy frame, columns in the
incident beam's xyxy frame (``e_x = -y``), simcore's sign of s3.  Mitsuba's output is taken
from its own Stokes bases (``mitsuba.mueller.stokes_basis``) into these with
``mitsuba.mueller.rotate_mueller_basis`` and the sign change of docs/conventions.md, section 9.

Tolerances (no number is chosen to pass):

* Monte Carlo: the table's standard error (``FILE.errors.npz``, from its 8 batches per
  incidence angle) and the reference image's (8 independent runs), combined in quadrature,
  times Student's t with 7 degrees of freedom (the fewer of the two estimates') at a two-sided
  family-wise level of 1e-3, Bonferroni over every comparison of the test;
* interpolation: the table's own measured interpolation error (``M_interp``: second
  differences over the grid axes and over the incidence runs, docs/pbrdf.md), added as a bias
  bound;
* a change of Stokes frame mixes elements 1 and 2 of a row or column; the errors of the mixed
  elements are combined as the square root of their sum of squares, a bound by Cauchy-Schwarz
  whatever their correlation (:func:`mixed_bound`).

The tolerances are wide; each check therefore also runs a negative control that the same
tolerance must reject: the wrong sign of s3 (eval, Fresnel) and reciprocity without ``Q``.
"""

from __future__ import annotations


import numpy as np
import pytest
from scipy import stats

from needs import require_module
from simcore.engine import RunOptions, simulate
from simcore.export import pbrdf
from simcore.export.pbrdf_export import PbrdfOptions, check_scene, export, read_table, side_paths
from simcore.frames import xy_axis
from simcore.optics.mueller import fresnel_mueller_matrix, mueller_reflect
from simcore.plan import make_plan
from simcore.scene import scene_from_dict
from simcore.sensor import pixel_directions

ETA = 0.5 + 2.1j
SCENE = {
    "name": "pbrdf_conductor",
    "layers": [{"material": "conductor", "n": ETA.real, "k": ETA.imag, "roughness": 0.1}],
    "wavelengths_nm": [460, 500, 540, 580, 620],
    "mesh": {"resolution": 256},
    "sensor": {"resolution": 64},
}
K_ANGLES = 6                      # filled at 7.5, 22.5, ..., 82.5 deg
GRID = (37, 46, 60)
PHOTONS = 1_200_000               # per incidence angle, table and reference alike
FILLED_DEG = (22.5, 37.5)
OTHER_DEG = (30.0, 45.0)          # half-way between filled angles
REF_BATCHES = 8
FAMILY_ALPHA = 1e-3
LOBE_FRACTION = 0.05              # the lobe: reference M00 above this fraction of its largest pixel
S3 = np.diag(pbrdf.S3_SIGN)


def t_quantile(n_tests):
    return float(stats.t.ppf(1.0 - FAMILY_ALPHA / (2.0 * n_tests), REF_BATCHES - 1))


def tolerance_ratio(diff, tol):
    """``|diff| / tol``, 0 where both are 0 (elements that vanish exactly, e.g. M03 of the sensor
    for a nearly smooth surface) and infinite where only the tolerance is."""
    diff = np.abs(diff)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(diff == 0, 0.0, diff / tol)


def mixed_bound(err):
    """Bound on the errors of Mueller elements after a change of Stokes frames: elements 1 and 2
    of a row (column) mix, so element (r, c) gets ``sqrt(sum of err^2 over the mixed elements)``."""
    groups = ([0], [1, 2], [1, 2], [3])
    out = np.zeros_like(err)
    for r in range(4):
        for c in range(4):
            out[..., r, c] = np.sqrt(np.sum(err[..., groups[r], :][..., :, groups[c]] ** 2, axis=(-2, -1)))
    return out


def load_mitsuba():
    mitsuba = require_module("mitsuba")
    mitsuba.set_variant("scalar_spectral_polarized")
    return mitsuba


def make_table(folder):
    """Export the test's table into ``folder``; the table's fields, errors and axes."""
    out = folder / "conductor.pbsdf"
    opts = PbrdfOptions(photons=PHOTONS, incidence_angles=K_ANGLES, grid=GRID, seed=11, workers=2)
    record = export(scene_from_dict(SCENE), out, opts)
    files = side_paths(out)
    fields = read_table(out)
    errors = np.load(files["errors"])
    return {"path": out, "record": record, "fields": fields,
            "M_se": errors["M_se"].astype(np.float64), "M_interp": errors["M_interp"].astype(np.float64),
            "axes": [fields[k][0].astype(np.float64) for k in ("phi_d", "theta_d", "theta_h")]}


def make_reference():
    """simcore's own sensor images (``simulate``, as ``simcore run --mueller``) at the filled and the
    other incidence angles: per pixel the mean of 8 independent runs and its standard error, the
    multiple-scattering part, and the energy split per run."""
    scene = check_scene(scene_from_dict(SCENE))
    plan = make_plan(scene, "polarised", mueller=True, lower_sensor=False)
    out = {}
    for theta in FILLED_DEG + OTHER_DEG:
        imgs, multi, albedo = [], [], []
        for b in range(REF_BATCHES):
            run = simulate(scene, plan, RunOptions(theta_deg=theta, photons=PHOTONS // REF_BATCHES, mueller=True,
                                                   seed=1000 + b, workers=2, polarisation="polarised"))
            pol = run.images["up"]["pol"]
            imgs.append(pol.sum(axis=0))
            multi.append(pol[1])
            e = run.summary["energy"]["pol"]
            albedo.append(np.asarray(e["R_single"]) + np.asarray(e["R_multi"]))
        imgs = np.stack(imgs)
        out[theta] = {"mean": imgs.mean(0), "se": imgs.std(0, ddof=1) / np.sqrt(REF_BATCHES),
                      "multi": np.mean(multi, axis=0), "albedo": np.mean(albedo, 0),
                      "albedo_se": np.std(albedo, 0, ddof=1) / np.sqrt(REF_BATCHES)}
    return out


@pytest.fixture(scope="module")
def mi():
    return load_mitsuba()


@pytest.fixture(scope="module")
def table(tmp_path_factory, mi):
    return make_table(tmp_path_factory.mktemp("pbrdf"))


@pytest.fixture(scope="module")
def reference():
    return make_reference()


def load_bsdf(mi, path):
    return mi.load_dict({"type": "measured_polarized", "filename": str(path), "alpha_sample": 0.1})


def source_direction(theta_deg):
    t = np.radians(theta_deg)
    return np.array([-np.sin(t), 0.0, np.cos(t)])


def mitsuba_in_sensor_frames(mi, bsdf, w_src, w_out, wavelengths_nm):
    """Mitsuba's ``eval / cos theta_o`` for light from ``w_src`` leaving along ``w_out``, in
    simcore's sensor frames and sign of s3: ``(len(wavelengths_nm), 4, 4)``.

    ``eval(ctx, si, wo)`` in radiance mode has ``si.wi`` towards the viewer (here ``w_out``) and
    ``wo`` towards the light (``w_src``), and returns the BRDF times Mitsuba's ``cos theta_o``,
    the cosine of its ``wo``: simcore's ``cos theta_i``."""
    ctx = mi.BSDFContext()
    si = mi.SurfaceInteraction3f()
    si.wi = mi.Vector3f(*w_out)
    k_in, k_out = mi.Vector3f(*(-w_src)), mi.Vector3f(*w_out)
    e_in, e_out = mi.Vector3f(0.0, -1.0, 0.0), mi.Vector3f(*xy_axis(w_out))
    vals = []
    for start in range(0, len(wavelengths_nm), 4):
        wl = list(wavelengths_nm[start:start + 4])
        si.wavelengths = mi.UnpolarizedSpectrum((wl + wl[-1:] * 4)[:4])
        m = bsdf.eval(ctx, si, mi.Vector3f(*w_src))
        m = mi.mueller.rotate_mueller_basis(m, k_in, mi.mueller.stokes_basis(k_in), e_in,
                                            k_out, mi.mueller.stokes_basis(k_out), e_out)
        vals.append(np.moveaxis(np.array(m), -1, 0)[: len(wl)])
    return S3 @ np.concatenate(vals) @ S3 / w_src[2]


def lobe_pixels(ref):
    x, y, inside, cos_t = pixel_directions(ref["mean"].shape[0])
    m00 = ref["mean"][..., 0, 0, 0]
    lobe = inside & (m00 > LOBE_FRACTION * m00[inside].max())
    return np.stack([x[lobe], y[lobe], cos_t[lobe]], -1), lobe


def table_errors(table, w_src, w_out):
    """The table's standard error and interpolation error at these directions, in the sensor
    frames (:func:`mixed_bound`); NaN where a lookup corner is undefined."""
    pd, th, td = pbrdf.directions_to_rusinkiewicz(w_src, w_out)
    se = pbrdf.table_lookup(table["axes"], table["M_se"], pd, td, th)
    ie = pbrdf.table_lookup(table["axes"], table["M_interp"], pd, td, th)
    return mixed_bound(se), mixed_bound(ie)


def test_layout_loads_and_matches_the_plugin_source(mi, table):
    """The fields, dtypes and shapes of measured_polarized.cpp; Mitsuba loads the file; a
    synthetic table with a different value per node, wavelength and element evaluates in
    Mitsuba as the replica lookup says, after the documented change of frames."""
    f = table["fields"]
    assert set(f) == {"phi_d", "theta_d", "theta_h", "wvls", "M"}
    for k in ("phi_d", "theta_d", "theta_h"):
        assert f[k].dtype == np.float32 and f[k].ndim == 2 and f[k].shape[0] == 1
    assert f["wvls"].dtype == np.uint16 and list(f["wvls"]) == [460, 500, 540, 580, 620]
    assert f["M"].dtype == np.float32 and f["M"].shape == GRID + (5, 4, 4)
    assert table["M_se"].shape == table["M_interp"].shape == f["M"].shape
    assert np.isnan(f["M"][:, -1]).all()  # theta_d = 90 deg: one direction on the horizon
    load_bsdf(mi, table["path"])

    from simcore.export.pbrdf_export import tensor_fields, write_table

    # smooth in every angle, different for every wavelength and element: a + b cos(phi_d) +
    # c theta_d + d theta_h^2 with coefficients in [-1, 1] (M00: a in [2, 3])
    rng = np.random.default_rng(5)
    coef = rng.uniform(-1, 1, (4, 5, 4, 4))
    coef[0, :, 0, 0] = rng.uniform(2, 3, 5)
    pd_, td_, th_ = np.meshgrid(*table["axes"], indexing="ij")
    basis = np.stack([np.ones_like(pd_), np.cos(pd_), td_, th_**2])
    synth = np.einsum("bpdh,bwrc->pdhwrc", basis, coef).astype(np.float32)
    # Mitsuba works in float32: its Rusinkiewicz angles differ from ours by up to ~3e-4 rad (an
    # arccos near 1 in float32), and the synthetic table's slope is at most |b| + |c| + 2|d| pi/2 < 5
    atol = 5.0 * 3e-4
    path = table["path"].with_name("synthetic.pbsdf")
    write_table(path, tensor_fields(synth, GRID, [460, 500, 540, 580, 620]))
    bsdf = load_bsdf(mi, path)
    w_src_all, w_out_all = [], []
    for _ in range(40):  # the source at azimuth 180 deg (simcore's incidence), any exit direction
        b = rng.normal(size=3)
        b[2] = abs(b[2]) + 0.3
        w_src_all.append(source_direction(rng.uniform(0.0, 80.0)))
        w_out_all.append(b / np.linalg.norm(b))
    w_src_all, w_out_all = np.array(w_src_all), np.array(w_out_all)
    pd, th, td = pbrdf.directions_to_rusinkiewicz(w_src_all, w_out_all)
    want = pbrdf.table_lookup(table["axes"], synth.astype(np.float64), pd, td, th)  # plugin frames, Mitsuba's s3
    for i in range(len(w_src_all)):
        got = mitsuba_in_sensor_frames(mi, bsdf, w_src_all[i], w_out_all[i], [460, 500, 540, 580, 620])
        e = pbrdf.plugin_axis(w_src_all[i:i + 1], w_out_all[i:i + 1])
        # the synthetic table holds plugin-frame matrices: take Mitsuba's result back there
        rot = pbrdf.sensor_to_plugin_rotations(w_src_all[i:i + 1], w_out_all[i:i + 1], e)
        back = pbrdf.rotate_mueller((S3 @ got @ S3)[None], *rot)[0]
        assert np.allclose(back, want[i], rtol=0, atol=atol), (i, np.abs(back - want[i]).max())


def compare_with_sensor(mi, table, reference, thetas):
    bsdf = load_bsdf(mi, table["path"])
    wl = list(table["fields"]["wvls"].astype(int))
    rows = []
    for theta in thetas:
        ref = reference[theta]
        w_out, lobe = lobe_pixels(ref)
        w_src = np.broadcast_to(source_direction(theta), w_out.shape)
        se_tab, ie_tab = table_errors(table, w_src, w_out)
        mine = ref["mean"][lobe]   # (n, K, 4, 4)
        se_ref = ref["se"][lobe]
        got = np.stack([mitsuba_in_sensor_frames(mi, bsdf, w_src[i], w_out[i], wl) for i in range(len(w_out))])
        defined = ~np.isnan(se_tab[:, 0, 0, 0])
        rows.append({"theta": theta, "got": got[defined], "ref": mine[defined], "se": np.hypot(se_tab, se_ref)[defined],
                     "interp": ie_tab[defined], "peak": mine[..., 0, 0].max(), "n": int(defined.sum()),
                     "undefined": int((~defined).sum())})
    return rows


def check_eval(mi, table, reference, thetas):
    """Mitsuba's eval / cos theta_o against the sensor: per incidence angle the largest ratio of
    |difference| to its tolerance t * (combined standard error) + interpolation error."""
    rows = compare_with_sensor(mi, table, reference, thetas)
    t = t_quantile(sum(r["got"].size for r in rows))
    out = []
    for r in rows:
        diff = np.abs(r["got"] - r["ref"])
        tol = t * r["se"] + r["interp"]
        ratio = tolerance_ratio(diff, tol)
        worst = np.unravel_index(np.argmax(ratio), ratio.shape)
        # negative control: the same comparison without the change of the sign of s3
        control = tolerance_ratio(S3 @ r["got"] @ S3 - r["ref"], tol).max()
        out.append({"theta_deg": r["theta"], "pixels": r["n"], "undefined_pixels": r["undefined"], "t": t,
                    "control_max_ratio": float(control),
                    "max_ratio": float(ratio.max()), "median_ratio": float(np.median(ratio)),
                    "worst_element": f"M{worst[2]}{worst[3]}", "worst_diff": float(diff[worst]),
                    "worst_tol": float(tol[worst]), "peak_m00": float(r["peak"]),
                    "median_se_rel": float(np.median(r["se"][..., 0, 0]) / r["peak"]),
                    "median_interp_rel": float(np.median(r["interp"][..., 0, 0]) / r["peak"])})
    return out


@pytest.mark.parametrize("thetas", [FILLED_DEG, OTHER_DEG], ids=["filled", "not-filled"])
def test_eval_matches_sensor(mi, table, reference, thetas):
    """Mitsuba's eval / cos theta_o of the table equals simcore's sensor images in the lobe, all
    16 elements and 5 wavelengths, within t * (combined standard error) + interpolation error."""
    for r in check_eval(mi, table, reference, thetas):
        assert r["pixels"] > 50
        assert r["max_ratio"] <= 1.0, r
        assert r["control_max_ratio"] > 1.0, r  # the tolerance rejects the wrong sign of s3


def check_albedo(mi, table, reference):
    """The directional albedo Mitsuba integrates from the table (its own importance sampling,
    light from the incidence direction) equals simcore's energy split (R_single + R_multi) minus
    the reflected energy in directions where the plugin returns 0 (a lookup corner undefined;
    measured on simcore's image), within t * (both standard errors) + the table's interpolation
    error integrated over the lobe."""
    bsdf = load_bsdf(mi, table["path"])
    ctx = mi.BSDFContext(mi.TransportMode.Importance)
    rng = np.random.default_rng(3)
    n = 40000
    t = t_quantile(len(FILLED_DEG + OTHER_DEG))
    out = []
    for theta in FILLED_DEG + OTHER_DEG:
        ref = reference[theta]
        si = mi.SurfaceInteraction3f()
        si.wi = mi.Vector3f(*source_direction(theta))
        si.wavelengths = mi.UnpolarizedSpectrum([540, 540, 540, 540])
        w = np.empty(n)
        for i in range(n):
            _, weight = bsdf.sample(ctx, si, float(rng.random()), mi.Point2f(*rng.random(2)))
            w[i] = np.array(weight)[0, 0, 0]
        albedo_mi, se_mi = w.mean(), w.std(ddof=1) / np.sqrt(n)
        r = ref["mean"].shape[0]
        x, y, inside, cos_t = pixel_directions(r)
        w_out = np.stack([x[inside], y[inside], cos_t[inside]], -1)
        w_src = np.broadcast_to(source_direction(theta), w_out.shape)
        pd, th, td = pbrdf.directions_to_rusinkiewicz(w_src, w_out)
        undefined = np.isnan(pbrdf.table_lookup(table["axes"], table["fields"]["M"][..., 2, 0, 0].astype(np.float64), pd, td, th))
        area = (2.0 / r) ** 2
        loss = ref["mean"][inside][undefined, 2, 0, 0].sum() * area
        interp = np.nansum(pbrdf.table_lookup(table["axes"], table["M_interp"][..., 2, 0, 0], pd, td, th)) * area
        expected = ref["albedo"][2] - loss
        tol = t * np.hypot(se_mi, ref["albedo_se"][2]) + interp
        out.append({"theta_deg": theta, "albedo_mitsuba": float(albedo_mi), "se_mitsuba": float(se_mi),
                    "albedo_simcore": float(ref["albedo"][2]), "se_simcore": float(ref["albedo_se"][2]),
                    "undefined_loss": float(loss), "interp": float(interp), "t": t,
                    "diff": float(albedo_mi - expected), "tol": float(tol), "ratio": float(abs(albedo_mi - expected) / tol)})
    return out


def test_directional_albedo(mi, table, reference):
    """See :func:`check_albedo`."""
    for r in check_albedo(mi, table, reference):
        assert r["ratio"] <= 1.0, r


def check_fresnel(mi, table, reference):
    """M / M00 of the table at theta_h <= THETA_H_MAX equals Mitsuba's Fresnel Mueller matrix
    (``mueller.specular_reflection``, s-axis frame) at theta_d, and simcore's own
    (``mueller_reflect``) in the sign convention of docs/conventions.md, section 9; tolerance:
    the ratio's propagated standard error and interpolation error, plus twice the largest
    multiple-scattering fraction of M00 near the specular direction of the reference runs (the
    part of the table that is not one facet reflection)."""
    theta_h_max = np.radians(0.5)
    axes = table["axes"]
    m = table["fields"]["M"].astype(np.float64)[:, :, axes[2] <= theta_h_max, 2]
    se = table["M_se"][:, :, axes[2] <= theta_h_max, 2]
    ie = table["M_interp"][:, :, axes[2] <= theta_h_max, 2]
    theta_d = np.broadcast_to(axes[1][None, :, None], m.shape[:3])
    ok = ~np.isnan(m[..., 0, 0]) & (theta_d < np.radians(80))
    m, se, ie, theta_d = m[ok], se[ok], ie[ok], theta_d[ok]
    ratio = m / m[:, :1, :1]
    fres = np.stack([np.array(mi.mueller.specular_reflection(float(np.cos(t)), mi.Complex2f(ETA.real, ETA.imag)))
                     for t in theta_d])
    fres /= fres[:, :1, :1]
    ours = fresnel_mueller_matrix(mueller_reflect(np.cos(theta_d), np.full(len(theta_d), ETA)))
    ours = S3 @ (ours / ours[:, :1, :1]) @ S3
    assert np.allclose(ours, fres, atol=1e-6)
    multi = 0.0
    for theta, ref in reference.items():
        x, y, inside, cos_t = pixel_directions(ref["mean"].shape[0])
        spec = np.hypot(x - np.sin(np.radians(theta)), y) < 2.0 * np.sin(theta_h_max) + 2.0 / ref["mean"].shape[0]
        multi = max(multi, float((ref["multi"][spec, 2, 0, 0] / ref["mean"][spec, 2, 0, 0]).max()))
    err = (np.sqrt(se**2 + (ratio * se[:, :1, :1]) ** 2) * t_quantile(ratio.size)
           + ie + np.abs(ratio) * ie[:, :1, :1]) / m[:, :1, :1]
    tol = err + 2.0 * multi
    q = tolerance_ratio(ratio - fres, tol)
    control = tolerance_ratio(ratio - S3 @ fres @ S3, tol).max()  # simcore's sign of s3: must be rejected
    worst = np.unravel_index(np.argmax(q), q.shape)
    return {"nodes": len(ratio), "theta_d_max_deg": float(np.degrees(theta_d.max())), "multi_fraction": multi,
            "max_abs_diff": float(np.abs(ratio - fres).max()), "median_abs_diff": float(np.median(np.abs(ratio - fres))),
            "max_ratio": float(q.max()), "worst_element": f"M{worst[1]}{worst[2]}",
            "worst_theta_d_deg": float(np.degrees(theta_d[worst[0]])), "worst_diff": float(np.abs(ratio - fres)[worst]),
            "worst_tol": float(tol[worst]), "simcore_vs_mitsuba_fresnel": float(np.abs(ours - fres).max()),
            "control_max_ratio": float(control)}


def test_fresnel_near_the_specular_peak(mi, table, reference):
    """See :func:`check_fresnel`."""
    r = check_fresnel(mi, table, reference)
    assert r["nodes"] > 100
    assert r["max_ratio"] <= 1.0, r
    assert r["control_max_ratio"] > 1.0, r


def check_reciprocity(table):
    """``M(phi_d + pi) = Q M(phi_d)^T Q``, ``Q = diag(1, 1, -1, 1)``, in the plugin's frames (the
    same axis for both beams, reversed with them), node by node over the lobe (M00 above 5 % of
    the largest over the nodes with theta_d <= 60 deg), within t * the combined standard error
    plus both interpolation errors."""
    m, se, ie = table["fields"]["M"].astype(np.float64)[..., 2, :, :], table["M_se"][..., 2, :, :], table["M_interp"][..., 2, :, :]
    j = pbrdf.reciprocal_node(GRID[0])
    q = np.diag(pbrdf.RECIPROCITY_Q)
    swapped = q @ np.swapaxes(m[j], -1, -2) @ q
    se2 = np.swapaxes(se[j], -1, -2)
    ie2 = np.swapaxes(ie[j], -1, -2)
    theta_d = table["axes"][1]
    peak = np.nanmax(m[:, theta_d <= np.radians(60), :, 0, 0])
    lobe = (np.nan_to_num(m[..., 0, 0]) > LOBE_FRACTION * peak) & (np.nan_to_num(swapped[..., 0, 0]) > 0)
    lobe &= (theta_d <= np.radians(60))[None, :, None]
    d = np.abs(m - swapped)[lobe]
    tol = t_quantile(d.size) * np.hypot(se, se2)[lobe] + ie[lobe] + ie2[lobe]
    q = tolerance_ratio(d, tol)
    control = tolerance_ratio((m - np.swapaxes(m[j], -1, -2))[lobe], tol).max()  # without Q: must be rejected
    return {"nodes": int(lobe.sum()), "comparisons": int(d.size), "max_ratio": float(q.max()),
            "control_max_ratio": float(control),
            "median_ratio": float(np.median(q)), "max_abs_diff_rel": float(d.max() / peak)}


def test_reciprocity(table):
    """See :func:`check_reciprocity`."""
    r = check_reciprocity(table)
    assert r["nodes"] > 100
    assert r["max_ratio"] <= 1.0, r
    assert r["control_max_ratio"] > 1.0, r
