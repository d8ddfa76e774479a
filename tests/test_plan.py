"""The effect planner: exact skips change nothing they should not; the approximate skip is safe."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from simcore.engine import RunOptions
from simcore.plan import make_plan
from simcore.run import run_scene
from simcore.scene import load_scene, scene_from_dict

DIELECTRIC_STACK = [{"material": "dielectric", "ior": 1.5, "roughness": 0.2},
                    {"material": "dielectric", "ior": 2.4, "roughness": 0.3}]


def scene(layers=DIELECTRIC_STACK, wavelengths=(450, 550, 650), polarisation="both", lower=False):
    return scene_from_dict({"name": "plan", "layers": layers, "wavelengths_nm": list(wavelengths),
                            "polarisation": polarisation, "sensor": {"resolution": 32, "lower": lower}})


def opts(**kw):
    kw.setdefault("theta_deg", 50.0)
    kw.setdefault("photons", 30000)
    kw.setdefault("workers", 1)
    return RunOptions(**kw)


def test_plan_reports_what_it_skips_and_why():
    plan = make_plan(scene())
    assert plan.traced_channels == 1
    effects = {s.effect: s for s in plan.skipped}
    assert {"spectral channels", "Mueller accumulation", "lower sensor image"} <= set(effects)
    assert all(s.exact and s.reason for s in plan.skipped)
    gold = make_plan(scene([{"material": "conductor", "metal": "gold", "roughness": 0.3}]), mueller=True)
    assert gold.traced_channels == 3 and gold.pol_columns == 4
    assert "inter-layer transport" in {s.effect for s in gold.skipped}
    assert "lower sensor image" in {s.effect for s in gold.skipped}  # opaque bottom
    assert "polarised transport" in {s.effect for s in make_plan(scene(), polarisation="unpolarised").skipped}


def test_spectral_collapse_is_exact():
    sc = scene()
    collapsed = make_plan(sc)
    full = replace(collapsed, traced_channels=3)
    a = run_scene(sc, opts(seed=4), plan=collapsed)
    b = run_scene(sc, opts(seed=4), plan=full)
    for mode in ("pol", "nonpol"):
        np.testing.assert_allclose(a["_images"]["up"][mode], b["_images"]["up"][mode], rtol=1e-12, atol=1e-15)
    assert a["counters"] == b["counters"]


def test_scalar_only_and_stokes_only_runs_follow_the_same_paths():
    sc = scene()
    both = run_scene(sc, opts(seed=5))
    scalar = run_scene(sc, opts(seed=5, polarisation="unpolarised"))
    stokes = run_scene(sc, opts(seed=5, polarisation="polarised"))
    # dielectric weights never fall to the roulette threshold here, so the paths are the same
    assert both["counters"]["absorbed"] == 0
    np.testing.assert_array_equal(both["_images"]["up"]["nonpol"], scalar["_images"]["up"]["nonpol"])
    np.testing.assert_array_equal(both["_images"]["up"]["pol"], stokes["_images"]["up"]["pol"])
    assert scalar["_images"]["up"]["pol"] is None and stokes["_images"]["up"]["nonpol"] is None


def test_lower_sensor_leaves_the_upper_one_unchanged():
    without = run_scene(scene(), opts(seed=6))
    with_lower = run_scene(scene(lower=True), opts(seed=6))
    np.testing.assert_array_equal(without["_images"]["up"]["pol"], with_lower["_images"]["up"]["pol"])
    assert "down" in with_lower["_images"] and "down" not in without["_images"]
    assert with_lower["counters"]["sensor_down"] == without["counters"]["discarded_down"] > 0
    # the transmitted energy split is the same whether or not the image is kept
    assert with_lower["energy"] == without["energy"]


@pytest.mark.slow
# the default campaign resolves max ADM of sim01 and sim16 at 60 deg well above 1 % (8.8 % and
# 3.3 %, reports/summary_by_angle.csv); sim02 there is bounded below it (0.36 %, upper end 0.67 %)
@pytest.mark.parametrize("name,theta", [("sim01", 60.0), ("sim16", 60.0)])
def test_pilot_never_skips_polarisation_where_it_matters(name, theta):
    sc = load_scene(Path(__file__).parent.parent / "configs" / "scenes" / f"{name}.yaml")
    sc = replace(sc, sensor=replace(sc.sensor, resolution=64), wavelengths_nm=sc.wavelengths_nm[:1],
                 mesh=replace(sc.mesh, resolution=(512,) * len(sc.layers)))
    s = run_scene(sc, opts(theta_deg=theta, photons=10000, tolerance=0.01))  # the fast model decides first
    pilot = s["plan"]["pilot"]
    assert pilot["evaluated"] and pilot["decision"] == "keep polarisation", pilot
    assert s["plan"]["polarised"]


def test_pilot_skips_a_scene_without_multiple_scattering():
    # a nearly flat single interface at small incidence: no second bounce, DM = 0 exactly
    sc = scene([{"material": "dielectric", "ior": 1.5, "roughness": 0.02}], wavelengths=(550,))
    s = run_scene(sc, opts(theta_deg=10.0, photons=10000, tolerance=0.01))
    pilot = s["plan"]["pilot"]
    assert pilot["decision"] == "skip polarisation" and pilot["upper_bound"] < 0.01
    assert not s["plan"]["polarised"] and s["_images"]["up"]["pol"] is None
    skip = [k for k in s["plan"]["skipped"] if k["effect"] == "polarised transport"][0]
    assert not skip["exact"] and skip["error_bound"] == pytest.approx(pilot["upper_bound"])
