"""simcore.analysis.scatmech_compare: the lobe metrics, their Monte Carlo errors, and the comparison."""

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


@needs_scatmech
def test_reference_image_albedo_and_frame():
    r = 48
    unsh = scm.reference_mueller_image(SILVER_CASE, r, n_sub=3, shadowed=False)
    sh = scm.reference_mueller_image(SILVER_CASE, r, n_sub=3)
    area = (2.0 / r) ** 2
    # directional albedo (docs/scatmech_conventions.md): unshadowed 0.6951, Smith 0.6777
    assert unsh[..., 0, 0].sum() * area == pytest.approx(0.6951, abs=0.004)
    assert sh[..., 0, 0].sum() * area == pytest.approx(0.6777, abs=0.004)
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
    assert set(res["pass"]) == set(scm.TOLERANCES)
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
    """The unshadowed image of an actual mesh integrates to SCATMECH's unshadowed albedo (0.6951)
    up to the realisation's facet statistics (a few per mille)."""
    img = scm.mesh_unshadowed_image(_scene(1), SILVER_CASE, 32, n_azimuth=8)
    assert img.sum() * (2.0 / 32) ** 2 == pytest.approx(0.6951, abs=0.01)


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
