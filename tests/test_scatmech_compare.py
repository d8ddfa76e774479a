"""simcore.analysis.scatmech_compare: the lobe metrics, their Monte Carlo errors, and the comparison.

``test_expected_verdict_per_case`` runs the workflow's four cases on its 16 surface realisations at
1e5 photons each (64 runs, about 25 s on an idle 2-core machine, 45 s under load); ``-s`` prints
each case's metrics and intervals.
"""

import functools
import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest

from needs import require_module
from simcore.analysis import scatmech_compare as scm

REPO = Path(__file__).resolve().parents[1]


def stokes_field(r=24, s1=0.2, s2=0.1):
    """A smooth positive s0 lobe with smooth s1/s0, s2/s0 patterns, (r, r, 4)."""
    c = -1 + (np.arange(r) + 0.5) * 2 / r
    x, y = np.meshgrid(c, -c)
    s0 = np.exp(-((x - 0.3) ** 2 + y**2) / 0.1)
    out = np.zeros((r, r, 4))
    out[..., 0] = s0
    out[..., 1] = s1 * s0 * (1 + x)
    out[..., 2] = s2 * s0 * y
    return out


# ----------------------------------------------------------------------------- pure functions
def test_lobe_mask_threshold():
    m00 = np.array([[0.0, 0.04, 0.05], [0.06, 1.0, 0.5]])
    np.testing.assert_array_equal(scm.lobe_mask(m00, 0.05), [[False, False, False], [True, True, True]])
    with pytest.raises(ValueError):
        scm.lobe_mask(m00, 0.0)
    with pytest.raises(ValueError):
        scm.lobe_mask(np.zeros((2, 2)))


def test_stokes_ratios_and_dolp():
    s = np.array([[2.0, 1.0, -1.0, 0.5], [0.0, 0.0, 0.0, 0.0]])
    r = scm.stokes_ratios(s)
    assert r["s1"][0] == 0.5 and r["s2"][0] == -0.5 and r["s3"][0] == 0.25
    assert r["dolp"][0] == pytest.approx(math.sqrt(0.5))
    assert all(np.isnan(r[k][1]) for k in r)


def test_lobe_metrics_known_answers():
    ref = stokes_field()
    mask = scm.lobe_mask(ref[..., 0])
    zero = scm.lobe_metrics(ref, ref, mask)
    assert all(zero[k] == 0.0 for k in scm.METRICS)
    assert zero["n_pixels"] == mask.sum()
    # a 3 % scale error: rel. L2 = 0.03, polarisation ratios unchanged
    m = scm.lobe_metrics(1.03 * ref, ref, mask)
    assert m["rel_l2_s0"] == pytest.approx(0.03)
    assert m["bias_s0"] == pytest.approx(0.03)
    assert m["rms_s1"] == pytest.approx(0.0, abs=1e-15) and m["rms_s2"] == pytest.approx(0.0, abs=1e-15)
    # an offset of s1/s0 by 0.01 everywhere: RMS 0.01
    sim = ref.copy()
    sim[..., 1] += 0.01 * sim[..., 0]
    m = scm.lobe_metrics(sim, ref, mask)
    assert m["rms_s1"] == pytest.approx(0.01) and m["rel_l2_s0"] == 0.0 and m["rms_s2"] == 0.0
    assert 0 < m["rms_dolp"] <= 0.01 + 1e-12
    # s2 sign flip is seen by rms_s2 and not by DOLP
    sim = ref.copy()
    sim[..., 2] *= -1
    m = scm.lobe_metrics(sim, ref, mask)
    assert m["rms_s2"] > 0.01 and m["rms_dolp"] == pytest.approx(0.0, abs=1e-15)
    with pytest.raises(ValueError):
        scm.lobe_metrics(ref[:-1], ref, mask)


def test_metrics_over_runs_standard_error_and_noise_floor():
    rng = np.random.default_rng(3)
    ref = stokes_field()
    mask = scm.lobe_mask(ref[..., 0])
    sigma, n = 0.02, 8  # 2 % independent relative noise per pixel and run
    runs = [ref * (1 + sigma * rng.standard_normal(ref.shape[:2]))[..., None] for _ in range(n)]
    m = scm.metrics_over_runs(runs, ref, mask)
    assert m["n_runs"] == n
    # pure noise: the metric of the mean equals its noise floor sigma/sqrt(n) (within sampling)
    assert m["rel_l2_s0"]["floor"] == pytest.approx(sigma / math.sqrt(n), rel=0.15)
    assert m["rel_l2_s0"]["value"] == pytest.approx(sigma / math.sqrt(n), rel=0.15)
    assert 0 < m["rel_l2_s0"]["se"] < 0.2 * sigma
    assert len(m["rel_l2_s0"]["per_run"]) == n
    # multiplicative noise on all components leaves the ratios exact
    assert m["rms_s1"]["value"] == pytest.approx(0.0, abs=1e-12)
    # a systematic 5 % error on top stands far above the floor
    biased = scm.metrics_over_runs([1.05 * r for r in runs], ref, mask)
    assert biased["rel_l2_s0"]["value"] == pytest.approx(math.hypot(0.05, sigma / math.sqrt(n)), rel=0.05)
    assert biased["rel_l2_s0"]["value"] > 5 * biased["rel_l2_s0"]["floor"]
    with pytest.raises(ValueError):
        scm.metrics_over_runs(runs[:1], ref, mask)


def test_photon_noise_floor_from_repeated_seeds():
    rng = np.random.default_rng(4)
    ref = stokes_field()
    mask = scm.lobe_mask(ref[..., 0])
    sigma = 0.03
    noisy = lambda: ref * (1 + sigma * rng.standard_normal(ref.shape[:2]))[..., None]  # noqa: E731
    groups = [[noisy() for _ in range(4)]] + [[noisy()] for _ in range(5)]
    floor = scm.photon_noise_floor(groups, ref, mask)
    m = len(groups)
    expected = sigma * math.sqrt(sum(1 / len(g) for g in groups)) / m
    assert floor["rel_l2_s0"] == pytest.approx(expected, rel=0.2)
    assert scm.photon_noise_floor([[noisy()], [noisy()]], ref, mask) == {}


def test_rebin_image_averages_blocks():
    img = np.arange(16.0).reshape(4, 4)
    np.testing.assert_allclose(scm.rebin_image(img, 2), [[2.5, 4.5], [10.5, 12.5]])
    assert scm.rebin_image(img, 1) is img
    with pytest.raises(ValueError):
        scm.rebin_image(img, 3)


def test_s3_statistics_detects_an_odd_pattern():
    rng = np.random.default_rng(5)
    ref = stokes_field()
    r = ref.shape[0]
    c = -1 + (np.arange(r) + 0.5) * 2 / r
    y = np.broadcast_to(-c[:, None], (r, r))
    mask = scm.lobe_mask(ref[..., 0])
    runs, zeros = [], []
    for _ in range(4):
        s = ref.copy()
        s[..., 3] = 0.01 * np.sign(y) * s[..., 0] + 1e-4 * rng.standard_normal((r, r)) * s[..., 0]
        runs.append(s)
        zeros.append(ref.copy())
    out = scm.s3_statistics({"all": runs, "single": zeros}, mask, np.sign(y))
    assert out["all"]["odd_s3_over_s0"] == pytest.approx(0.01, rel=0.02)
    assert out["all"]["odd_s3_over_s0"] > 20 * out["all"]["odd_s3_over_s0_se"]
    assert out["all"]["max_abs_s3_over_s0"] == pytest.approx(0.01, rel=0.1)
    assert out["single"]["max_abs_s3_over_s0"] == 0.0 and out["single"]["odd_s3_over_s0"] == 0.0


def test_shadowing_by_exit_angle():
    r = 16
    theta = np.broadcast_to(np.linspace(0, 89, r)[None, :], (r, r))
    unsh = np.ones((r, r))
    mask = np.ones((r, r), bool)
    runs = [0.9 * unsh, 0.92 * unsh]
    rows = scm.shadowing_by_exit_angle(runs, None, {"model": 0.8 * unsh}, unsh, theta, mask, [0, 45, 90])
    assert [row["band"] for row in rows] == ["0-45", "45-90", "all"]
    for row in rows:
        assert row["tracer"] == pytest.approx(0.91) and row["model"] == pytest.approx(0.8)
        assert row["tracer_se"] == pytest.approx(0.01)
    # the tracer's own unshadowed images cancel its facet distribution
    rows = scm.shadowing_by_exit_angle(runs, [0.9 * unsh, 0.92 * unsh], {}, unsh, theta, mask, [0, 90])
    assert rows[0]["tracer"] == pytest.approx(1.0)


# ----------------------------------------------------------------------------- references
@pytest.fixture
def scatmech():
    return require_module("pySCATMECH")


needs_scatmech = pytest.mark.usefixtures("scatmech")
SILVER_CASE = scm.ScatmechCase("silver400_t40", 0.5 + 2.1j, 0.3, 40.0, 400.0)


@functools.lru_cache(maxsize=None)
def _facet_albedo_by_quadrature(n, alpha, theta_deg, shadowed):
    """Directional albedo of SCATMECH's facet model written out from its closed form
    (docs/scatmech_conventions.md: ``m00 = F D/(4 cos ti cos to)``, Beckmann D, Born & Wolf Fresnel
    amplitudes; shadowed: times ``S(ti) S(to)``, SCATMECH's Smith_Shadow_Function) and integrated
    over facet normals by scipy's adaptive quadrature: independent of SCATMECH and of simcore.
    Silver at 40 deg, alpha 0.3: 0.6951 unshadowed, 0.6777 shadowed."""
    from scipy import integrate

    theta = math.radians(theta_deg)
    st, ct = math.sin(theta), math.cos(theta)

    def fresnel(c):
        cos_t = np.sqrt(1.0 - (1.0 - c * c) / n**2)
        cos_t = -cos_t if cos_t.imag < 0 else cos_t
        rs, rp = (c - n * cos_t) / (c + n * cos_t), (n * c - cos_t) / (n * c + cos_t)
        return 0.5 * (abs(rs) ** 2 + abs(rp) ** 2)

    def shadow(cz):
        if cz >= 1.0:
            return 1.0
        a = cz / math.sqrt(1.0 - cz * cz) / alpha
        lam = 0.5 * (math.exp(-a * a) / (a * math.sqrt(math.pi)) - math.erfc(a))
        return (1.0 - 0.5 * math.erfc(a)) / (1.0 + lam)

    def integrand(phi, th):
        sh, ch = math.sin(th), math.cos(th)
        c = st * sh * math.cos(phi) + ct * ch  # cos of the local angle
        wo_z = 2.0 * c * ch - ct
        if c <= 0.0 or wo_z <= 0.0:
            return 0.0
        d = math.exp(-((sh / ch) ** 2) / alpha**2) / (math.pi * alpha**2 * ch**4)
        g = shadow(ct) * shadow(wo_z) if shadowed else 1.0
        return fresnel(c) * d * g * c / ct * sh  # dw_o = 4 cos(iota) dw_h

    th_max = min(math.atan(6.5 * alpha), 0.5 * math.pi)  # D < 1e-18 of its peak beyond
    value, _ = integrate.dblquad(integrand, 0.0, th_max, 0.0, math.pi, epsabs=1e-7, epsrel=1e-7)
    return 2.0 * value  # symmetric in the facet azimuth


@needs_scatmech
def test_reference_image_albedo_and_frame():
    r = 48
    unsh = scm.reference_mueller_image(SILVER_CASE, r, n_sub=3, shadowed=False)
    sh = scm.reference_mueller_image(SILVER_CASE, r, n_sub=3)
    area = (2.0 / r) ** 2
    # the directional albedos of the closed forms, to the pixel grid's resolution
    c = SILVER_CASE
    albedo_unshadowed, albedo_smith = (_facet_albedo_by_quadrature(c.n_complex, c.alpha, c.theta_deg, shadowed)
                                       for shadowed in (False, True))
    assert unsh[..., 0, 0].sum() * area == pytest.approx(albedo_unshadowed, abs=0.004)
    assert sh[..., 0, 0].sum() * area == pytest.approx(albedo_smith, abs=0.004)
    # xyxy: s2 of unpolarised input is odd in y (positive where y > 0 for this case), s3 = 0
    s = sh[..., :, 0]
    top, bottom = s[: r // 2], s[r // 2:][::-1]
    np.testing.assert_allclose(top[..., 2], -bottom[..., 2], atol=1e-9)
    assert top[..., 2].sum() > 0
    assert np.abs(s[..., 3]).max() < 1e-12 * s[..., 0].max()


@needs_scatmech
def test_reference_matches_analytic_model_away_from_grazing():
    ana = scm.analytic_mueller_image(SILVER_CASE, 32, n_sub=3)
    ref = scm.reference_mueller_image(SILVER_CASE, 32, n_sub=3)
    r = 32
    c = -1 + (np.arange(r) + 0.5) * 2 / r
    rho = np.hypot(*np.meshgrid(c, c))
    inner = rho < 0.8  # theta_o < 53 deg: both shadowing functions ~1
    np.testing.assert_allclose(ana[inner], ref[inner], rtol=0, atol=2e-3 * ref[..., 0, 0].max())


# ----------------------------------------------------------------------------- end to end
def _scene(seed, sensor=16):
    from simcore.scene import scene_from_dict

    return scene_from_dict({"name": "cmp", "layers": [{"material": "conductor", "n": 0.5, "k": 2.1, "roughness": 0.3}],
                            "wavelengths_nm": [400], "polarisation": "polarised", "sensor": {"resolution": sensor},
                            "mesh": {"seed": seed}})


@needs_scatmech
def test_compare_runs_end_to_end(tmp_path):
    from simcore.engine import RunOptions
    from simcore.run import run_scene

    scenes = [_scene(1), _scene(1), _scene(2)]
    runs = [run_scene(s, RunOptions(theta_deg=40.0, photons=8000, seed=seed, workers=1))
            for s, seed in zip(scenes, (1, 2, 3))]
    case = scm.case_from_scene(scenes[0], 40.0, name="silver400_t40")
    assert case.n_complex == 0.5 + 2.1j and case.alpha == 0.3 and case.wavelength_nm == 400.0
    res = scm.compare_runs(case, runs, scenes=scenes, n_sub=2, n_azimuth=4)
    assert res["n_meshes"] == 2 and len(res["runs"]) == 3
    m = res["single_vs_scatmech"]
    for k in scm.METRICS:
        assert set(m[k]) >= {"value", "se", "floor", "photon_floor", "debiased"}
        assert np.isfinite(m[k]["value"])
    assert m["rms_s1"]["value"] < 0.03 and m["rms_s2"]["value"] < 0.03
    assert m["rms_s3"]["value"] == pytest.approx(0.0, abs=1e-12)  # single scattering: no s3
    assert set(res["pass"]) == set(scm.TOLERANCES)  # keys only; the verdicts: test_expected_verdict_per_case
    assert res["s3"]["single"]["max_abs_s3_over_s0"] == pytest.approx(0.0, abs=1e-12)
    assert res["shadowing"][-1]["band"] == "all"
    assert res["shadowing_reference"].startswith("own mesh")
    # serialisable, one table row
    scm.write_json(tmp_path / "c.json", res)
    back = json.loads((tmp_path / "c.json").read_text())
    assert "_images" not in back and back["case"]["name"] == "silver400_t40"
    row = scm.table_row(back)
    assert row["case"] == "silver400_t40" and row["meshes"] == 2 and isinstance(row["pass"], bool)
    # the workflow's Markdown note renders from it
    spec = importlib.util.spec_from_file_location("scatmech_table", REPO / "workflow" / "scripts" / "scatmech_table.py")
    tab = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tab)
    import pandas as pd

    md = tab.markdown(pd.DataFrame([row]), tab.shadowing_rows([back]), [back], "test",
                      {"lobe_fraction": 0.05, "meshes": 2, "photons": 15000, "sensor": 16, "rebin": 1})
    assert "| silver400_t40 |" in md and "Shadowing" in md
    # the same run twice is not an independent estimate
    with pytest.raises(ValueError):
        scm.compare_runs(case, [runs[0], runs[0]])


@needs_scatmech
def test_mesh_unshadowed_image_albedo():
    """The unshadowed image of an actual mesh integrates to the facet model's unshadowed albedo
    (0.6951) up to the realisation's facet statistics (a few per mille)."""
    img = scm.mesh_unshadowed_image(_scene(1), SILVER_CASE, 32, n_azimuth=8)
    c = SILVER_CASE
    albedo = _facet_albedo_by_quadrature(c.n_complex, c.alpha, c.theta_deg, False)
    assert img.sum() * (2.0 / 32) ** 2 == pytest.approx(albedo, abs=0.01)


# ----------------------------------------------------------------------------- the verdicts
#: The workflow's comparison (configs/campaign/default.yaml, section ``scatmech``): its four cases,
#: its surface realisations (mesh.seed = 1..meshes, as workflow/rules/scatmech.smk sets them), its
#: sensor, analysis grid and lobe, at a fifth of its photons per run (one photon seed per mesh).
VERDICT_PHOTONS = 100_000
#: A verdict counts as decided when the metric lies more than Z of the comparison's standard errors
#: (``se``: the scatter between surface realisations) beyond the limit: failed when
#: ``debiased - Z se`` (the comparison's noise-floor-corrected value) exceeds it, passed when
#: ``value + Z se`` (the raw value, which noise only raises) stays below.  Z = 4 with some 25
#: such comparisons in this test keeps the chance that any of them flips by noise below 1e-3.
Z = 4.0
#: The expected verdict of the s0 limit (``rel_l2_s0 <= 0.05``) per case, against SCATMECH's
#: ``Shadowed_Facet_BRDF_Model`` (Smith shadow function) and against SCATMECH's facet Mueller
#: matrices times the height-correlated Beckmann-Smith G2.  "pass"/"fail": decided by the run (Z);
#: "pass side"/"fail side": expected, but too close to the limit to be decided at these counts, so
#: only the run's interval is asserted: it must not decide the opposite verdict.
#:
#: Where the expectation comes from.  A tracer that realised the height-correlated Smith model
#: exactly would score against SCATMECH's Smith function the two references' own difference over
#: the lobe (``_reference_gap``, no Monte Carlo): 0.045 (silver), 0.42 (aluminium: at 80 deg
#: SCATMECH's extra factor 1 - erfc(cot t/alpha)/2 = 0.80 darkens the whole lobe), 0.044 (gold),
#: 0.061 (dielectric); against facet x G2 the difference is 0 by construction.  These are the
#: sides of the undecided cases.  The heightfield realises Smith's masking away from grazing
#: (reports/scatmech_comparison.md, shadowing table: within 1 % for theta_o < 70 deg), hence
#: "pass" against facet x G2 for silver, gold and the dielectric (10-12 SE below the limit on the
#: workflow's meshes at these counts; value + 4 SE stays below it on each of four disjoint sets of
#: 16 meshes, too).  Aluminium at 80 deg is where the heightfield's masking departs from Smith's
#: (same table: 0.935 vs 0.880 for theta_o < 30 deg, 0.704 vs 0.762 at 75-80 deg): against facet x
#: G2 it scores 0.053 +- 0.007 on the workflow's meshes (the campaign's "FAIL", 0.5 SE from the
#: limit) and 0.028-0.037 on three other sets of 16 meshes: not decided.  Against the Smith
#: function only aluminium is decided (0.37 +- 0.013); silver, gold and the dielectric lie within
#: 0.005-0.011 of the limit, where the heightfield's own departure from the Smith model (the facet
#: x G2 column, 0.01-0.02) is as large as the margin: the campaign's FAIL/pass/FAIL for them
#: (0.0566 +- 0.0033, 0.0460 +- 0.0026, 0.0674 +- 0.0037) are 2, 1.5 and 4.7 SE from the limit,
#: and over four disjoint sets of 16 meshes at these counts the values spread over 0.052-0.056,
#: 0.044-0.049 and 0.055-0.070.
EXPECTED_S0 = {
    #  case                 vs SCATMECH Smith   vs SCATMECH facet x G2
    "silver400_t40": ("pass side", "pass"),
    "aluminium450_t80": ("fail", "pass side"),
    "gold670_t60": ("pass side", "pass"),
    "dielectric1.5_t56.3": ("fail side", "pass"),
}
#: RMS of s1/s0 and s2/s0: 0.0000-0.0023 with SE <= 1e-4 in every case (both references share
#: SCATMECH's facet Mueller matrices), decided passes of the 0.03 limit.
EXPECTED_RATIOS = "pass"


def _verdict_settings():
    import yaml

    return yaml.safe_load((REPO / "configs" / "campaign" / "default.yaml").read_text())["scatmech"]


@functools.lru_cache(maxsize=None)
def _verdict_comparison(name):
    """compare_runs of one workflow case: ``meshes`` realisations x VERDICT_PHOTONS photons."""
    import yaml

    from simcore.engine import RunOptions
    from simcore.run import run_scene
    from simcore.scene import scene_from_dict

    cfg = _verdict_settings()
    scene_name, theta = cfg["cases"][name]
    raw = yaml.safe_load((REPO / "configs" / "scenes" / f"{scene_name}.yaml").read_text())
    runs, scenes = [], []
    for m in range(int(cfg["meshes"])):
        scene = scene_from_dict(dict(raw, mesh={"seed": 1 + m}, sensor={"resolution": int(cfg["sensor"])}))
        options = RunOptions(theta_deg=float(theta), photons=VERDICT_PHOTONS, seed=11 + m, workers=1)
        runs.append(run_scene(scene, options))
        scenes.append(scene)
    case = scm.case_from_scene(scenes[0], float(theta), name=name)
    return scm.compare_runs(case, runs, fraction=float(cfg["lobe_fraction"]), n_sub=int(cfg["n_sub"]),
                            rebin=int(cfg["rebin"]))


def _interval(metric):
    """``(debiased - Z se, value + Z se)`` of one metric of compare_runs."""
    v, f, se = metric["value"], metric["floor"], metric["se"]
    return math.sqrt(max(v * v - f * f, 0.0)) - Z * se, v + Z * se


def _reference_gap(result):
    """The lobe metrics of the height-correlated Beckmann-Smith model against SCATMECH's Smith
    model: what a tracer that realised the former exactly would score (no Monte Carlo)."""
    im = result["_images"]
    return scm.lobe_metrics(im["analytic"], im["scatmech"], im["mask"])


def _assert_verdict(expected, metric, limit, label):
    lo, hi = _interval(metric)
    where = (f"{label}: {metric['value']:.4f} +- {metric['se']:.4f} (floor {metric['floor']:.4f}),"
             f" interval [{lo:.4f}, {hi:.4f}], limit {limit}")
    if expected == "pass":
        assert hi < limit, where
    elif expected == "fail":
        assert lo > limit, where
    elif expected == "pass side":
        assert lo <= limit, where  # too close to call: the run must not decide a failure
    elif expected == "fail side":
        assert hi >= limit, where  # too close to call: the run must not decide a pass
    else:
        raise ValueError(expected)


def test_verdict_settings_are_the_workflows_cases():
    assert set(_verdict_settings()["cases"]) == set(EXPECTED_S0)


@needs_scatmech
@pytest.mark.parametrize("name", sorted(EXPECTED_S0))
def test_expected_verdict_per_case(name):
    """The verdict of every workflow case against both references (see ``EXPECTED_S0``)."""
    limit = scm.TOLERANCES["rel_l2_s0"]
    res = _verdict_comparison(name)
    smith, g2 = res["single_vs_scatmech"], res["single_vs_scatmech_facet_x_g2hc"]
    expect_smith, expect_g2 = EXPECTED_S0[name]
    gap = _reference_gap(res)
    (s_lo, s_hi), (g_lo, g_hi) = _interval(smith["rel_l2_s0"]), _interval(g2["rel_l2_s0"])
    print(f"\n{name}, rel. L2 s0 over {smith['n_pixels']} cells: vs SCATMECH Smith {smith['rel_l2_s0']['value']:.4f}"
          f" +- {smith['rel_l2_s0']['se']:.4f}, interval [{s_lo:.4f}, {s_hi:.4f}] (the references' own"
          f" difference {gap['rel_l2_s0']:.4f}); vs facet x G2 {g2['rel_l2_s0']['value']:.4f}"
          f" +- {g2['rel_l2_s0']['se']:.4f}, interval [{g_lo:.4f}, {g_hi:.4f}]")
    # the references' own verdict, exact: the side of the undecided cases
    assert (gap["rel_l2_s0"] <= limit) == expect_smith.startswith("pass"), gap
    assert gap["rms_s1"] < scm.TOLERANCES["rms_s1"] and gap["rms_s2"] < scm.TOLERANCES["rms_s2"], gap
    # the run's verdicts
    _assert_verdict(expect_smith, smith["rel_l2_s0"], limit, f"{name} vs SCATMECH Smith")
    _assert_verdict(expect_g2, g2["rel_l2_s0"], limit, f"{name} vs SCATMECH facet x G2")
    for key in ("rms_s1", "rms_s2"):
        for label, m in (("SCATMECH Smith", smith), ("SCATMECH facet x G2", g2)):
            _assert_verdict(EXPECTED_RATIOS, m[key], scm.TOLERANCES[key], f"{name} {key} vs {label}")
    # the comparison's own pass/fail agrees wherever the verdict is decided
    row = scm.table_row(res)
    assert res["pass"]["rms_s1"] and res["pass"]["rms_s2"]
    if expect_smith in ("pass", "fail"):
        assert res["pass"]["rel_l2_s0"] == (expect_smith == "pass") == res["passed"] == row["pass"]
    if expect_g2 in ("pass", "fail"):
        assert row["pass_vs_scatmech_facet_x_g2hc"] == (expect_g2 == "pass")
    if expect_smith == "fail" and expect_g2 != "fail":
        # the shadow function is what fails: the metric drops decidedly with the Smith G2
        assert _interval(g2["rel_l2_s0"])[1] < _interval(smith["rel_l2_s0"])[0]


def test_case_from_scene_rejects_what_scatmech_cannot_model():
    from simcore.scene import scene_from_dict

    two = scene_from_dict({"layers": [{"material": "dielectric", "ior": 1.5, "roughness": 0.1},
                                      {"material": "conductor", "metal": "gold", "roughness": 0.1}], "wavelengths_nm": [670]})
    with pytest.raises(ValueError):
        scm.case_from_scene(two, 40.0)
    aniso = scene_from_dict({"layers": [{"material": "conductor", "n": 0.5, "k": 2.1, "roughness": [0.1, 0.3]}]})
    with pytest.raises(ValueError):
        scm.case_from_scene(aniso, 40.0)
    gold = scene_from_dict({"layers": [{"material": "conductor", "metal": "gold", "roughness": 0.2}], "wavelengths_nm": [670]})
    c = scm.case_from_scene(gold, 60.0)
    assert c.n_complex.real == pytest.approx(0.1111, abs=1e-3) and c.n_complex.imag == pytest.approx(3.9995, abs=1e-3)


def test_workflow_scene_files_are_valid():
    from simcore.scene import load_scene

    files = sorted((REPO / "configs" / "scenes").glob("scatmech_*.yaml"))
    assert len(files) >= 4
    for f in files:
        s = load_scene(f)
        assert len(s.layers) == 1 and len(s.wavelengths_nm) == 1 and s.polarisation == "polarised"
