"""Procedural gold-coated 1200-grit sandpaper (paper §4.3.2, Fig. 6(b)) as one triangle mesh.

The paper builds "a large-scale crystal map made up of a large number of randomly shaped
little crystals ... placed on a glossy surface".  This module does that with documented,
sourced parameters (lengths in micrometres):

Grain size
    FEPA standard 43-2 (= ISO 6344-3, micro grits P240-P5000) grades coated abrasives by the
    median grain diameter ``ds50`` measured by photo-sedimentation; **P1200: ds50 = 15.3 um**
    (tolerance +-1.0 um in the standard's table).  Public tabulations of the FEPA P scale, e.g.
    http://sizes.com/tools/sandpaper.htm and https://stusshed.wordpress.com/2008/03/24/ (P1000
    18.3, P1200 15.3, P1500 12.6 um); https://abracom.es/en/content/32-granulometries-and-equivalences
    (micro grits are sized by photo-sedimentometer, not sieves).  Here the grain size of a crystal
    is its **volume-equivalent sphere diameter** ``d = (6 V / pi)^(1/3)`` (sedimentation measures
    a Stokes diameter, which equals it for compact grains), drawn log-normally with median
    ``grain_median_um`` and log-std ``grain_sigma_ln``.  The spread 0.25 is an assumption (FEPA
    prescribes bounds on the coarse and fine tails, ds3 and ds94, rather than a distribution):
    it puts 3 % of grains above 1.6 ds50 and 94 % above 0.68 ds50.
Density
    P1200 paper is "closed coat": 90-95 % of the backing is covered with grain
    (https://woodworkingnetwork.com/best-practices-guide/sanding-and-finishing/sandpaper-coatings-demystified;
    open coat 50-70 %: https://www.moosefos.com/103.html; Klingspor:
    https://klingspor.com/coated-abrasives-comparison).  ``coverage`` is the fraction of the patch
    that the crystals cover seen from above (union of their vertical projections, tracked on a
    raster while placing); crystals are added until it is reached.  They may touch and overlap,
    but their centres keep at least ``min_separation`` x (r_i + r_j) apart (r = footprint radius).
    :func:`surface_stats` measures the covered fraction of the finished mesh by ray casting.
Crystal shape
    Silicon-carbide / alumina micro grits are crushed, blocky, sharp-edged fragments bounded by
    flat fracture faces.  A crystal is the intersection of half-spaces: the 8 faces of an
    octahedron (so the body is bounded) plus ``fracture_planes`` random planes with uniformly
    distributed normals at distances ``fracture_offset`` (fractions of the circumradius) from the
    centre - a convex polyhedron with 8-18 flat, randomly oriented facets.  It is stretched along
    its long axis by ``elongation`` and squeezed across it by ``squeeze``; electrostatic grain
    projection stands grains up on the backing, so the long axis is tilted at most
    ``tilt_max_deg`` from the vertical.  A fraction ``embed_fraction`` of each crystal's height is
    sunk into the resin (make and size coat).
Backing
    The resin between grains is glossy: a procedural Beckmann heightfield
    (:mod:`simcore.surfaces.heightfield`) with height std ``backing_rms_um`` and Beckmann roughness
    ``backing_alpha`` (slope std alpha/sqrt 2 per axis), or flat when ``backing_alpha = 0``.
Coating
    Everything is gold (the paper sputter-coated its samples for the SEM); the material is the
    scene's business, not the mesh's.

Geometry guarantees (what the tracer needs).  Every face normal points out of the solid, into
the air.  The part of a crystal below the backing is cut off at a plane below the backing's
lowest vertex under the crystal, and the cut face is dropped: the remaining open rim lies under
the opaque backing, so no photon can reach a crystal's inside, and faces of one crystal inside
another (they may interpenetrate) are enclosed by that other crystal.  The union is therefore not
watertight, but every face a photon can reach is an outward face of the outer envelope.  With
``periodic=True`` (default) crystals crossing the patch edge are cut by the edge planes and their
remainders re-enter at the opposite edge, so the patch tiles the plane with period ``size_um``
(the backing heightfield is periodic too) and the tracer wraps photons instead of losing them.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from functools import lru_cache
from itertools import combinations
from pathlib import Path

import numpy as np
import trimesh
import yaml

from .heightfield import HeightfieldSpec, beckmann_heightfield, grid_coordinates, grid_faces

#: FEPA 43-2 / ISO 6344-3 median grain diameter ds50 of P1200 (micrometres) and its tolerance.
P1200_DS50_UM = 15.3
P1200_DS50_TOL_UM = 1.0

# plane labels of the half-space representation
_SURFACE, _CUT = 0, 1


@dataclass(frozen=True)
class SandpaperSpec:
    """Parameters of one procedural sandpaper patch (lengths in micrometres); see module doc."""

    size_um: float = 200.0
    grain_median_um: float = P1200_DS50_UM
    grain_sigma_ln: float = 0.25
    grain_clip_sigma: float = 3.0  # draws beyond +-3 sigma (log) are redrawn
    coverage: float = 0.9
    min_separation: float = 0.5
    fracture_planes: tuple[int, int] = (6, 10)  # inclusive range
    fracture_offset: tuple[float, float] = (0.5, 0.85)
    elongation: tuple[float, float] = (1.0, 1.5)
    squeeze: tuple[float, float] = (0.75, 1.0)
    tilt_max_deg: float = 30.0
    embed_fraction: tuple[float, float] = (0.3, 0.5)
    backing_alpha: float = 0.05
    backing_rms_um: float = 0.2
    backing_resolution: int = 257
    backing_waves: int = 1000
    periodic: bool = True
    seed: int = 1
    max_attempts: int = 60  # placement attempts per crystal

    def validate(self):
        def bad(name, why):
            raise ValueError(f"sandpaper.{name}: {why}")

        if not (self.size_um > 0 and math.isfinite(self.size_um)):
            bad("size_um", f"{self.size_um!r} must be a positive number")
        if not 0 < self.grain_median_um < self.size_um / 2:
            bad("grain_median_um", f"{self.grain_median_um!r} must be in (0, size_um/2)")
        if not 0 <= self.grain_sigma_ln <= 1.5:
            bad("grain_sigma_ln", f"{self.grain_sigma_ln!r} must be in [0, 1.5]")
        if not 0 <= self.coverage <= 0.99:
            bad("coverage", f"{self.coverage!r} must be in [0, 0.99]")
        if not 0 <= self.min_separation <= 1.5:
            bad("min_separation", f"{self.min_separation!r} must be in [0, 1.5]")
        lo, hi = self.fracture_planes
        if not 0 <= lo <= hi <= 40:
            bad("fracture_planes", f"{self.fracture_planes!r} must be 0 <= lo <= hi <= 40")
        for name in ("fracture_offset", "elongation", "squeeze", "embed_fraction"):
            a, b = getattr(self, name)
            if not (0 < a <= b) or (name in ("fracture_offset", "embed_fraction") and b >= 1):
                bad(name, f"{getattr(self, name)!r} must be an increasing pair in range")
        if not 0 <= self.tilt_max_deg <= 90:
            bad("tilt_max_deg", f"{self.tilt_max_deg!r} must be in [0, 90]")
        if self.backing_alpha < 0 or self.backing_rms_um < 0:
            bad("backing_alpha", "backing_alpha and backing_rms_um must be >= 0")
        if not 2 <= self.backing_resolution <= 4096:
            bad("backing_resolution", f"{self.backing_resolution!r} must be in 2..4096")

    def to_dict(self) -> dict:
        d = asdict(self)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}


def spec_from_dict(raw: dict) -> SandpaperSpec:
    """A :class:`SandpaperSpec` from a mapping (e.g. ``configs/sandpaper/p1200.yaml``)."""
    raw = dict(raw or {})
    raw.pop("name", None)
    raw.pop("description", None)
    names = {f.name for f in fields(SandpaperSpec)}
    unknown = sorted(set(raw) - names)
    if unknown:
        raise ValueError(f"sandpaper.{unknown[0]}: unknown field (allowed: {', '.join(sorted(names))})")
    for key in ("fracture_planes", "fracture_offset", "elongation", "squeeze", "embed_fraction"):
        if key in raw:
            raw[key] = tuple(raw[key])
    spec = SandpaperSpec(**raw)
    spec.validate()
    return spec


def load_spec(path) -> SandpaperSpec:
    return spec_from_dict(yaml.safe_load(Path(path).read_text()) or {})


# ------------------------------------------------------------------ convex polyhedra from planes
def polyhedron_from_halfspaces(normals, offsets, labels=None, tol=1e-9):
    """Triangles of the convex body ``{x : n_i . x <= b_i}``.

    Returns ``(vertices (V, 3), faces (F, 3), face_label (F,))``; each face is wound
    counter-clockwise seen from outside (its normal is the plane's outward ``n_i``), and
    ``face_label`` is the label of the plane it lies in (``labels`` default 0).  Brute force over
    plane triples: fine for the ~20 planes of a crystal.  Empty/degenerate bodies give no faces.
    """
    a = np.asarray(normals, float)
    b = np.asarray(offsets, float)
    labels = np.zeros(len(a), int) if labels is None else np.asarray(labels)
    m = len(a)
    idx = _triples(m)
    if len(idx) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros(0, int)
    mats = a[idx]  # (T, 3, 3)
    det = np.linalg.det(mats)
    ok = np.abs(det) > 1e-12
    idx, mats = idx[ok], mats[ok]
    pts = np.linalg.solve(mats, b[idx][..., None])[..., 0]
    scale = max(1.0, float(np.abs(b).max()))
    feasible = np.all(pts @ a.T <= b + tol * scale * 1e3, axis=1)
    pts = pts[feasible]
    if len(pts) < 4:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros(0, int)
    # merge coincident vertices (more than three planes through one point)
    key = np.round(pts / (1e-7 * scale)).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    verts = pts[first]
    faces, face_label = [], []
    resid = verts @ a.T - b  # (V, m)
    for i in range(m):
        on = np.nonzero(np.abs(resid[:, i]) <= 1e-6 * scale)[0]
        if len(on) < 3:
            continue
        p = verts[on]
        c = p.sum(axis=0) / len(p)
        n = a[i] / math.sqrt(float(a[i] @ a[i]))
        u = p[0] - c
        u -= n * (u @ n)
        un = math.sqrt(float(u @ u))
        if un < 1e-12 * scale:
            continue
        u /= un
        v = np.array([n[1] * u[2] - n[2] * u[1], n[2] * u[0] - n[0] * u[2], n[0] * u[1] - n[1] * u[0]])
        ang = np.arctan2((p - c) @ v, (p - c) @ u)
        ring = on[np.argsort(ang)]  # counter-clockwise about n
        t = np.arange(1, len(ring) - 1)
        faces.append(np.stack([np.full(len(t), ring[0]), ring[t], ring[t + 1]], axis=1))
        face_label.append(np.full(len(t), labels[i]))
    faces = np.concatenate(faces).astype(np.int64) if faces else np.zeros((0, 3), np.int64)
    face_label = np.concatenate(face_label).astype(int) if face_label else np.zeros(0, int)
    if len(faces):  # drop slivers
        e1 = verts[faces[:, 1]] - verts[faces[:, 0]]
        e2 = verts[faces[:, 2]] - verts[faces[:, 0]]
        area = 0.5 * np.linalg.norm(np.cross(e1, e2), axis=1)
        keep = area > 1e-12 * scale * scale
        faces, face_label = faces[keep], face_label[keep]
    return verts, faces, face_label


@lru_cache(maxsize=64)
def _triples(m: int) -> np.ndarray:
    return np.array(list(combinations(range(m), 3)), np.int64).reshape(-1, 3)


def closed_volume(vertices, faces) -> float:
    """Volume enclosed by an outward-wound closed triangle mesh (divergence theorem)."""
    v0, v1, v2 = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
    return float(np.einsum("ij,ij->i", v0, np.cross(v1, v2)).sum() / 6.0)


def _convex_hull_2d(pts) -> np.ndarray:
    """Counter-clockwise 2-D convex hull of ``pts`` (Andrew's monotone chain)."""
    p = np.unique(np.round(np.asarray(pts, float), 12), axis=0)
    if len(p) < 3:
        return p
    p = p[np.lexsort((p[:, 1], p[:, 0]))]

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for q in p:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], q) <= 0:
            lower.pop()
        lower.append(q)
    for q in p[::-1]:
        while len(upper) >= 2 and cross(upper[-2], upper[-1], q) <= 0:
            upper.pop()
        upper.append(q)
    return np.array(lower[:-1] + upper[:-1])


def _polygon_area(poly) -> float:
    if len(poly) < 3:
        return 0.0
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


class _CoverageRaster:
    """Occupancy raster of crystal footprints (convex polygons) over the (periodic) patch."""

    def __init__(self, size, cell, periodic):
        self.size, self.periodic = size, periodic
        self.n = max(16, int(round(size / cell)))
        self.cell = size / self.n
        self.mask = np.zeros((self.n, self.n), bool)

    def add(self, poly):
        half = 0.5 * self.size
        lo, hi = poly.min(axis=0), poly.max(axis=0)
        i = np.arange(math.floor((lo[0] + half) / self.cell), math.ceil((hi[0] + half) / self.cell) + 1)
        j = np.arange(math.floor((lo[1] + half) / self.cell), math.ceil((hi[1] + half) / self.cell) + 1)
        cx = -half + (i + 0.5) * self.cell
        cy = -half + (j + 0.5) * self.cell
        gx, gy = np.meshgrid(cx, cy, indexing="ij")
        inside = np.ones(gx.shape, bool)
        nxt = np.roll(poly, -1, axis=0)
        for (x0, y0), (x1, y1) in zip(poly, nxt):  # left of every counter-clockwise edge
            inside &= (x1 - x0) * (gy - y0) - (y1 - y0) * (gx - x0) >= 0
        if self.periodic:
            ii, jj = np.meshgrid(i % self.n, j % self.n, indexing="ij")
        else:
            ok_i, ok_j = (i >= 0) & (i < self.n), (j >= 0) & (j < self.n)
            inside &= ok_i[:, None] & ok_j[None, :]
            ii, jj = np.meshgrid(np.clip(i, 0, self.n - 1), np.clip(j, 0, self.n - 1), indexing="ij")
        self.mask[ii[inside], jj[inside]] = True

    @property
    def fraction(self) -> float:
        return float(self.mask.mean())


_OCTA = np.array([(sx, sy, sz) for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float) / math.sqrt(3.0)


def _unit_vectors(rng, n):
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _rotation(axis_tilt, azimuth, spin):
    """Rotation matrix: spin about z, tilt about x, then azimuth about z."""
    def rz(t):
        c, s = math.cos(t), math.sin(t)
        return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])

    c, s = math.cos(axis_tilt), math.sin(axis_tilt)
    rx = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    return rz(azimuth) @ rx @ rz(spin)


@dataclass
class Crystal:
    """One crystal as half-spaces in world coordinates (before cutting)."""

    normals: np.ndarray  # (m, 3) outward
    offsets: np.ndarray  # (m,)
    grain_um: float  # volume-equivalent diameter
    centre: np.ndarray  # (3,) placement (x, y) and reference height
    footprint_um2: float
    height_um: float
    embed: float
    vertices: np.ndarray = field(repr=False, default=None)


def draw_crystal_shape(spec: SandpaperSpec, rng, grain_um: float):
    """Half-spaces ``(normals, offsets)`` of one crystal centred at the origin, scaled so that its
    volume-equivalent diameter is ``grain_um``; plus its vertices."""
    lo, hi = spec.fracture_planes
    k = int(rng.integers(lo, hi + 1))
    normals = np.concatenate([_OCTA, _unit_vectors(rng, k)])
    offsets = np.concatenate([np.ones(8), rng.uniform(*spec.fracture_offset, size=k)])
    # shape transform: stretch along z (long axis), squeeze x/y, then orient
    stretch = rng.uniform(*spec.elongation)
    sq = rng.uniform(*spec.squeeze, size=2)
    a = np.diag([sq[0], sq[1], stretch])
    tilt = math.radians(spec.tilt_max_deg) * math.sqrt(rng.uniform())  # uniform over the cap (small-angle)
    rot = _rotation(tilt, rng.uniform(0, 2 * math.pi), rng.uniform(0, 2 * math.pi))
    t = rot @ a  # x_world = T x_body
    # plane n.x <= b in body coordinates -> (T^-T n) . y <= b in world coordinates
    tinv_t = np.linalg.inv(t).T
    nw = normals @ tinv_t.T
    norm = np.linalg.norm(nw, axis=1)
    nw, bw = nw / norm[:, None], offsets / norm
    verts, faces, _ = polyhedron_from_halfspaces(nw, bw)
    vol = closed_volume(verts, faces)
    d0 = (6.0 * vol / math.pi) ** (1.0 / 3.0)
    scale = grain_um / d0
    return nw, bw * scale, verts * scale


def draw_grain_sizes(spec: SandpaperSpec, rng, n: int) -> np.ndarray:
    """Log-normal grain sizes (median ``grain_median_um``), redrawn beyond ``grain_clip_sigma``."""
    out = np.empty(0)
    while len(out) < n:
        z = rng.normal(size=2 * n + 8)
        z = z[np.abs(z) <= spec.grain_clip_sigma]
        out = np.concatenate([out, spec.grain_median_um * np.exp(spec.grain_sigma_ln * z)])
    return out[:n]


def backing_heights(spec: SandpaperSpec) -> np.ndarray:
    """The backing heightfield ``(R, R)`` in micrometres on ``grid_coordinates(size, R)``."""
    r = int(spec.backing_resolution)
    if spec.backing_alpha == 0 or spec.backing_rms_um == 0:
        return np.zeros((r, r))
    # Heitz's field has unit height std and slope std alpha'/sqrt 2: scaling heights by rms
    # gives slope std rms * alpha' / sqrt 2, so alpha' = backing_alpha / rms (per micrometre).
    hs = HeightfieldSpec(alpha_x=spec.backing_alpha / spec.backing_rms_um, alpha_y=spec.backing_alpha / spec.backing_rms_um,
                         size=spec.size_um, resolution=r, waves=spec.backing_waves,
                         seed=int(spec.seed) * 7919 + 13, periodic=spec.periodic)
    return spec.backing_rms_um * beckmann_heightfield(hs)


def _backing_min_under(heights, size, x0, x1, y0, y1, periodic):
    """Lowest backing vertex over the box ``[x0, x1] x [y0, y1]`` (grown by one cell)."""
    r = heights.shape[0]
    step = size / (r - 1)
    half = 0.5 * size
    i = np.arange(math.floor((x0 + half) / step) - 1, math.ceil((x1 + half) / step) + 2)
    j = np.arange(math.floor((y0 + half) / step) - 1, math.ceil((y1 + half) / step) + 2)
    if periodic:
        i, j = i % (r - 1), j % (r - 1)
    else:
        i, j = np.clip(i, 0, r - 1), np.clip(j, 0, r - 1)
    return float(heights[np.ix_(i, j)].min())


def _bilinear(heights, size, x, y):
    r = heights.shape[0]
    step = size / (r - 1)
    fx = np.clip((x + 0.5 * size) / step, 0, r - 1 - 1e-9)
    fy = np.clip((y + 0.5 * size) / step, 0, r - 1 - 1e-9)
    i, j = int(fx), int(fy)
    u, v = fx - i, fy - j
    h = heights
    return float((1 - u) * (1 - v) * h[i, j] + u * (1 - v) * h[i + 1, j] + (1 - u) * v * h[i, j + 1] + u * v * h[i + 1, j + 1])


def place_crystals(spec: SandpaperSpec, heights=None) -> list[Crystal]:
    """Random sequential placement until the nominal coverage is reached (deterministic)."""
    spec.validate()
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([int(spec.seed), 0x5A9D])))
    heights = backing_heights(spec) if heights is None else heights
    size, half = spec.size_um, 0.5 * spec.size_um
    raster = _CoverageRaster(size, min(0.5, spec.grain_median_um / 30.0), spec.periodic)
    placed: list[Crystal] = []
    centres = np.zeros((0, 2))
    radii = np.zeros(0)
    failures = 0
    while raster.fraction < spec.coverage and failures < 200:
        grain = float(draw_grain_sizes(spec, rng, 1)[0])
        nw, bw, verts = draw_crystal_shape(spec, rng, grain)
        hull = _convex_hull_2d(verts[:, :2])
        foot = _polygon_area(hull)
        r_foot = math.sqrt(foot / math.pi)
        for _ in range(spec.max_attempts):
            c = rng.uniform(-half, half, size=2)
            if len(centres):
                d = centres - c
                if spec.periodic:
                    d = (d + half) % size - half
                if np.any(np.hypot(d[:, 0], d[:, 1]) < spec.min_separation * (radii + r_foot)):
                    continue
            break
        else:
            failures += 1
            continue
        zmin, zmax = float(verts[:, 2].min()), float(verts[:, 2].max())
        h = zmax - zmin
        embed = float(rng.uniform(*spec.embed_fraction))
        z_ref = _bilinear(heights, size, c[0], c[1])
        dz = z_ref - (zmin + embed * h)
        shift = np.array([c[0], c[1], dz])
        placed.append(Crystal(normals=nw, offsets=bw + nw @ shift, grain_um=grain, centre=shift,
                              footprint_um2=foot, height_um=h, embed=embed, vertices=verts + shift))
        centres = np.vstack([centres, c])
        radii = np.append(radii, r_foot)
        raster.add(hull + c)
    return placed


def _crystal_pieces(cr: Crystal, heights, spec: SandpaperSpec):
    """Triangles of one crystal above its cut plane, clipped to the patch (with periodic copies)."""
    size, half = spec.size_um, 0.5 * spec.size_um
    v = cr.vertices
    x0, x1, y0, y1 = v[:, 0].min(), v[:, 0].max(), v[:, 1].min(), v[:, 1].max()
    z_cut = _backing_min_under(heights, size, x0, x1, y0, y1, spec.periodic) - 0.05 * max(spec.backing_rms_um, 0.1)
    shifts = [(0.0, 0.0)]
    if spec.periodic:
        sx = [0.0] + ([-size] if x1 > half else []) + ([size] if x0 < -half else [])
        sy = [0.0] + ([-size] if y1 > half else []) + ([size] if y0 < -half else [])
        shifts = [(a, b) for a in sx for b in sy]
    out = []
    for ax, by in shifts:
        move = np.array([ax, by, 0.0])
        n = cr.normals
        b = cr.offsets + n @ move
        extra_n, extra_b = [], []
        if z_cut > v[:, 2].min():
            extra_n.append((0.0, 0.0, -1.0))
            extra_b.append(-z_cut)
        lo_x, hi_x = x0 + ax, x1 + ax
        lo_y, hi_y = y0 + by, y1 + by
        if hi_x <= -half or lo_x >= half or hi_y <= -half or lo_y >= half:
            continue
        if hi_x > half:
            extra_n.append((1.0, 0.0, 0.0)); extra_b.append(half)
        if lo_x < -half:
            extra_n.append((-1.0, 0.0, 0.0)); extra_b.append(half)
        if hi_y > half:
            extra_n.append((0.0, 1.0, 0.0)); extra_b.append(half)
        if lo_y < -half:
            extra_n.append((0.0, -1.0, 0.0)); extra_b.append(half)
        labels = np.concatenate([np.full(len(n), _SURFACE), np.full(len(extra_n), _CUT)]).astype(int)
        normals = np.concatenate([n, np.array(extra_n).reshape(-1, 3)])
        offsets = np.concatenate([b, np.array(extra_b)])
        verts, faces, lab = polyhedron_from_halfspaces(normals, offsets, labels)
        faces = faces[lab == _SURFACE]
        if len(faces):
            out.append((verts, faces))
    return out


def backing_mesh_arrays(heights, size):
    r = heights.shape[0]
    x = grid_coordinates(size, r)
    gx, gy = np.meshgrid(x, x, indexing="ij")
    verts = np.stack([gx.ravel(), gy.ravel(), heights.ravel()], axis=1)
    return verts, grid_faces(r).astype(np.int64)


def sandpaper_mesh(spec: SandpaperSpec | None = None) -> trimesh.Trimesh:
    """The sandpaper patch as one mesh covering ``[-size/2, size/2]^2``; normals point into the air.

    ``mesh.metadata["sandpaper"]`` holds the spec, the crystal count, the grain sizes drawn
    (``grain_um``), the summed footprints over the patch area, and the face range of the backing
    (``backing_faces``: faces ``0 .. backing_faces - 1`` are the backing, the rest crystals;
    ``face_source``: per face -1 for the backing, else the index of its crystal in
    :func:`place_crystals`' list).
    """
    spec = spec or SandpaperSpec()
    spec.validate()
    heights = backing_heights(spec)
    crystals = place_crystals(spec, heights)
    bv, bf = backing_mesh_arrays(heights, spec.size_um)
    all_v, all_f, source = [bv], [bf], [np.full(len(bf), -1, np.int32)]
    n_v = len(bv)
    for i, cr in enumerate(crystals):
        for verts, faces in _crystal_pieces(cr, heights, spec):
            all_v.append(verts)
            all_f.append(faces + n_v)
            source.append(np.full(len(faces), i, np.int32))
            n_v += len(verts)
    mesh = trimesh.Trimesh(vertices=np.concatenate(all_v), faces=np.concatenate(all_f), process=False)
    grains = np.array([c.grain_um for c in crystals])
    mesh.metadata["sandpaper"] = {
        "spec": spec.to_dict(),
        "crystals": len(crystals),
        "grain_um": grains.tolist(),
        "grain_median_um": float(np.median(grains)) if len(grains) else None,
        "footprint_sum_fraction": float(sum(c.footprint_um2 for c in crystals) / spec.size_um ** 2),
        "crystal_height_um": [c.height_um for c in crystals],
        "embed_fraction": [c.embed for c in crystals],
        "backing_faces": int(len(bf)),
        "face_source": np.concatenate(source),  # per face: -1 backing, else the crystal's index
        "backing_rms_um": float(heights.std()),
    }
    return mesh


def surface_stats(mesh: trimesh.Trimesh, resolution: int = 400) -> dict:
    """Top-down ray-cast statistics: covered fraction (crystal hits), height std, facet tilt.

    Vertical rays on a ``resolution^2`` grid over the patch; the facet normals they hit give
    the projected-area-weighted tilt distribution of the visible surface.
    """
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    v = np.asarray(mesh.vertices)
    size = float(v[:, 0].max() - v[:, 0].min())
    half = 0.5 * size
    c = -half + (np.arange(resolution) + 0.5) * size / resolution
    gx, gy = np.meshgrid(c, c, indexing="ij")
    z0 = float(v[:, 2].max()) + 1.0
    org = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, z0)], axis=1).astype(np.float32)
    d = np.broadcast_to(np.array([0, 0, -1.0], np.float32), org.shape).copy()
    scene = rtcore_scene.EmbreeScene()
    TriangleMesh(scene, v.astype(np.float32), np.asarray(mesh.faces, np.int32))
    res = scene.run(org, d, output=1)
    hit = res["geomID"] >= 0
    prim = res["primID"][hit]
    nb = mesh.metadata.get("sandpaper", {}).get("backing_faces", 0)
    normals = np.asarray(mesh.face_normals)[prim]
    tilt = np.degrees(np.arccos(np.clip(normals[:, 2], -1, 1)))
    height = z0 - res["tfar"][hit]
    return {
        "hit_fraction": float(hit.mean()),
        "covered_fraction": float((prim >= nb).mean()) if hit.any() else 0.0,
        "height_std_um": float(height.std()),
        "height_range_um": [float(height.min()), float(height.max())],
        "tilt_mean_deg": float(tilt.mean()),
        "tilt_median_deg": float(np.median(tilt)),
        "slope_rms": float(np.sqrt(np.mean((normals[:, 0] ** 2 + normals[:, 1] ** 2) / np.maximum(normals[:, 2], 1e-3) ** 2))),
        "upward_fraction": float((normals[:, 2] > 0).mean()),
    }
