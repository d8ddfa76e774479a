"""The procedural P1200 sandpaper (simcore.surfaces.sandpaper; paper §4.3.2)."""

from pathlib import Path

import numpy as np
import pytest

from simcore.surfaces.sandpaper import (
    P1200_DS50_TOL_UM,
    P1200_DS50_UM,
    SandpaperSpec,
    closed_volume,
    load_spec,
    place_crystals,
    polyhedron_from_halfspaces,
    sandpaper_mesh,
    spec_from_dict,
    surface_stats,
)

REPO = Path(__file__).resolve().parents[1]
SMALL = SandpaperSpec(size_um=120.0, backing_resolution=97, seed=3)


@pytest.fixture(scope="module")
def default_mesh():
    return sandpaper_mesh(SandpaperSpec())


def test_deterministic_for_a_seed():
    a, b = sandpaper_mesh(SMALL), sandpaper_mesh(SMALL)
    np.testing.assert_array_equal(a.vertices, b.vertices)
    np.testing.assert_array_equal(a.faces, b.faces)
    c = sandpaper_mesh(SandpaperSpec(size_um=120.0, backing_resolution=97, seed=4))
    assert len(c.faces) != len(a.faces) or not np.allclose(c.vertices[: len(a.vertices)], a.vertices)


def test_polyhedron_from_halfspaces_cube():
    n = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    v, f, lab = polyhedron_from_halfspaces(n, np.ones(6))
    assert len(v) == 8 and len(f) == 12
    assert closed_volume(v, f) == pytest.approx(8.0, rel=1e-12)
    normals = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    centroids = v[f].mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", normals, centroids) > 0)  # wound outwards


def test_normals_point_out_of_the_solid_into_the_air(default_mesh):
    mesh = default_mesh
    md = mesh.metadata["sandpaper"]
    src = md["face_source"]
    normals = np.asarray(mesh.face_normals)
    assert np.all(np.isfinite(normals)) and np.allclose(np.linalg.norm(normals, axis=1), 1.0)
    assert np.all(normals[src == -1][:, 2] > 0.9)  # the glossy backing faces up
    crystals = place_crystals(SandpaperSpec())
    assert len(crystals) == md["crystals"]
    interior = np.array([c.vertices.mean(axis=0) for c in crystals])  # inside each convex crystal
    sel = src >= 0
    centroids = np.asarray(mesh.triangles_center)[sel]
    d = centroids - interior[src[sel]]
    d[:, :2] = (d[:, :2] + SandpaperSpec().size_um / 2) % SandpaperSpec().size_um - SandpaperSpec().size_um / 2  # periodic copies
    out = np.einsum("ij,ij->i", d, normals[sel])
    assert np.all(out > 0)
    # every face seen from above is hit on its outer side
    stats = surface_stats(mesh, resolution=200)
    assert stats["upward_fraction"] == 1.0


def test_covers_the_patch_and_tiles_periodically(default_mesh):
    mesh, spec = default_mesh, SandpaperSpec()
    half = spec.size_um / 2
    v = np.asarray(mesh.vertices)
    np.testing.assert_allclose(v[:, :2].min(axis=0), -half, atol=1e-9)
    np.testing.assert_allclose(v[:, :2].max(axis=0), half, atol=1e-9)
    assert np.all(np.abs(v[:, :2]) <= half + 1e-9)
    stats = surface_stats(mesh, resolution=200)
    assert stats["hit_fraction"] == 1.0
    # closed coat: 90 % nominal; seen from above ~88 % (crystal parts under the resin hide)
    assert 0.8 <= stats["covered_fraction"] <= 0.95
    # periodic: what the mesh has on the edge x = +L/2 it has on x = -L/2 (and likewise in y)
    for axis in (0, 1):
        other = 1 - axis
        for lo_hi in ((-half, half),):
            a = v[np.abs(v[:, axis] - lo_hi[0]) < 1e-9][:, [other, 2]]
            b = v[np.abs(v[:, axis] - lo_hi[1]) < 1e-9][:, [other, 2]]
            ka = {tuple(r) for r in np.round(a, 5)}
            kb = {tuple(r) for r in np.round(b, 5)}
            assert len(ka) > spec.backing_resolution  # crystals are cut by the edge too
            assert ka == kb


def test_grain_size_honours_fepa_p1200():
    spec = SandpaperSpec()
    assert spec.grain_median_um == P1200_DS50_UM == 15.3
    crystals = place_crystals(spec)
    grains = np.array([c.grain_um for c in crystals])
    # each crystal's volume-equivalent diameter is the grain size drawn for it
    for c in crystals[:40]:
        v, f, _ = polyhedron_from_halfspaces(c.normals, c.offsets)
        d = (6.0 * closed_volume(v, f) / np.pi) ** (1.0 / 3.0)
        assert d == pytest.approx(c.grain_um, rel=1e-9)
    assert len(crystals) > 150
    assert abs(np.median(grains) - P1200_DS50_UM) <= P1200_DS50_TOL_UM  # FEPA tolerance
    lo, hi = P1200_DS50_UM * np.exp(-3 * spec.grain_sigma_ln), P1200_DS50_UM * np.exp(3 * spec.grain_sigma_ln)
    assert grains.min() >= lo - 1e-9 and grains.max() <= hi + 1e-9
    # the crystals stand on the backing, partly embedded
    emb = np.array([c.embed for c in crystals])
    assert emb.min() >= 0.3 and emb.max() <= 0.5


def test_no_photon_leaks_through_the_sandpaper():
    from simcore.ellipsometry import gold_setup, mesh_stack
    from simcore.engine import trace_photons

    mesh = sandpaper_mesh(SMALL)
    stack = mesh_stack(mesh, SMALL.size_um, SMALL.periodic)
    for theta in (30.0, 75.0):
        sums = trace_photons(None, gold_setup(theta), 6000, 11, 1, 1 << 14, False, stack=stack)
        c = sums.counters
        assert c["leaked"] == 0 and sums.side_mismatch == 0
        assert c["lost_sideways"] <= 2 and c["sensor_up"] >= 0.99 * c["launched"]


def test_config_file_and_bad_fields():
    spec = load_spec(REPO / "configs" / "sandpaper" / "p1200.yaml")
    assert spec.grain_median_um == 15.3 and spec.coverage == 0.9
    with pytest.raises(ValueError, match="sandpaper.grit"):
        spec_from_dict({"grit": 1200})
    with pytest.raises(ValueError, match="coverage"):
        spec_from_dict({"coverage": 1.5})
