"""The position-free Smith walk (``--model smith``): against the Smith model's exact single
scattering, against Heitz et al.'s released random walk, its invariants and hard cases, and its
place in the engine and the command line.

Tolerances are ``Z`` standard errors of the compared estimates (per-photon weights: the sample
standard deviation over photons / sqrt(n); combined with the reference's own standard error);
the reference quadrature is exact to < 1e-6.  ``Z = 4`` rather than 3: this file makes about 100
such comparisons, and 4 standard errors keep the chance that any of them fails by chance below
1 % (Bonferroni: 100 x 6.3e-5), where 3 would let one in ten runs fail.  At high photon counts
every compared entry agrees within 3 standard errors (studies/smith_validation.py).
"""

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from simcore import cli, smith
from simcore.engine import RunOptions, simulate
from simcore.errors import InputError
from simcore.materials import MIRROR_ETA
from simcore.plan import make_plan
from simcore.reference.microfacet import directional_albedo
from simcore.run import run_scene
from simcore.scene import scene_from_dict
from simcore.tracer import EXIT_DOWN, EXIT_UP, TERMINAL, TraceSetup

REFERENCE = Path(__file__).resolve().parents[1] / "reference_data" / "heitz2016_random_walk.csv"
Z = 4.0
GOLD_540 = complex(0.42, 2.35)  # a conductor index (gold near 540 nm); any complex index serves


walks = smith.stack_walks
fraction = smith.exit_fraction


def interface_setup(etas, theta_deg, random_azimuth=True):
    """The TraceSetup of a sensor run: vacuum over the media ``etas``, one channel."""
    media = np.array([[1.0 + 0j]] + [[complex(e)] for e in etas])
    return TraceSetup(theta_deg=theta_deg, n_channels=1, media_index=media, opaque=np.zeros(len(etas), bool),
                      pol_columns=1, nonpol=True, random_azimuth=random_azimuth, lower_sensor=True, sensor_resolution=16)


# ----------------------------------------------------------------------------- single scattering
@pytest.mark.parametrize("eta", [GOLD_540, 1.5], ids=["conductor", "dielectric"])
@pytest.mark.parametrize("alpha", [0.1, 0.5, 1.0])
@pytest.mark.parametrize("theta_deg", [0.0, 45.0, 85.0])
def test_single_scattering_albedo_matches_the_quadrature(eta, alpha, theta_deg):
    seed = 1 + int(theta_deg) + int(100 * alpha)
    w = walks([eta], [alpha], theta_deg, 60000, seed)
    kinds = ["reflect"] + (["transmit"] if complex(eta).imag == 0 else [])
    for kind in kinds:
        mean, se = fraction(w, EXIT_UP if kind == "reflect" else EXIT_DOWN, [1])
        exact = directional_albedo(theta_deg, eta, alpha, kind=kind)
        assert abs(mean - exact) < Z * se + 1e-6, (kind, mean, se, exact)


@pytest.mark.parametrize("alpha_x, alpha_y", [(0.1, 1.0), (1.0, 0.1)])
def test_anisotropic_single_scattering_matches_the_quadrature(alpha_x, alpha_y):
    # alpha_x, alpha_y lie along the world axes, the incidence plane is xz (no azimuth randomisation)
    w = walks([MIRROR_ETA], [(alpha_x, alpha_y)], 60.0, 60000, seed=7, random_azimuth=False)
    mean, se = fraction(w, EXIT_UP, [1])
    exact = directional_albedo(60.0, MIRROR_ETA, alpha_x, alpha_y)
    assert abs(mean - exact) < Z * se + 1e-6, (mean, se, exact)


# ----------------------------------------------------------------------------- multiple scattering
def heitz_rows():
    with open(REFERENCE) as f:
        return list(csv.DictReader(f))


def test_reference_table_is_complete():
    rows = heitz_rows()
    assert len(rows) == 30 and {r["order"] for r in rows} == {"1", "2", "3+"}
    assert {r["material"] for r in rows} == {"conductor_f1", "dielectric"}


@pytest.mark.parametrize("case", sorted({(r["material"], r["alpha"], r["theta_deg"], r["eta"]) for r in heitz_rows()}))
def test_scattering_orders_match_heitz_released_random_walk(case):
    material, alpha, theta_deg, eta = case
    rows = [r for r in heitz_rows() if (r["material"], r["alpha"], r["theta_deg"], r["eta"]) == case]
    eta = MIRROR_ETA if material == "conductor_f1" else float(eta)
    w = walks([eta], [float(alpha)], float(theta_deg), 150000, seed=11)
    for row in rows:
        orders = [1] if row["order"] == "1" else [2] if row["order"] == "2" else [3]
        for side, key in ((EXIT_UP, "R"), (EXIT_DOWN, "T")):
            mean, se = fraction(w, side, orders)
            ref, ref_se = float(row[key]), float(row[key + "_se"])
            assert abs(mean - ref) < Z * math.hypot(se, ref_se) + 1e-6, (row, key, mean, se)


# ----------------------------------------------------------------------------- invariants
def total_weight(w, mode="nonpol"):
    weight = w.nonpol[:, 0] if mode == "nonpol" else w.pol[:, 0, 0, 0]
    x = np.where(w.exit_side > 0, weight, 0.0)
    return x.mean(), x.std(ddof=1) / math.sqrt(len(x))


@pytest.mark.parametrize("etas, alphas, theta_deg", [
    ([1.5], [0.5], 60.0),
    ([1.3, 1.5, 1.8], [0.1, 0.3, 0.6], 30.0),  # a sim16-like stack of three dielectrics
    ([1.5, 1.0], [0.3, 0.8], 70.0),  # a slab: total internal reflection at its lower face
    ([2.4], [1.0], 89.0),  # grazing, very rough
])
def test_non_absorbing_stacks_conserve_energy(etas, alphas, theta_deg):
    w = walks(etas, alphas, theta_deg, 40000, seed=5)
    ended = w.tally[smith.T_UP] + w.tally[smith.T_DOWN] + w.tally[smith.T_ABSORBED] + w.tally[smith.T_CAPPED]
    assert ended == 40000 and w.tally[smith.T_LEAKED] == 0
    for mode in ("nonpol", "pol"):
        mean, se = total_weight(w, mode)
        # the weights are exactly 1 but for clamped reflection probabilities and Russian roulette
        assert abs(mean - 1.0) < Z * se + 1e-12, (mode, mean, se)


def test_mirror_reflects_everything_and_caps_are_counted():
    w = walks([MIRROR_ETA], [1.0], 85.0, 20000, seed=3, max_interactions=2)
    capped = w.tally[smith.T_CAPPED]
    assert capped > 0 and w.tally[smith.T_UP] + capped == 20000
    up = w.exit_side == EXIT_UP
    assert np.all(w.exit_nint[up] <= 2) and np.all(w.exit_nint[~up] == 2)
    np.testing.assert_allclose(w.nonpol[up, 0], 1.0, atol=1e-9)  # the mirror's F is 1 to ~1e-12


def test_single_reflection_carries_the_non_polarised_intensity_as_s0():
    w = walks([1.5, GOLD_540], [0.3, 0.2], 60.0, 20000, seed=4, channels=2)
    single = (w.exit_side == EXIT_UP) & (w.exit_nint == 1)
    assert single.sum() > 100
    np.testing.assert_allclose(w.pol[single, :, 0, 0], w.nonpol[single], rtol=1e-12)
    multi = (w.exit_side == EXIT_UP) & (w.exit_nint > 1)
    assert not np.allclose(w.pol[multi, :, 0, 0], w.nonpol[multi])  # polarisation matters beyond one event


def degree_of_polarisation(theta_deg, alpha, n, seed):
    """Of the singly reflected light of a dielectric (1.5), summed over the sensor (xy frame)."""
    setup = interface_setup([1.5], theta_deg, random_azimuth=False)
    out = smith.trace_chunk(setup, smith.SmithStack(np.array([[alpha, alpha]])), n, np.random.default_rng(seed))
    s = out.pol["up"][0].sum(axis=(0, 1))[0, :, 0]  # single scattering, summed over the pixels: (4,)
    return math.sqrt(s[1] ** 2 + s[2] ** 2 + s[3] ** 2) / s[0]


def test_brewster_reflection_is_s_polarised():
    theta_b = math.degrees(math.atan(1.5))
    w = walks([1.5], [0.05], theta_b, 40000, seed=2, random_azimuth=False)
    mean, se = fraction(w, EXIT_UP, [1])
    exact = directional_albedo(theta_b, 1.5, 0.05)
    assert abs(mean - exact) < Z * se + 1e-6, (mean, se, exact)
    # p is hardly reflected near Brewster's angle: nearly pure s; at 20 degrees R_p / R_s ~ 0.7
    assert degree_of_polarisation(theta_b, 0.05, 40000, 2) > 0.95
    assert degree_of_polarisation(20.0, 0.05, 40000, 2) < 0.5


def test_index_matched_interface_is_invisible():
    one = walks([1.5], [0.3], 50.0, 20000, seed=9)
    one = (one.exit_side.copy(), one.exit_nint.copy(), one.exit_d.copy(), one.nonpol.copy(), one.pol.copy())
    two = walks([1.5, 1.5], [0.3, 0.7], 50.0, 20000, seed=9)
    for a, b in zip(one, (two.exit_side, two.exit_nint, two.exit_d, two.nonpol, two.pol)):
        np.testing.assert_array_equal(a, b)


# ----------------------------------------------------------------------------- engine and CLI
def make_scene(layers, wavelengths=(540,), sensor=16):
    return scene_from_dict({"name": "t", "layers": layers, "wavelengths_nm": list(wavelengths),
                            "sensor": {"resolution": sensor}})


COAT_ON_GOLD = [{"material": "dielectric", "ior": 1.5, "roughness": 0.2},
                {"material": "conductor", "metal": "gold", "roughness": 0.3}]


def test_model_is_validated():
    with pytest.raises(InputError, match="--model"):
        RunOptions(theta_deg=30.0, model="mesh").validate()


def test_engine_runs_the_smith_walk_without_a_mesh_and_records_the_model():
    scene = make_scene(COAT_ON_GOLD, wavelengths=(460, 620))
    plan = make_plan(scene, None, False, None)
    runs = [simulate(scene, plan, RunOptions(theta_deg=45.0, photons=12000, seed=2, workers=workers, chunk_photons=3000,
                                             model="smith", batch_images=True)) for workers in (1, 2)]
    s = runs[0].summary
    assert s["model"] == "smith" and s["mesh"] is None and s["timing"]["mesh_s"] == 0.0
    assert sum(s["counters"][k] for k in TERMINAL) == s["counters"]["launched"] == 12000
    assert s["counters"]["missed"] == 0 and s["counters"]["lost_sideways"] == 0
    assert len(runs[0].sums.batches) == 4
    # seeded per chunk: the same result whatever the workers
    assert runs[0].summary["energy"] == runs[1].summary["energy"]
    for side in runs[0].images:
        for mode, img in runs[0].images[side].items():
            if img is not None:
                np.testing.assert_array_equal(img, runs[1].images[side][mode])


def test_cli_writes_the_heightfield_tracers_files(tmp_path):
    scene_file = tmp_path / "coat.yaml"
    scene_file.write_text(json.dumps({"name": "coat", "layers": COAT_ON_GOLD, "wavelengths_nm": [540],
                                      "sensor": {"resolution": 16}}))
    out = tmp_path / "run"
    assert cli.main(["run", str(scene_file), "--theta", "30", "--photons", "5000", "--model", "smith", "--workers", "1",
                     "--batch-images", "--out", str(out)]) == 0
    assert {p.name for p in out.iterdir()} >= {"sensor.exr", "summary.json", "batches.npz"}
    summary = json.loads((out / "summary.json").read_text())
    assert summary["model"] == "smith"
    assert cli.main(["run", str(scene_file), "--theta", "30", "--model", "nope", "--out", str(tmp_path / "bad")]) == 2
    assert not (tmp_path / "bad" / "summary.json").exists()


def test_heightfield_runs_record_their_model():
    scene = make_scene([{"material": "dielectric", "ior": 1.5, "roughness": 0.5}])
    s = run_scene(scene, RunOptions(theta_deg=30.0, photons=2000, workers=1))
    assert s["model"] == "heightfield" and s["mesh"] is not None


def test_mueller_run_first_column_equals_stokes_run_and_lower_sensor_is_recorded():
    scene = make_scene(COAT_ON_GOLD[:1] + [{"material": "dielectric", "ior": 2.4, "roughness": 0.5}])
    runs = [run_scene(scene, RunOptions(theta_deg=50.0, photons=8000, seed=3, workers=1, model="smith", mueller=m,
                                        lower_sensor=True)) for m in (False, True)]
    stokes, mueller = (r["_images"] for r in runs)
    np.testing.assert_allclose(mueller["up"]["pol"][..., :, 0], stokes["up"]["pol"][..., :, 0], rtol=1e-10, atol=1e-12)
    e = runs[0]["energy"]["nonpol"]
    assert e["T_single"][0] + e["T_multi"][0] > 0.5 and "down" in stokes
