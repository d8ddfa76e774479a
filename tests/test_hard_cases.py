"""Tracer hard cases: degenerate geometries and materials.

Every case runs small simulations and checks the same invariants:

* the run finishes; every launched photon ends in exactly one terminal counter, ``hit =
  launched - missed``, nothing leaks through an opaque interface;
* every number in the sensor images and the energy split is finite;
* every pixel of the polarised images holds a physical Stokes vector
  (``s0 >= sqrt(s1^2 + s2^2 + s3^2)`` within rounding), for each bounce order and their
  sum; for Mueller runs the response to each fully polarised input state is physical;
* energy is bounded by 1 per wavelength.  The estimators' per-photon weights (``M / p`` for
  the polarised one, and ``R / p`` once ``p`` is clamped to ``[P_MIN, 1 - P_MIN]`` for the
  non-polarised one) may exceed 1, so the bound is on the expected total: over several seeds,
  mean <= 1 + 4 standard errors.  Where no weight can exceed 1 (opaque conductors: ``p = 1``)
  the bound is exact.  For lossless dielectric stacks the non-polarised total plus the
  fraction of photons lost sideways or capped closes to 1 (within 4 standard errors).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from simcore.optics.fresnel import fresnel_reflectance
from simcore.plan import make_plan
from simcore.engine import RunOptions, check_counters, energy_split, heightfield_specs, trace_photons, trace_setup
from simcore.run import run_scene
from simcore.scene import scene_from_dict
from simcore.sensor import brdf_images
from simcore.surfaces.stack import LayerStack
from simcore.tracer import COUNTERS, TERMINAL

SEEDS = 8
PHOTONS = 3000  # per seed: 8 x 3000 = 24000 photons per case
KEYS = ("R_single", "R_multi", "T_single", "T_multi")


def dielectric(ior, alpha):
    return {"material": "dielectric", "ior": ior, "roughness": alpha}


def conductor(alpha, **kw):
    return {"material": "conductor", "roughness": alpha, **kw}


def mirror(alpha):
    return {"material": "mirror", "roughness": alpha}


def make_scene(layers, mesh, wavelengths=(540,), polarisation="both", lower=False):
    return scene_from_dict({"name": "hard", "layers": layers, "wavelengths_nm": list(wavelengths),
                            "polarisation": polarisation, "mesh": mesh,
                            "sensor": {"resolution": 32, "lower": lower}})


def run(scene, theta, photons=PHOTONS, seed=1, **kw):
    return run_scene(scene, RunOptions(theta_deg=theta, photons=photons, seed=seed, workers=1, **kw))


def runs(scene, theta, seeds=SEEDS, photons=PHOTONS, **kw):
    return [run(scene, theta, photons, seed, **kw) for seed in range(1, seeds + 1)]


# ------------------------------------------------------------------------ invariants


def check_counters_exact(s, photons=None):
    c = s["counters"]
    assert set(COUNTERS) <= set(c)
    assert all(isinstance(c[k], int) and c[k] >= 0 for k in COUNTERS), c
    assert sum(c[k] for k in TERMINAL) == c["launched"], c
    assert c["hit"] == c["launched"] - c["missed"], c
    if photons is not None:
        assert c["launched"] == photons
    assert c["leaked"] == 0, c  # a float32 round-off let a photon through an opaque interface
    if not s["sensor"]["lower"]:
        assert c["sensor_down"] == 0, c
    assert s["diagnostics"]["max_interactions_seen"] <= s["diagnostics"]["max_interactions"]
    if c["bounce_capped"]:
        assert s["diagnostics"]["max_interactions_seen"] == s["diagnostics"]["max_interactions"]


def check_finite(s):
    for side, entry in s["_images"].items():
        for mode in ("pol", "nonpol"):
            if entry[mode] is not None:
                assert np.all(np.isfinite(entry[mode])), (side, mode)
                if mode == "nonpol":
                    assert np.all(entry[mode] >= 0.0), (side, mode)
    for mode, parts in s["energy"].items():
        for key in KEYS:
            vals = np.asarray(parts[key])
            assert vals.shape == (len(s["wavelengths_nm"]),)
            assert np.all(np.isfinite(vals)) and np.all(vals >= 0.0), (mode, key, vals)


def _assert_physical(stokes, what):
    """``stokes``: (..., 4); s0 >= |s| per entry within rounding."""
    s0 = stokes[..., 0]
    pol = np.sqrt(np.sum(stokes[..., 1:] ** 2, axis=-1))
    scale = max(float(np.max(np.abs(stokes))), 1e-300)
    bad = s0 * (1.0 + 1e-9) + 1e-12 * scale < pol
    if bad.any():
        idx = tuple(np.argwhere(bad)[0])
        raise AssertionError(f"{what}: {int(bad.sum())} non-physical pixel(s), first {idx}: "
                             f"stokes={stokes[idx]}, |s|={pol[idx]:.6g} > s0={s0[idx]:.6g}")


def check_stokes_physical(s):
    for side, entry in s["_images"].items():
        pol = entry["pol"]
        if pol is None:
            continue
        assert pol.ndim == 6 and pol.shape[0] == 2 and pol.shape[4] == 4, pol.shape
        both = pol.sum(axis=0, keepdims=True)
        for name, img in (("single", pol[:1]), ("multi", pol[1:]), ("all", both)):
            m = img.shape[-1]
            if m == 1:
                _assert_physical(img[..., 0], f"{side}/{name}")
            else:  # Mueller images: response to every fully polarised input state
                for j in (1, 2, 3):
                    for sign in (1.0, -1.0):
                        _assert_physical(img[..., :, 0] + sign * img[..., :, j], f"{side}/{name}/input {sign:+g}e{j}")


def check_run(s, photons=None):
    check_counters_exact(s, photons)
    check_counters(s["counters"])
    check_finite(s)
    check_stokes_physical(s)


def totals(s, mode):
    e = s["energy"][mode]
    return np.sum([e[k] for k in KEYS], axis=0)  # (K,)


def mean_se(values):
    v = np.asarray(values, float)
    return v.mean(axis=0), v.std(axis=0, ddof=1) / math.sqrt(len(v))


def check_energy_bounded(summaries, exact=()):
    """Per wavelength and mode: mean total <= 1 + 4 SE (or every total <= 1 for ``exact`` modes)."""
    for mode in summaries[0]["energy"]:
        t = np.array([totals(s, mode) for s in summaries])  # (seeds, K)
        if mode in exact:
            assert np.all(t <= 1.0 + 1e-9), (mode, t)
        m, se = mean_se(t)
        assert np.all(m <= 1.0 + 4.0 * se + 1e-9), (mode, m, se)


def lost_fraction(s):
    c = s["counters"]
    return (c["lost_sideways"] + c["bounce_capped"]) / max(c["hit"], 1)


def check_lossless_closure(summaries, modes=("nonpol",)):
    """Lossless dielectrics: reflected + transmitted + lost (sideways, capped) = 1 in expectation."""
    for mode in modes:
        t = np.array([totals(s, mode) + lost_fraction(s) for s in summaries])
        m, se = mean_se(t)
        assert np.all(np.abs(m - 1.0) <= 4.0 * se + 1e-9), (mode, m, se)


def check_all(summaries, photons=PHOTONS, exact=()):
    for s in summaries:
        check_run(s, photons)
    check_energy_bounded(summaries, exact)


# ------------------------------------------------------------------------ grazing and normal incidence

SMALL = {"resolution": 64, "size": 40}


@pytest.mark.parametrize("layers,wavelengths", [
    ([dielectric(1.5, 0.3)], (540,)),
    ([conductor(0.3, metal="gold")], (460, 620)),
    ([dielectric(1.5, 0.2), conductor(0.3, metal="silver")], (400, 700)),
], ids=["dielectric", "gold", "dielectric-on-silver"])
def test_grazing_incidence_89_9(layers, wavelengths):
    scene = make_scene(layers, SMALL, wavelengths)
    summaries = runs(scene, 89.9)
    check_all(summaries, exact=("pol", "nonpol") if layers[0]["material"] == "conductor" else ())
    c = summaries[0]["counters"]
    assert c["hit"] > 0.5 * c["launched"]  # grazing photons still find the patch
    if layers[0]["material"] == "dielectric" and len(layers) == 1:
        check_lossless_closure(summaries)


@pytest.mark.parametrize("layers", [[dielectric(1.5, 0.3)], [mirror(0.005)]], ids=["dielectric", "smooth-mirror"])
def test_normal_incidence_frame_undefined(layers):
    mesh = SMALL if layers[0]["roughness"] > 0.1 else {"resolution": 128, "size": 2000}
    scene = make_scene(layers, mesh)
    summaries = runs(scene, 0.0)
    check_all(summaries, exact=("pol", "nonpol") if layers[0]["material"] == "mirror" else ())
    if layers[0]["material"] == "mirror":
        # a near-flat mirror at normal incidence: back along the normal, still unpolarised
        for s in summaries:
            img = s["_images"]["up"]["pol"].sum(axis=0)[..., 0, :, 0]  # (R, R, 4)
            tot = img.reshape(-1, 4).sum(axis=0)
            assert tot[0] > 0 and np.all(np.abs(tot[1:]) <= 1e-6 * tot[0]), tot
            assert totals(s, "nonpol")[0] == pytest.approx(1.0 - lost_fraction(s), abs=1e-12)


# ------------------------------------------------------------------------ very smooth and very rough


def test_very_smooth_alpha_0_005_is_a_delta_lobe_with_fresnel_weights():
    theta = 60.0
    scene = make_scene([dielectric(1.5, 0.005)], {"resolution": 128, "size": 2000})
    summaries = runs(scene, theta)
    check_all(summaries)
    check_lossless_closure(summaries, modes=("nonpol", "pol"))
    f_s, f_p = fresnel_reflectance(math.cos(math.radians(theta)), 1.5)
    r_flat = 0.5 * (f_s + f_p)
    r_total, n_hit = 0.0, 0
    for s in summaries:
        e = s["energy"]["nonpol"]
        assert e["R_multi"][0] <= 1e-3 and e["T_multi"][0] <= 1e-3  # no multiple scattering to speak of
        r_total += e["R_single"][0] * s["counters"]["hit"]
        n_hit += s["counters"]["hit"]
        # the polarised lobe carries the flat-interface degree of polarisation (xy frame = s at phi_o = 0)
        img = s["_images"]["up"]["pol"].sum(axis=0)[..., 0, :, 0]  # (R, R, 4)
        tot = img.reshape(-1, 4).sum(axis=0)
        assert tot[1] / tot[0] == pytest.approx((f_s - f_p) / (f_s + f_p), abs=2e-3)
        assert abs(tot[2]) <= 2e-3 * tot[0] and abs(tot[3]) <= 2e-3 * tot[0]
        # ... and sits in the specular pixel and its neighbours
        r = img.shape[0]
        col = int((math.sin(math.radians(theta)) + 1.0) * 0.5 * r)
        row = r // 2
        near = img[max(row - 1, 0):row + 2, max(col - 1, 0):col + 2, 0].sum()
        assert near >= 0.99 * tot[0]
    r_mean = r_total / n_hit
    se = math.sqrt(r_flat * (1 - r_flat) / n_hit)
    assert abs(r_mean - r_flat) <= 4 * se + 1e-3, (r_mean, r_flat, se)


@pytest.mark.parametrize("layers", [[dielectric(1.5, 1.5)], [mirror(1.5)], [conductor(1.5, n=0.2, k=3.0)]],
                         ids=["dielectric", "mirror", "conductor"])
def test_very_rough_alpha_1_5(layers):
    scene = make_scene(layers, {"resolution": 128, "size": 40})
    summaries = runs(scene, 50.0)
    opaque = layers[0]["material"] != "dielectric"
    check_all(summaries, exact=("pol", "nonpol") if opaque else ())
    multi = np.mean([s["energy"]["nonpol"]["R_multi"][0] + s["energy"]["nonpol"]["T_multi"][0] for s in summaries])
    assert multi > 0.01  # a very rough surface scatters multiply
    if layers[0]["material"] == "mirror":
        for s in summaries:  # 100 % reflective: nothing is lost but what leaves sideways or is capped
            assert totals(s, "nonpol")[0] == pytest.approx(1.0 - lost_fraction(s), abs=1e-9)
    if layers[0]["material"] == "dielectric":
        check_lossless_closure(summaries)


# ------------------------------------------------------------------------ index matching


def test_index_matched_single_interface_is_invisible():
    scene = make_scene([dielectric(1.0, 0.4)], SMALL)
    for s in runs(scene, 45.0, seeds=2):
        check_run(s, PHOTONS)
        c = s["counters"]
        assert c["sensor_up"] == 0
        e = s["energy"]
        for mode in ("pol", "nonpol"):
            assert e[mode]["R_single"][0] == 0.0 and e[mode]["R_multi"][0] == 0.0
            assert e[mode]["T_multi"][0] == 0.0  # passing an invisible interface is no facet interaction
            assert e[mode]["T_single"][0] == pytest.approx(1.0 - lost_fraction(s), abs=1e-12)
        assert not np.any(s["_images"]["up"]["pol"])


def test_index_matched_inner_interface():
    scene = make_scene([dielectric(1.5, 0.3), dielectric(1.5, 0.3)], SMALL)
    summaries = runs(scene, 60.0)
    check_all(summaries)
    check_lossless_closure(summaries)


def test_index_matched_conductor_absorbs_everything_without_nan():
    # n = 1, k = 0 below: nothing reflects, and the bottom is opaque: every photon's weight is 0
    scene = make_scene([conductor(0.3, n=1.0, k=0.0)], SMALL)
    for s in runs(scene, 30.0, seeds=2):
        check_run(s, PHOTONS)
        for mode in ("pol", "nonpol"):
            assert np.all(totals(s, mode) == 0.0)


# ------------------------------------------------------------------------ extreme conductors and indices


@pytest.mark.parametrize("n", [0.1, 1.0, 3.0])
@pytest.mark.parametrize("theta", [60.0, 89.9])
def test_k10_conductor(n, theta):
    scene = make_scene([conductor(0.3, n=n, k=10.0)], SMALL)
    summaries = runs(scene, theta, seeds=3)
    check_all(summaries, exact=("pol", "nonpol"))
    for s in summaries:
        assert totals(s, "nonpol")[0] >= 0.5 * (1.0 - lost_fraction(s))  # a good conductor reflects most


@pytest.mark.parametrize("theta", [0.0, 60.0, 89.9])
def test_k10_conductor_mueller_images_physical(theta):
    scene = make_scene([conductor(0.5, n=1.0, k=10.0)], SMALL)
    summaries = runs(scene, theta, seeds=2, mueller=True)
    check_all(summaries, exact=("pol", "nonpol"))
    assert summaries[0]["_images"]["up"]["pol"].shape[-1] == 4


@pytest.mark.parametrize("ior", [0.5, 20.0])
def test_extreme_dielectric_index(ior):
    # ior 0.5: total internal reflection already from air; ior 20: the top of the allowed range
    scene = make_scene([dielectric(ior, 0.3)], SMALL)
    summaries = runs(scene, 60.0)
    check_all(summaries)
    check_lossless_closure(summaries)


# ------------------------------------------------------------------------ coarse and fine meshes


def test_coarse_32_mesh_two_layers():
    scene = make_scene([dielectric(1.5, 0.5), conductor(0.5, metal="gold")], {"resolution": 32, "size": 20},
                       wavelengths=(460, 620))
    summaries = runs(scene, 60.0)
    check_all(summaries)
    assert summaries[0]["mesh"]["resolutions"] == [32, 32]


def test_fine_1536_mesh():
    """A 1536^2 mesh (4.7 M triangles): one mesh and one Embree build, traced with 4 seeds."""
    scene = make_scene([dielectric(1.5, 0.3)], {"resolution": 1536, "size": 400})
    opts = RunOptions(theta_deg=60.0, photons=2500, workers=1)
    plan = make_plan(scene)
    specs = heightfield_specs(scene)
    assert specs[0].resolution == 1536
    stack = LayerStack(specs)
    setup = trace_setup(scene, plan, opts)
    summaries = []
    for seed in range(1, 5):
        sums = trace_photons(specs, setup, opts.photons, seed, 1, opts.chunk_photons, False, stack)
        check_counters(sums.counters)
        n_hit = sums.counters["hit"]
        summaries.append({
            "counters": dict(sums.counters), "energy": energy_split(sums, n_hit, 1), "wavelengths_nm": [540.0],
            "sensor": {"lower": False},
            "diagnostics": {"max_interactions_seen": sums.max_interactions_seen, "max_interactions": opts.max_interactions},
            "_images": brdf_images(sums, n_hit, scene.sensor.resolution, plan.wavelengths_nm, plan.traced_channels),
        })
    check_all(summaries, photons=opts.photons)
    check_lossless_closure(summaries)


# ------------------------------------------------------------------------ 1.0 -> 2.4 -> 1.0 near the critical angle


def test_high_index_slab_near_the_critical_angle():
    """Air -> 2.4 -> air (the bottom medium is index 1 again).  From air at 80 deg the refracted
    ray runs at asin(sin 80 / 2.4) = 24.2 deg, next to the 2.4 -> 1 critical angle of 24.6 deg:
    the rough lower interface sends part of it into total internal reflection."""
    theta_t = math.degrees(math.asin(math.sin(math.radians(80.0)) / 2.4))
    assert abs(theta_t - math.degrees(math.asin(1 / 2.4))) < 1.0
    scene = make_scene([dielectric(2.4, 0.1), dielectric(1.0, 0.1)], {"resolution": 64, "size": 100}, lower=True)
    summaries = runs(scene, 80.0)
    check_all(summaries)
    check_lossless_closure(summaries)
    for s in summaries:
        assert s["_images"]["down"]["pol"] is not None  # the lower sensor was checked, too
        c = s["counters"]
        assert c["sensor_down"] > 0 and c["discarded_down"] == 0
        assert s["energy"]["nonpol"]["T_multi"][0] > 0  # light that came back from the lower interface


# ------------------------------------------------------------------------ long bounce chains


def test_bounce_cap_is_counted_never_silent():
    scene = make_scene([dielectric(2.4, 0.3), dielectric(1.0, 0.3)], {"resolution": 64, "size": 40})
    for cap in (1, 3):
        summaries = runs(scene, 60.0, seeds=2, max_interactions=cap)
        for s in summaries:
            check_run(s, PHOTONS)
            assert s["counters"]["bounce_capped"] > 0
            assert s["diagnostics"]["max_interactions_seen"] == cap
        check_lossless_closure(summaries)  # capped photons are accounted as lost


def test_very_long_bounce_chains_finish():
    """A 2.4 slab over a rough mirror traps light (total internal reflection on top, 100 %
    reflection below): long chains, no absorption; with the largest allowed cap every chain
    still ends, and the counters and energy still add up."""
    scene = make_scene([dielectric(2.4, 0.5), mirror(0.8)], {"resolution": 64, "size": 40})
    summaries = runs(scene, 60.0, seeds=4, max_interactions=100000)
    check_all(summaries)
    longest = max(s["diagnostics"]["max_interactions_seen"] for s in summaries)
    assert longest > 20  # the chains really are long
    # nothing absorbs: every weight either exits upwards or is lost sideways / capped
    for s in summaries:
        assert s["energy"]["nonpol"]["T_single"][0] == 0.0 and s["energy"]["nonpol"]["T_multi"][0] == 0.0
    check_lossless_closure(summaries)


# ------------------------------------------------------------------------ the defensive mixture of the event choice


def test_event_mixture_keeps_the_flat_fresnel_reflectance():
    """beta = 0.5 reflects with (R + 1/2) / 2, weighting by R / p: the expected reflectance stays R."""
    theta = 60.0
    scene = make_scene([dielectric(1.5, 0.005)], {"resolution": 128, "size": 2000})
    summaries = runs(scene, theta, event_mixture=0.5)
    check_all(summaries)
    check_lossless_closure(summaries, modes=("nonpol", "pol"))
    f_s, f_p = fresnel_reflectance(math.cos(math.radians(theta)), 1.5)
    r = np.array([s["energy"]["nonpol"]["R_single"][0] for s in summaries])
    m, se = mean_se(r)
    assert abs(m - 0.5 * (f_s + f_p)) <= 4 * se + 1e-4, (m, 0.5 * (f_s + f_p), se)
    assert all(s["estimator"]["event_mixture"] == 0.5 for s in summaries)


@pytest.mark.parametrize("layers", [
    [dielectric(1.5, 0.7), dielectric(2.4, 0.1)],  # sim03's rough top over a smooth high index
    [dielectric(1.5, 0.2), conductor(0.3, metal="gold")],
], ids=["rough-top-dielectric", "coat-on-gold"])
def test_event_mixture_is_unbiased_for_stacks(layers):
    """Energy split with beta = 0.5 against beta = 0: the same expectation (within 4 combined SE)."""
    scene = make_scene(layers, SMALL, wavelengths=(460, 620))
    plain = runs(scene, 50.0)
    mixed = runs(scene, 50.0, event_mixture=0.5)
    check_all(mixed)
    for mode in ("pol", "nonpol"):
        for key in KEYS:
            a = np.array([s["energy"][mode][key] for s in plain])
            b = np.array([s["energy"][mode][key] for s in mixed])
            (ma, sa), (mb, sb) = mean_se(a), mean_se(b)
            assert np.all(np.abs(ma - mb) <= 4 * np.hypot(sa, sb) + 1e-9), (mode, key, ma, mb, sa, sb)


def test_bad_event_mixture_is_one_clear_error():
    from simcore.errors import InputError

    for bad in (-0.1, 1.0, float("nan"), True):
        with pytest.raises(InputError, match="--event-mixture"):
            RunOptions(theta_deg=30.0, event_mixture=bad).validate()
