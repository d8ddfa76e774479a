"""Procedural Beckmann heightfields (Heitz, "Generating procedural Beckmann surfaces", 2015).

``h(x, y) = sqrt(2/N) * sum_i cos(phi_i + f_i . (x, y))`` with, per wave, ``phi_i = 2 pi U1``,
``theta_i = 2 pi U2``, ``r_i = sqrt(-ln U3)`` and ``f_i = (alpha_x r_i cos theta_i,
alpha_y r_i sin theta_i)``.  Heights then have unit standard deviation, slopes are Gaussian
with per-axis standard deviation ``alpha / sqrt 2`` (Beckmann roughness ``alpha``) and the
correlation length is ``2 / alpha``.  Units are arbitrary lengths (the paper: a 400 x 400
patch for alpha = 0.1).

Periodic patches (the default): every wave frequency is rounded to the lattice
``2 pi / size * (m, n)``, so the patch tiles the plane seamlessly and the tracer can wrap
photons that leave it sideways (an infinite surface, no lateral losses).  The rounding moves
a typical frequency by ``~pi/size``; for the default 50 correlation lengths per patch that is
a ~3 % jitter per wave and changes the mean-square slope by < 0.1 %.

On a grid the sum is a rank-N product of complex exponentials per axis,
``H = sqrt(2/N) Re[(E_x diag(e^{i phi})) E_y^T]``, a single matrix product.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..io import atomic_path

if TYPE_CHECKING:
    import trimesh


@dataclass(frozen=True)
class HeightfieldSpec:
    """Parameters that fully determine a heightfield (and its cache key)."""

    alpha_x: float
    alpha_y: float
    size: float  # patch edge length, centred on the origin
    resolution: int  # vertices per edge
    waves: int = 1000
    seed: int = 0
    periodic: bool = True

    def cache_key(self) -> str:
        blob = json.dumps(asdict(self), sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()[:20]


def wave_parameters(alpha_x, alpha_y, waves, seed, period=None):
    """Per-wave phases ``phi`` and frequencies ``(f_x, f_y)`` (radians per unit length).

    With ``period`` the frequencies are rounded to multiples of ``2 pi / period``.
    """
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([int(seed), 0xBEC])))
    u1, u2 = rng.random(waves), rng.random(waves)
    u3 = 1.0 - rng.random(waves)  # in (0, 1]: keeps log finite
    phi = 2.0 * np.pi * u1
    theta = 2.0 * np.pi * u2
    r = np.sqrt(-np.log(u3))
    fx, fy = alpha_x * r * np.cos(theta), alpha_y * r * np.sin(theta)
    if period is not None:
        step = 2.0 * np.pi / period
        fx, fy = np.round(fx / step) * step, np.round(fy / step) * step
    return phi, fx, fy


def spec_waves(spec: "HeightfieldSpec"):
    """:func:`wave_parameters` of a spec (periodic over ``spec.size`` when ``spec.periodic``)."""
    return wave_parameters(spec.alpha_x, spec.alpha_y, spec.waves, spec.seed, spec.size if spec.periodic else None)


def grid_coordinates(size, resolution):
    """Vertex coordinates along one axis: ``resolution`` points spanning ``[-size/2, size/2]``."""
    return np.linspace(-0.5 * size, 0.5 * size, int(resolution))


def beckmann_heightfield(spec: HeightfieldSpec) -> np.ndarray:
    """Heights ``H[i, j] = h(x_i, y_j)`` on the spec's grid, shape ``(resolution, resolution)``."""
    phi, fx, fy = spec_waves(spec)
    x = grid_coordinates(spec.size, spec.resolution)
    ex = np.exp(1j * np.outer(x, fx)) * np.exp(1j * phi)[None, :]
    ey = np.exp(1j * np.outer(x, fy))
    return np.sqrt(2.0 / spec.waves) * (ex @ ey.T).real


def beckmann_heightfield_direct(spec: HeightfieldSpec, x, y):
    """The defining sum evaluated point by point (slow reference for tests)."""
    phi, fx, fy = spec_waves(spec)
    x = np.asarray(x, float)[..., None]
    y = np.asarray(y, float)[..., None]
    return np.sqrt(2.0 / spec.waves) * np.cos(phi + fx * x + fy * y).sum(axis=-1)


def default_cache_dir() -> Path:
    return Path(os.environ.get("SIMCORE_CACHE", Path.home() / ".cache" / "simcore")) / "heightfields"


def cached_heightfield(spec: HeightfieldSpec, cache_dir: Path | None = None) -> np.ndarray:
    """:func:`beckmann_heightfield`, memoised on disk by the spec's parameters.

    Writes are atomic (:func:`simcore.io.atomic_path`), so concurrent workers never read a
    partial file.  Set ``SIMCORE_CACHE`` to move the cache; pass ``cache_dir=False`` to skip it.
    """
    if cache_dir is False:
        return beckmann_heightfield(spec)
    folder = Path(cache_dir) if cache_dir else default_cache_dir()
    path = folder / f"{spec.cache_key()}.npy"
    if path.exists():
        try:
            return np.load(path)
        except (OSError, ValueError):
            pass  # unreadable cache entry: regenerate below
    heights = beckmann_heightfield(spec)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with atomic_path(path) as tmp:
            np.save(tmp, heights)
    except OSError:
        pass  # a read-only cache is not an error: the heights are still returned
    return heights


def grid_faces(resolution: int) -> np.ndarray:
    """Two counter-clockwise (upward-facing) triangles per grid quad, vertex index ``i*R + j``."""
    r = int(resolution)
    i, j = np.meshgrid(np.arange(r - 1), np.arange(r - 1), indexing="ij")
    v00 = (i * r + j).ravel()
    v10 = v00 + r  # +x
    v01 = v00 + 1  # +y
    v11 = v10 + 1
    return np.concatenate(
        [np.stack([v00, v10, v11], axis=1), np.stack([v00, v11, v01], axis=1)]
    ).astype(np.int32)


def heightfield_triangles(heights: np.ndarray, size: float, z_offset: float = 0.0):
    """``(vertices (R*R, 3) float64, faces (2 (R-1)^2, 3) int32)`` of a square heightfield; face
    normals point up (+z)."""
    r = heights.shape[0]
    x = grid_coordinates(size, r)
    gx, gy = np.meshgrid(x, x, indexing="ij")
    vertices = np.stack([gx.ravel(), gy.ravel(), heights.ravel() + z_offset], axis=1)
    return vertices, grid_faces(r)


def heightfield_mesh(heights: np.ndarray, size: float, z_offset: float = 0.0) -> trimesh.Trimesh:
    """Triangle mesh of a square heightfield (:func:`heightfield_triangles`); face normals point up (+z)."""
    import trimesh  # here, not at import: the tracer needs only the arrays, and trimesh takes ~1 s to import

    vertices, faces = heightfield_triangles(heights, size, z_offset)
    return trimesh.Trimesh(vertices=vertices, faces=faces, process=False)


def grid_slopes(heights: np.ndarray, size: float):
    """Per-axis slopes ``(dh/dx, dh/dy)`` by forward differences on the grid."""
    dx = size / (heights.shape[0] - 1)
    return np.diff(heights, axis=0)[:, :-1] / dx, np.diff(heights, axis=1)[:-1, :] / dx
