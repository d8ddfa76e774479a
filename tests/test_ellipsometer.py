"""The virtual ellipsometer (simcore.ellipsometry: the instrument and the runner; paper §4.4)."""

import numpy as np
import pytest
import trimesh

from simcore.ellipsometry.instrument import (
    INPUT_STATES,
    Instrument,
    analyser_readings,
    aop_deg,
    aop_paper_deg,
    compare,
    dolp,
    mueller_from_sensor,
    read_measured_csv,
    stokes_from_readings,
)
from simcore.ellipsometry import DETECTOR_KEY, with_detector, gold_setup, mesh_stack, run_scene_ellipsometer, trace_batches
from simcore.materials import metal_index
from simcore.optics.mueller import fresnel_mueller_matrix, mueller_reflect
from simcore.engine import trace_photons
from simcore.scene import scene_from_dict

GOLD_670 = metal_index("gold", 670.0)


def fresnel_gold(theta_deg):
    c = np.array([np.cos(np.radians(theta_deg))])
    return fresnel_mueller_matrix(mueller_reflect(c, np.array([GOLD_670])))[0]


def gold_scene(alpha, **mesh):
    raw = {"name": f"gold{alpha}", "layers": [{"material": "conductor", "metal": "gold", "roughness": alpha}],
           "wavelengths_nm": [670], "polarisation": "both", "sensor": {"resolution": 32}}
    if mesh:
        raw["mesh"] = mesh
    return scene_from_dict(raw)


# ------------------------------------------------------------------ instrument algebra
def test_analyser_readings_give_back_the_linear_stokes_vector():
    rng = np.random.default_rng(0)
    s = rng.normal(size=(200, 4))
    s[:, 0] = np.linalg.norm(s[:, 1:], axis=1) * rng.uniform(1.0, 3.0, 200)  # physical
    rd = analyser_readings(s)
    assert rd.shape == (200, 4) and np.all(rd >= 0)
    np.testing.assert_allclose(stokes_from_readings(rd), s[:, :3], rtol=1e-12, atol=1e-12)
    # the canonical formulas
    np.testing.assert_allclose(rd[:, 0] - rd[:, 2], s[:, 1], atol=1e-12)
    np.testing.assert_allclose(rd[:, 1] - rd[:, 3], s[:, 2], atol=1e-12)
    np.testing.assert_allclose(rd[:, 0] + rd[:, 2], s[:, 0], atol=1e-12)
    np.testing.assert_allclose(rd[:, 1] + rd[:, 3], s[:, 0], atol=1e-12)
    # S3 is invisible to an analyser without a compensator
    np.testing.assert_allclose(analyser_readings(INPUT_STATES["lcp"]), analyser_readings(INPUT_STATES["rcp"]))


@pytest.mark.parametrize("name, aop, dl", [("lin0", 0.0, 1.0), ("lin45", 45.0, 1.0), ("lin90", 90.0, 1.0),
                                            ("lin135", -45.0, 1.0), ("lcp", None, 0.0), ("rcp", None, 0.0)])
def test_aop_and_dolp_of_the_canonical_states(name, aop, dl):
    s0, s1, s2 = stokes_from_readings(analyser_readings(INPUT_STATES[name]))
    assert dolp(s0, s1, s2) == pytest.approx(dl, abs=1e-12)
    if aop is not None:
        assert aop_deg(s1, s2) == pytest.approx(aop, abs=1e-9)
        assert aop_paper_deg(s1, s2) == pytest.approx(min(abs(aop) % 90, 90 - abs(aop) % 90) if abs(aop) != 45 else 45.0, abs=1e-9)


def test_aop_dolp_of_partial_states_and_the_paper_formula():
    assert aop_deg(0.0, 0.3) == pytest.approx(45.0)
    assert aop_deg(-0.5, 0.0) == aop_deg(-0.5, -0.0) == 90.0  # (-90, 90]
    assert aop_deg(-0.5, -1e-9) == pytest.approx(-90.0, abs=1e-6)
    assert aop_deg(1.0, np.tan(np.radians(60.0))) == pytest.approx(30.0)
    assert aop_paper_deg(1.0, -np.tan(np.radians(60.0))) == pytest.approx(30.0)  # |S2/S1|, folded
    assert dolp(2.0, 0.6, 0.8) == pytest.approx(0.5)
    assert dolp(1.0, 0.0, 0.0) == 0.0  # unpolarised


def test_left_circular_is_scatmech_s3_positive():
    # a polariser at 45 deg then a quarter-wave plate, fast axis along s (exp(-i w t): slow axis x i)
    ex, ey = np.array([1.0, 1.0]) / np.sqrt(2) * np.array([1.0, 1j])
    s = [abs(ex) ** 2 + abs(ey) ** 2, abs(ex) ** 2 - abs(ey) ** 2, 2 * (ex * np.conj(ey)).real, 2 * (np.conj(ex) * ey).imag]
    np.testing.assert_allclose(s, INPUT_STATES["lcp"], atol=1e-12)


def test_instrument_geometry_and_validation():
    ins = Instrument.around_specular(60.0, 20.0, 2.0, acceptance_deg=(1.0, 5.0))
    assert ins.exit_deg[0] == 40.0 and max(ins.exit_deg) <= 84.0 and 60.0 in ins.exit_deg
    np.testing.assert_allclose(np.linalg.norm(ins.directions(), axis=1), 1.0)
    psa = ins.projected_solid_angle()
    assert psa.shape == (2, len(ins.exit_deg))
    with pytest.raises(ValueError, match="acceptance"):
        Instrument(30.0, (30.0,), acceptance_deg=(0.0,))
    with pytest.raises(ValueError, match="exit_deg"):
        Instrument(30.0, (88.0,), acceptance_deg=(5.0,))
    with pytest.raises(ValueError, match="inputs"):
        Instrument(30.0, (30.0,), inputs=("lin30",))


# ------------------------------------------------------------------ the chain, pinned on a mirror
def flat_gold_patch(size=100.0):
    h = size / 2
    return trimesh.Trimesh(vertices=[[-h, -h, 0], [h, -h, 0], [h, h, 0], [-h, h, 0]], faces=[[0, 1, 2], [0, 2, 3]], process=False)


def test_flat_gold_mirror_is_the_fresnel_mueller_matrix_in_the_psps_frame():
    ins = Instrument.around_specular(45.0, 4.0, 2.0, acceptance_deg=(1.0,))
    meas, info = trace_batches(gold_setup(45.0), ins, 3000, 5, stack=mesh_stack(flat_gold_patch(), 100.0, True), batches=3)
    assert info["counters"]["leaked"] == 0
    j = ins.exit_deg.index(45.0)
    ref = fresnel_gold(45.0)
    assert ref[2, 3] != 0  # gold retards: the check sees the S3 handedness
    np.testing.assert_allclose(meas.mueller(0)[j], ref, atol=1e-12)
    np.testing.assert_allclose(np.delete(meas.mueller(0), j, axis=0), 0.0)  # nothing off-specular
    # the response to every input: M S_in, and its AOP/DOLP
    q = meas.quantities(0)
    out = ref @ ins.input_matrix()
    np.testing.assert_allclose(q["s1"][j], out[1], atol=1e-12)
    np.testing.assert_allclose(q["dolp"][j], np.hypot(out[1], out[2]) / out[0], atol=1e-12)


def test_nearly_flat_beckmann_gold_matches_fresnel():
    # alpha = 0.001: facet tilts ~1e-3 rad rotate the frames by ~1e-3
    ins = Instrument(45.0, (45.0,), acceptance_deg=(1.0,))
    meas, info = run_scene_ellipsometer(gold_scene(0.001, resolution=128), ins, 4000, 2, batches=2)
    assert info["counters"]["sensor_up"] == info["counters"]["launched"]
    np.testing.assert_allclose(meas.mueller(0)[0], fresnel_gold(45.0), atol=3e-3)


# ------------------------------------------------------------------ one simulation serves all inputs
def test_one_mueller_run_equals_separate_stokes_runs_per_input():
    """Six inputs from one Mueller run == six Stokes runs launching that input (same seed).

    Paths are sampled without regard to polarisation, so with the same seed the photons, and
    hence the sums, are identical as long as Russian roulette (weights < 0.01) never fires -
    true for a few gold bounces.
    """
    scene = gold_scene(0.3, size=40.0, resolution=96)
    ins = Instrument.around_specular(60.0, 10.0, 5.0, acceptance_deg=(3.0,))
    from dataclasses import replace

    from simcore.plan import make_plan
    from simcore.engine import RunOptions, heightfield_specs, trace_setup
    from simcore.surfaces.stack import LayerStack

    opts = RunOptions(theta_deg=60.0, photons=6000, mueller=True)
    stack = LayerStack(heightfield_specs(scene))
    setup4 = trace_setup(scene, make_plan(scene, "both", True, False), opts)
    s4 = trace_photons(None, with_detector(setup4, ins), 6000, 9, 1, 1 << 13, False, stack=stack)
    assert s4.counters["absorbed"] == 0
    m = s4.pol[DETECTOR_KEY]  # (acc, det, order, K, 4, 4)
    assert m[..., 0, 0].sum() > 0
    for name, s_in in INPUT_STATES.items():
        setup1 = replace(setup4, pol_columns=1, input_stokes=tuple(float(v) for v in s_in))
        s1 = trace_photons(None, with_detector(setup1, ins), 6000, 9, 1, 1 << 13, False, stack=stack)
        assert s1.counters == s4.counters
        np.testing.assert_allclose(s1.pol[DETECTOR_KEY][..., 0], m @ s_in, rtol=1e-10, atol=1e-13)


def test_sensor_pixels_agree_with_direct_binning():
    scene = gold_scene(0.3, size=40.0, resolution=96)
    ins = Instrument(45.0, (35.0, 45.0, 55.0), acceptance_deg=(6.0,))
    from simcore.plan import make_plan
    from simcore.engine import RunOptions, heightfield_specs, trace_setup
    from simcore.sensor import brdf_images
    from simcore.surfaces.stack import LayerStack

    opts = RunOptions(theta_deg=45.0, photons=20000, mueller=True)
    plan = make_plan(scene, "polarised", True, False)
    from dataclasses import replace

    setup = replace(trace_setup(scene, plan, opts), sensor_resolution=256)
    sums = trace_photons(None, with_detector(setup, ins), 20000, 4, 1, 1 << 14, False,
                         stack=LayerStack(heightfield_specs(scene)))
    direct = sums.pol.pop(DETECTOR_KEY).sum(axis=2)[:, :, 0] / sums.counters["hit"]
    sums.pol.pop("ellipsometer_count")
    img = brdf_images(sums, sums.counters["hit"], 256, [670.0], 1)["up"]["pol"].sum(axis=0)
    pixel = mueller_from_sensor(img, ins)[:, :, 0]
    np.testing.assert_allclose(pixel[..., 0, 0], direct[..., 0, 0], rtol=0.08)
    # normalised Mueller elements (what AOP and DOLP depend on) agree more closely
    np.testing.assert_allclose(pixel / pixel[..., :1, :1], direct / direct[..., :1, :1], atol=0.03)


# ------------------------------------------------------------------ measured data
def test_measured_csv_round_trip_and_agreement(tmp_path):
    ins = Instrument.around_specular(45.0, 4.0, 2.0, acceptance_deg=(1.0,))
    meas, _ = trace_batches(gold_setup(45.0), ins, 2000, 5, stack=mesh_stack(flat_gold_patch(), 100.0, True), batches=2)
    sim = meas.table("flat_gold")
    j = sim[(sim.order == "all") & (sim.exit_deg == 45.0)]
    path = tmp_path / "measured.csv"
    lines = ["# synthetic: the simulation's own readings, half of them in an instrument frame measured from p",
             "surface,theta_in_deg,exit_deg,input,I0,I45,I90,I135,angle_origin"]
    for _, r in j.iterrows():
        lines.append(f"flat_gold,45,45,{r.input},{r.I0},{r.I45},{r.I90},{r.I135},s")
        # measured from p: the instrument's 0 deg is our 90 deg
        lines.append(f"flat_gold,45,45,{r.input},{r.I90 * 3},{r.I135 * 3},{r.I0 * 3},{r.I45 * 3},p")
    path.write_text("\n".join(lines) + "\n")
    m = read_measured_csv(path)
    assert len(m) == 12 and set(m.input) == set(INPUT_STATES)
    points, summary = compare(sim, m)
    assert len(points) == 12
    np.testing.assert_allclose(points.aop_diff, 0.0, atol=1e-9)
    np.testing.assert_allclose(points.dolp_diff, 0.0, atol=1e-9)
    assert (summary.n == 2).all()
    bad = tmp_path / "bad.csv"
    bad.write_text("theta_in_deg,exit_deg,input,aop_deg,dolp\n45,45,lin30,0,1\n")
    with pytest.raises(ValueError, match="lin30"):
        read_measured_csv(bad)


def test_detector_binning_reaches_forked_workers():
    """The exit detector travels to worker processes: 1 and 2 workers give the same sums."""
    from simcore.surfaces.sandpaper import SandpaperSpec, sandpaper_mesh

    spec = SandpaperSpec(size_um=80.0, backing_resolution=33, seed=2)
    stack = mesh_stack(sandpaper_mesh(spec), spec.size_um, spec.periodic)
    ins = Instrument.around_specular(45.0, 20.0, 5.0, acceptance_deg=(5.0,))
    one, _ = trace_batches(gold_setup(45.0), ins, 4000, 3, stack=stack, batches=1, workers=1, chunk=1000)
    two, _ = trace_batches(gold_setup(45.0), ins, 4000, 3, stack=stack, batches=1, workers=2, chunk=1000)
    assert one.counts.sum() > 0
    np.testing.assert_array_equal(one.counts, two.counts)
    np.testing.assert_allclose(one.flux, two.flux, rtol=1e-12, atol=1e-15)
