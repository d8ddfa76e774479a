"""The compiled Embree C-API cast against embreex's ``run`` (the reference path)."""

import numpy as np
import pytest

from simcore import embree_c, tracer
from simcore.engine import RunOptions
from simcore.run import run_scene
from simcore.scene import scene_from_dict
from simcore.surfaces.heightfield import HeightfieldSpec
from simcore.surfaces.stack import LayerStack


def two_layer_stack():
    specs = [HeightfieldSpec(alpha_x=a, alpha_y=a, size=60.0, resolution=96, waves=200, seed=s) for a, s in ((0.3, 1), (0.8, 2))]
    return LayerStack(specs)


def rays(stack, n, rng):
    """Random rays through the stack, a fifth of them grazing (|d_z| < 0.02)."""
    half = 0.5 * stack.size
    z_lo, z_hi = stack.interfaces[-1].z_min - 1.0, stack.interfaces[0].z_max + 1.0
    origins = np.column_stack([rng.uniform(-half, half, n), rng.uniform(-half, half, n), rng.uniform(z_lo, z_hi, n)])
    d = rng.normal(size=(n, 3))
    grazing = rng.random(n) < 0.2
    d[grazing, 2] = rng.uniform(-0.02, 0.02, grazing.sum())
    return origins, d / np.linalg.norm(d, axis=1)[:, None]


@pytest.mark.parametrize("packets", [False, True])
@pytest.mark.parametrize("coherent", [False, True])
def test_fast_cast_hits_what_embreex_hits(packets, coherent):
    stack = two_layer_stack()
    origins, d = rays(stack, 200003, np.random.default_rng(5))  # not a multiple of 16: a partial packet
    scene = embree_c.stack_scene(stack)
    n = len(origins)
    prim, geom, bary, tfar = np.empty(n, np.int64), np.empty(n, np.int64), np.empty((n, 2)), np.empty(n)
    order = np.arange(n)
    if coherent:
        embree_c.coherent_order(origins, d, 0.5 * stack.size, order, np.empty(n, np.int64))
        assert np.array_equal(np.sort(order), np.arange(n)) and not np.array_equal(order, np.arange(n))
    if packets:
        embree_c.intersect_packets(scene.intersect16, scene.handle, origins, d, order, prim, geom, bary, tfar,
                                   *embree_c.packet_buffer())
    else:
        embree_c.intersect_rays(scene.intersect1, scene.handle, origins, d, order, prim, geom, bary, tfar,
                                embree_c.rayhit_buffer())
    scene.check("intersect")
    ref = stack.medium_scenes[0][0].run(origins.astype(np.float32), d.astype(np.float32), output=1)
    hit = ref["primID"] >= 0
    assert 0.2 < hit.mean() < 0.9  # both hits and misses are exercised
    assert set(np.unique(geom[hit])) == {0, 1}
    np.testing.assert_array_equal(prim, ref["primID"])
    np.testing.assert_array_equal(geom, ref["geomID"])
    eps32 = np.finfo(np.float32).eps
    np.testing.assert_allclose(tfar[hit], ref["tfar"][hit], rtol=4 * eps32, atol=0)
    np.testing.assert_allclose(bary[hit], np.column_stack([ref["u"], ref["v"]])[hit], rtol=0, atol=4 * eps32)


@pytest.mark.parametrize("n", [0, 1, 2047, 50001])
def test_coherent_order_is_a_stable_sort_by_cell_key(n):
    """The radix sort behind :func:`embree_c.coherent_order` is numpy's stable argsort of its keys."""
    rng = np.random.default_rng(n)
    keys = rng.integers(0, 1 << (2 * embree_c.MORTON_BITS + 1), n)
    keys[: n // 3] = keys[n // 2: n // 2 + n // 3]  # ties: the stable order is then unique
    order = np.empty(n, np.int64)
    embree_c._radix_argsort(keys, 2 * embree_c.MORTON_BITS + 1, order)
    np.testing.assert_array_equal(order, np.argsort(keys, kind="stable"))


def test_device_errors_are_raised():
    scene = embree_c.stack_scene(two_layer_stack())
    scene.check("nothing")  # a fresh scene holds no error
    embree_c.library().rtcNewGeometry(scene.device, 12345)  # no such geometry type
    with pytest.raises(embree_c.EmbreeError, match=r"Embree error RTC_ERROR_\w+ after rtcNewGeometry"):
        scene.check("rtcNewGeometry")


def test_scene_does_not_pickle():
    import pickle

    with pytest.raises(TypeError, match="stays in its process"):
        pickle.dumps(embree_c.stack_scene(two_layer_stack()))


GOLD_UNDER_COAT = [{"material": "dielectric", "ior": 1.5, "roughness": 0.3},
                   {"material": "conductor", "metal": "gold", "roughness": 0.5}]
DARK_CONDUCTOR = [{"material": "conductor", "n": 1.2, "k": 0.05, "roughness": 1.0}]  # R ~ 1 %: Russian roulette
GLASS_SLAB = [{"material": "dielectric", "ior": 1.5, "roughness": 0.8}, {"material": "dielectric", "ior": 2.4, "roughness": 1.5}]


@pytest.mark.parametrize("layers, theta_deg, options, exercised", [
    (GOLD_UNDER_COAT, 55.0, {}, ()),  # 2 dispersive channels
    (DARK_CONDUCTOR, 30.0, {}, ("absorbed",)),
    (GOLD_UNDER_COAT, 55.0, {"mueller": True}, ()),
    (GLASS_SLAB, 85.0, {"lower_sensor": True, "max_interactions": 6}, ("bounce_capped", "sensor_down", "edge_wraps")),
])
@pytest.mark.parametrize("packets", [False, True])
def test_compiled_loop_is_bit_identical_to_the_reference_loop(monkeypatch, layers, theta_deg, options, exercised, packets):
    """The compiled loop (Embree C API) against the Python loop over embreex's ``run``."""
    monkeypatch.setattr(tracer, "PACKET_CASTS", packets)
    scene = scene_from_dict({"name": "t", "layers": layers, "wavelengths_nm": [460, 620], "sensor": {"resolution": 32}})
    out = {}
    for backend in ("embreex", "embree_c"):
        monkeypatch.setattr(tracer, "CAST_BACKEND", backend)
        out[backend] = run_scene(scene, RunOptions(theta_deg=theta_deg, photons=20000, seed=4, workers=1, **options))
    a, b = out["embreex"], out["embree_c"]
    assert a["counters"] == b["counters"] and a["energy"] == b["energy"]
    assert a["diagnostics"] == b["diagnostics"] and a["timing"]["casts"] == b["timing"]["casts"]
    for side in a["_images"]:
        for mode in a["_images"][side]:
            np.testing.assert_array_equal(a["_images"][side][mode], b["_images"][side][mode])
    seen = {**b["counters"], **b["diagnostics"]}
    assert all(seen[key] > 0 for key in exercised), seen


def test_threads_sharing_one_scene_trace_what_one_thread_traces():
    """The compiled loop holds no GIL and keeps its scratch per thread: chunks traced by two
    threads at once on one stack sum to exactly what one thread gives."""
    from concurrent.futures import ThreadPoolExecutor

    from simcore.plan import make_plan
    from simcore.engine import heightfield_specs, trace_setup

    scene = scene_from_dict({"name": "t", "layers": GOLD_UNDER_COAT, "wavelengths_nm": [460, 620],
                             "sensor": {"resolution": 32}, "mesh": {"resolution": [64, 64]}})
    setup = trace_setup(scene, make_plan(scene), RunOptions(theta_deg=40.0))
    stack = LayerStack(heightfield_specs(scene))

    def chunk(c):
        return tracer.trace_chunk(setup, stack, 4000, np.random.default_rng(c))

    alone = [chunk(c) for c in range(4)]
    with ThreadPoolExecutor(2) as pool:
        together = list(pool.map(chunk, range(4)))
    for a, b in zip(alone, together):
        assert a.counters == b.counters
        for side in a.pol:
            np.testing.assert_array_equal(a.pol[side], b.pol[side])
            np.testing.assert_array_equal(a.nonpol[side], b.nonpol[side])
