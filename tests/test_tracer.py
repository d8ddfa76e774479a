"""Tracer invariants: accounting, energy, the paired estimator, determinism."""

import numpy as np
import pytest

from simcore.engine import RunOptions
from simcore.run import run_scene
from simcore.scene import scene_from_dict
from simcore.tracer import TERMINAL


def make_scene(layers, wavelengths=(540,), polarisation="both", sensor=32, mesh=None):
    raw = {"name": "t", "layers": layers, "wavelengths_nm": list(wavelengths), "polarisation": polarisation,
           "sensor": {"resolution": sensor}}
    if mesh:
        raw["mesh"] = mesh
    return scene_from_dict(raw)


def run(scene, theta, photons=40000, seed=1, **kw):
    kw.setdefault("workers", 1)
    return run_scene(scene, RunOptions(theta_deg=theta, photons=photons, seed=seed, **kw))


def total(energy, mode, k=0):
    e = energy[mode]
    return e["R_single"][k] + e["R_multi"][k] + e["T_single"][k] + e["T_multi"][k]


def test_counters_add_up_and_lossless_dielectric_conserves_energy():
    scene = make_scene([{"material": "dielectric", "ior": 1.5, "roughness": 0.5}])
    s = run(scene, 60.0, photons=60000)
    c = s["counters"]
    assert sum(c[k] for k in TERMINAL) == c["launched"]
    assert c["hit"] == c["launched"] - c["missed"]
    lost = (c["lost_sideways"] + c["bounce_capped"] + c["absorbed"] + c["leaked"]) / c["hit"]
    assert lost < 0.005  # periodic patch: nothing leaves sideways
    for mode in ("pol", "nonpol"):
        # the non-polarised weights are R/p or T/(1-p) with p = R except where p is clamped to
        # [0.02, 0.98] (weak internal reflections): the total deviates from 1 only through those
        # rare events; the polarised weights M/p fluctuate more (relative SE ~ 1e-3 here)
        assert total(s["energy"], mode) + lost == pytest.approx(1.0, abs=3e-3)


def test_single_scattering_is_identical_in_both_modes():
    scene = make_scene([{"material": "dielectric", "ior": 1.5, "roughness": 0.1},
                        {"material": "conductor", "metal": "gold", "roughness": 0.3}], wavelengths=(460, 620))
    s = run(scene, 60.0, photons=30000)
    pol, nonpol = s["_images"]["up"]["pol"], s["_images"]["up"]["nonpol"]
    np.testing.assert_allclose(pol[0, :, :, :, 0, 0], nonpol[0], rtol=1e-12, atol=1e-14)
    assert not np.allclose(pol[1, :, :, :, 0, 0], nonpol[1])  # multiple scattering differs
    for k in range(2):
        assert s["energy"]["pol"]["R_single"][k] == pytest.approx(s["energy"]["nonpol"]["R_single"][k], rel=1e-12)


def _mean_se(values):
    v = np.asarray(values)
    return v.mean(axis=0), v.std(axis=0, ddof=1) / np.sqrt(len(v))


def test_index_matched_layer_is_invisible():
    base = make_scene([{"material": "dielectric", "ior": 1.5, "roughness": 0.4}], polarisation="unpolarised",
                      mesh={"seed": 3})
    matched = make_scene([{"material": "dielectric", "ior": 1.0, "roughness": 0.4},
                          {"material": "dielectric", "ior": 1.5, "roughness": 0.4}], polarisation="unpolarised",
                         mesh={"seed": 3})
    keys = ("R_single", "R_multi", "T_single", "T_multi")
    a = [[run(base, 50.0, 20000, seed)["energy"]["nonpol"][k][0] for k in keys] for seed in range(4)]
    b = [[run(matched, 50.0, 20000, seed)["energy"]["nonpol"][k][0] for k in keys] for seed in range(4)]
    (ma, sa), (mb, sb) = _mean_se(a), _mean_se(b)
    # different mesh realisations of the 1.5 interface: allow 4 combined standard errors plus
    # the realisation scatter of a 50-correlation-length patch (~2 % of each term)
    tol = 4 * np.hypot(sa, sb) + 0.02 * ma + 1e-4
    assert np.all(np.abs(ma - mb) <= tol), (ma, mb, tol)


def test_paired_estimator_matches_independent_runs():
    scene = make_scene([{"material": "dielectric", "ior": 1.5, "roughness": 0.2},
                        {"material": "dielectric", "ior": 2.4, "roughness": 0.2}])
    keys = ("R_single", "R_multi", "T_single", "T_multi")
    paired = [run(scene, 60.0, 20000, seed) for seed in range(5)]
    pol_only = [run(scene, 60.0, 20000, 100 + seed, polarisation="polarised") for seed in range(5)]
    nonpol_only = [run(scene, 60.0, 20000, 200 + seed, polarisation="unpolarised") for seed in range(5)]
    for mode, indep in (("pol", pol_only), ("nonpol", nonpol_only)):
        mp_, sp_ = _mean_se([[r["energy"][mode][k][0] for k in keys] for r in paired])
        mi, si = _mean_se([[r["energy"][mode][k][0] for k in keys] for r in indep])
        assert np.all(np.abs(mp_ - mi) <= 4 * np.hypot(sp_, si) + 1e-12), (mode, mp_, mi)
        assert "nonpol" not in indep[0]["energy"] if mode == "pol" else "pol" not in indep[0]["energy"]


@pytest.mark.parametrize("parallel", ["threads", "processes"])
def test_same_seed_same_output_whatever_the_workers(parallel):
    scene = make_scene([{"material": "dielectric", "ior": 1.5, "roughness": 0.3}])
    a = run(scene, 40.0, photons=150000, seed=7, workers=1)
    b = run(scene, 40.0, photons=150000, seed=7, workers=2, parallel=parallel)
    c = run(scene, 40.0, photons=150000, seed=8, workers=1)
    assert b["timing"]["parallel"] == parallel
    np.testing.assert_array_equal(a["_images"]["up"]["pol"], b["_images"]["up"]["pol"])
    np.testing.assert_array_equal(a["_images"]["up"]["nonpol"], b["_images"]["up"]["nonpol"])
    assert a["counters"] == b["counters"] and a["energy"] == b["energy"]
    assert not np.array_equal(a["_images"]["up"]["pol"], c["_images"]["up"]["pol"])


def test_bounce_cap_is_counted():
    scene = make_scene([{"material": "mirror", "roughness": 1.0}], polarisation="unpolarised")
    s = run(scene, 70.0, photons=20000, max_interactions=2)
    c = s["counters"]
    assert c["bounce_capped"] > 0
    assert sum(c[k] for k in TERMINAL) == c["launched"]


def test_mirror_conserves_energy_and_stokes_stay_physical():
    scene = make_scene([{"material": "mirror", "roughness": 0.5}], wavelengths=(540,))
    s = run(scene, 60.0, photons=30000)
    c = s["counters"]
    r = s["energy"]["nonpol"]["R_single"][0] + s["energy"]["nonpol"]["R_multi"][0]
    assert r + c["lost_sideways"] / c["hit"] == pytest.approx(1.0, abs=1e-6)
    pol = s["_images"]["up"]["pol"].sum(axis=0)[..., 0]  # (R, R, K, 4)
    s0 = pol[..., 0]
    assert np.all(s0 + 1e-12 >= np.sqrt(np.sum(pol[..., 1:] ** 2, axis=-1)))


def test_mueller_run_first_column_equals_stokes_run():
    scene = make_scene([{"material": "conductor", "n": 0.5, "k": 2.1, "roughness": 0.4}])
    stokes = run(scene, 50.0, photons=20000, seed=3)
    mueller = run(scene, 50.0, photons=20000, seed=3, mueller=True)
    np.testing.assert_allclose(mueller["_images"]["up"]["pol"][..., :, 0], stokes["_images"]["up"]["pol"][..., :, 0],
                               rtol=1e-10, atol=1e-12)


def test_sparse_rows_add_exactly_like_the_dense_image():
    from simcore.tracer import SparseRows

    rng = np.random.default_rng(3)
    dense = np.zeros((2, 8, 8, 3, 4, 1))
    dense[0, 2, 5] = rng.normal(size=(3, 4, 1))
    dense[1, 7, 0, 1] = rng.normal(size=(4, 1))
    sparse = SparseRows.of(dense)
    assert len(sparse.rows) == 2
    base = rng.normal(size=dense.shape)
    via_sparse = base.copy()
    sparse.add_into(via_sparse)
    assert np.array_equal(via_sparse, base + dense)
    assert np.array_equal(sparse.to_dense(), dense)
