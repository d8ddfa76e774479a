"""Procedural Beckmann heightfields: the fast grid evaluation and the slope statistics."""

import numpy as np
import pytest

from simcore.surfaces.heightfield import (
    HeightfieldSpec,
    beckmann_heightfield,
    beckmann_heightfield_direct,
    cached_heightfield,
    grid_coordinates,
    heightfield_mesh,
    spec_waves,
    wave_parameters,
)


def test_matrix_product_equals_direct_sum():
    spec = HeightfieldSpec(alpha_x=0.3, alpha_y=0.3, size=50.0, resolution=64, waves=1000, seed=3)
    h = beckmann_heightfield(spec)
    x = grid_coordinates(spec.size, spec.resolution)
    rng = np.random.default_rng(0)
    i, j = rng.integers(0, 64, 50), rng.integers(0, 64, 50)
    np.testing.assert_allclose(h[i, j], beckmann_heightfield_direct(spec, x[i], x[j]), atol=1e-10)


def test_seeded_and_cached(tmp_path):
    spec = HeightfieldSpec(alpha_x=0.2, alpha_y=0.2, size=20.0, resolution=32, seed=11)
    a = cached_heightfield(spec, tmp_path)
    b = cached_heightfield(spec, tmp_path)  # from the cache file
    assert len(list(tmp_path.glob("*.npy"))) == 1
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, beckmann_heightfield(spec))
    other = beckmann_heightfield(HeightfieldSpec(alpha_x=0.2, alpha_y=0.2, size=20.0, resolution=32, seed=12))
    assert not np.allclose(a, other)


@pytest.mark.parametrize("alpha", [(0.1, 0.1), (0.4, 0.4), (0.1, 1.0)])
def test_slope_std_matches_beckmann(alpha):
    """Per-axis slope std is alpha/sqrt(2).

    Two tolerances, both derived: (1) the realised wave set predicts the slope variance
    exactly, sum f^2 / N; across wave sets it scatters with relative standard deviation
    sqrt(Var(r^2 cos^2)/N) / E = sqrt(0.5/N)/0.5 (4.5 % for N = 1000 waves) - allow 4 sigma;
    (2) the grid's finite differences match that prediction up to the patch average
    (20 correlation lengths: a few %) and the discretisation (spacing << 1/alpha).
    """
    ax, ay = alpha
    size = 40.0 / min(ax, ay)
    res = int(8 * size * max(ax, ay) / 2) + 1
    spec = HeightfieldSpec(alpha_x=ax, alpha_y=ay, size=size, resolution=min(res, 1600), seed=5)
    _, fx, fy = spec_waves(spec)
    predicted = np.sqrt([np.sum(fx**2) / spec.waves, np.sum(fy**2) / spec.waves])
    rel_sd = np.sqrt(0.5 / spec.waves) / 0.5 / 2  # std of the std: half the variance's
    np.testing.assert_allclose(predicted, np.array([ax, ay]) / np.sqrt(2), rtol=4 * rel_sd)
    mesh = heightfield_mesh(beckmann_heightfield(spec), spec.size)
    n = mesh.face_normals
    sx, sy = -n[:, 0] / n[:, 2], -n[:, 1] / n[:, 2]
    np.testing.assert_allclose([sx.std(), sy.std()], predicted, rtol=0.08)


def test_facet_normals_follow_beckmann_distribution():
    """Area-weighted facet normals: tan^2(theta_h)/alpha^2 ~ Exp(1) for isotropic Beckmann.

    Projected facet areas are equal on the grid, so the histogram of the grid's facet
    normals is the projected-area distribution D(h) cos(theta_h).  Compared against the
    wave set's own slope variance (see above) so that only the Gaussian shape is tested.
    The patch spans 60 correlation lengths: patch-average fluctuations of the quantiles were
    measured at <= 0.011 over three seeds (0.035 at 20 correlation lengths), tolerance 0.02.
    """
    spec = HeightfieldSpec(alpha_x=0.5, alpha_y=0.5, size=240.0, resolution=512, seed=9)
    _, fx, fy = spec_waves(spec)
    alpha2 = (np.sum(fx**2) + np.sum(fy**2)) / spec.waves  # realised alpha^2
    n = heightfield_mesh(beckmann_heightfield(spec), spec.size).face_normals
    tan2 = (n[:, 0] ** 2 + n[:, 1] ** 2) / n[:, 2] ** 2 / alpha2
    qs = np.linspace(0.05, 0.95, 19)
    empirical = np.quantile(tan2, qs)
    expected = -np.log(1 - qs)  # Exp(1) quantiles: D(h) cos(theta_h) of Beckmann
    np.testing.assert_allclose(np.exp(-empirical), np.exp(-expected), atol=0.02)


def test_mesh_faces_point_up():
    spec = HeightfieldSpec(alpha_x=0.5, alpha_y=0.5, size=10.0, resolution=16, seed=1)
    mesh = heightfield_mesh(beckmann_heightfield(spec), spec.size)
    assert np.all(mesh.face_normals[:, 2] > 0)
    assert mesh.faces.shape == (2 * 15 * 15, 3)


def test_periodic_patch_tiles_seamlessly():
    spec = HeightfieldSpec(alpha_x=0.3, alpha_y=0.3, size=333.0, resolution=128, seed=2)  # 50 corr. lengths
    h = beckmann_heightfield(spec)
    np.testing.assert_allclose(h[0, :], h[-1, :], atol=1e-9)
    np.testing.assert_allclose(h[:, 0], h[:, -1], atol=1e-9)
    _, fx, fy = spec_waves(spec)
    _, gx, gy = wave_parameters(0.3, 0.3, spec.waves, spec.seed)
    step = 2 * np.pi / spec.size
    assert np.all(np.abs(fx - gx) <= step / 2 + 1e-12) and np.all(np.abs(fy - gy) <= step / 2 + 1e-12)
    # rounding adds step^2/12 per axis: 0.07 % of alpha^2 here, far below the 4.5 % realisation scatter
    assert abs(np.sum(fx**2 + fy**2) / np.sum(gx**2 + gy**2) - 1) < 0.005


def test_stack_face_normals_equal_trimesh():
    """The stack's own unit normals (no mesh-sized temporaries) are trimesh's face normals."""
    from simcore.surfaces.stack import unit_face_normals

    spec = HeightfieldSpec(alpha_x=0.8, alpha_y=0.3, size=60.0, resolution=96, seed=5)
    mesh = heightfield_mesh(beckmann_heightfield(spec), spec.size)
    ours = unit_face_normals(np.asarray(mesh.vertices), np.asarray(mesh.faces, dtype=np.int32))
    np.testing.assert_allclose(ours, mesh.face_normals, atol=1e-12)


def test_the_scene_thickness_is_the_clearance_between_interfaces():
    """``thickness`` (scene, height units) separates each interface's lowest point from the highest
    point of the next one down; the default is simcore.scene.DEFAULT_THICKNESS."""
    from simcore.engine import heightfield_specs
    from simcore.scene import DEFAULT_THICKNESS, scene_from_dict
    from simcore.surfaces.stack import LayerStack

    raw = {"layers": [{"material": "dielectric", "ior": 1.5, "roughness": 0.4},
                      {"material": "dielectric", "ior": 1.3, "roughness": 0.4},
                      {"material": "conductor", "n": 0.5, "k": 2.0, "roughness": 0.4}],
           "mesh": {"resolution": 32, "size": 40.0}}
    assert scene_from_dict(raw).thickness == DEFAULT_THICKNESS == 1.0
    for thickness in (0.25, 1.0, 7.5):
        scene = scene_from_dict({**raw, "thickness": thickness})
        stack = LayerStack(heightfield_specs(scene), thickness=scene.thickness)
        top, mid, bottom = stack.interfaces
        assert top.z_min - mid.z_max == pytest.approx(thickness, abs=1e-12)
        assert mid.z_min - bottom.z_max == pytest.approx(thickness, abs=1e-12)
        assert top.z_offset == 0.0  # the top interface stays where it was
