"""Interval statistics of the difference magnitudes: cells, batch errors, the lobe maximum.

The method and its measured coverage are described in ``docs/statistics.md``.  In short:

* :func:`polar_cells` - analysis cells of comparable solid angle up to the horizon (bands of
  ``dtheta`` in ``theta_o``, near-square sectors in ``phi_o``, one *grazing band* where the
  top-down sensor cannot resolve ``theta_o``); :func:`cartesian_cells` - the ``G x G`` grid of
  :func:`simcore.analysis.difference.rebin` as the same :class:`CellGrid` type.
* :func:`dm_estimate` - merged ``DM``/``ADM``/``MDM`` per cell with delete-one jackknife
  standard errors over independent batches.
* :func:`max_interval` - a simultaneous (Bonferroni) interval for the maximum over the lobe,
  which, unlike ``max(x) +- 1.96 se[argmax]``, accounts for the upward bias of a maximum of
  noisy values.
* :func:`classify`, :func:`photons_to_answer` - whether the interval answers the question
  ("resolved" / "bounded") and how many photons would answer it.

Angles are in degrees unless a name says ``_rad``; solid angles in steradians.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..sensor import pixel_directions
from .difference import cell_angles, dm_maps, masked_max

#: Returned by :func:`photons_to_answer` (and :func:`photons_to_clear`) when no photon count
#: answers the question under ``1/sqrt(N)`` scaling (an infinite error, an empty interval): the
#: largest signed 64-bit integer.
UNREACHABLE_PHOTONS = 2**63 - 1

MIN_BATCHES = 8


# ----------------------------------------------------------------------------- cells
@dataclass(frozen=True, eq=False)
class CellGrid:
    """Analysis cells on the ``R x R`` hemispherical sensor (layout of :mod:`simcore.sensor`).

    ``C`` cells; every array field has length ``C`` unless stated.

    * ``kind``: ``"polar"`` (:func:`polar_cells`) or ``"cartesian"`` (:func:`cartesian_cells`).
    * ``resolution``: sensor resolution ``R`` (pixels per side).
    * ``pixel_cell``: ``(R, R)`` int, the cell of each pixel (by its centre), ``-1`` = none
      (outside the unit disk).
    * ``n_pixels``: sensor pixels in the cell.
    * ``theta_deg``, ``phi_deg``: cell centre ``theta_o``, ``phi_o`` [deg] (polar: band and
      sector centres; cartesian: the direction of the block centre, ``theta_o`` clipped at 90).
    * ``theta_lo_deg``, ``theta_hi_deg``, ``phi_lo_deg``, ``phi_hi_deg``: cell bounds [deg];
      ``phi_lo_deg`` may be negative (a cell straddling ``phi_o = 0``), ``phi_hi_deg -
      phi_lo_deg <= 360``.  Cartesian: ``theta_o`` bounds of the block's part inside the disk,
      ``phi_o`` bounds of the whole block.
    * ``solid_angle_sr``: solid angle of the cell [sr].  Polar: exact,
      ``(cos theta_lo - cos theta_hi) (phi_hi - phi_lo)``; cartesian: the block's part of the
      hemisphere, ``int int dx dy / sqrt(1 - x^2 - y^2)``, by Gauss-Legendre quadrature in ``x``
      of the closed-form ``y`` integral, split where the rim crosses the block (relative error
      < 1e-9).
    * ``valid``: bool, the cell has enough pixels (polar: ``>= min_pixels``; cartesian: >= 1).
    * ``edge``: bool, cartesian: one of the 8 neighbouring cells lies outside the disk (has no
      inside pixel, or is off the grid) - today's sliver cells; all False for polar.
    * ``grazing``: bool, the cell belongs to the grazing band; all False for cartesian.
    * ``grazing_from_deg``: lower bound ``theta_g`` of the grazing band ``[theta_g, 90]`` [deg];
      None for cartesian and for a polar grid whose every band is resolved.
    """

    kind: str
    resolution: int
    pixel_cell: np.ndarray
    n_pixels: np.ndarray
    theta_deg: np.ndarray
    phi_deg: np.ndarray
    theta_lo_deg: np.ndarray
    theta_hi_deg: np.ndarray
    phi_lo_deg: np.ndarray
    phi_hi_deg: np.ndarray
    solid_angle_sr: np.ndarray
    valid: np.ndarray
    edge: np.ndarray
    grazing: np.ndarray
    grazing_from_deg: float | None
    _order: np.ndarray = field(init=False, repr=False)
    _starts: np.ndarray = field(init=False, repr=False)
    _filled: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        flat = self.pixel_cell.ravel()
        inside = np.flatnonzero(flat >= 0)
        order = inside[np.argsort(flat[inside], kind="stable")]
        filled = self.n_pixels > 0
        starts = (np.cumsum(self.n_pixels) - self.n_pixels)[filled]
        object.__setattr__(self, "_order", order)
        object.__setattr__(self, "_starts", starts)
        object.__setattr__(self, "_filled", filled)

    @property
    def n_cells(self) -> int:
        return int(self.n_pixels.size)

    def bin(self, images) -> np.ndarray:
        """Cell means of sensor images: ``(..., R, R, K) -> (..., C, K)``.

        ``f_cell = sum of the cell's pixel values / n_pixels`` - the projected-solid-angle
        average of the BRDF over the cell (the sensor's pixels have equal projected solid
        angle).  Invalid cells hold NaN.
        """
        images = np.asarray(images)
        if images.dtype not in (np.float32, np.float64):
            images = images.astype(float)
        r = self.resolution
        if images.ndim < 3 or images.shape[-3:-1] != (r, r):
            raise ValueError(f"images of shape {images.shape} are not (..., {r}, {r}, K) for this {r}x{r} grid")
        lead, k = images.shape[:-3], images.shape[-1]
        if k > 1 and images.strides[-1] == 0:  # one traced channel broadcast to K wavelengths: bin it once
            return np.broadcast_to(self.bin(images[..., :1]), lead + (self.n_cells, k))
        x = images.reshape((-1, r * r, k))[:, self._order, :]  # gathered in the images' own precision
        out = np.full((x.shape[0], self.n_cells, k), np.nan)
        if self._starts.size:
            sums = np.add.reduceat(x, self._starts, axis=1, dtype=np.float64)  # summed in float64
            out[:, self._filled] = sums / self.n_pixels[self._filled][None, :, None]
        out[:, ~self.valid] = np.nan
        return out.reshape(lead + (self.n_cells, k))


def _pixel_polar(resolution: int):
    """Pixel-centre ``rho = sin(theta_o)``, ``phi_o`` [deg, (-180, 180]] and inside-disk mask."""
    x, y, inside, _ = pixel_directions(resolution)
    return np.hypot(x, y), np.degrees(np.arctan2(y, x)), inside


def _n_sectors(theta_c_deg, dtheta_rad: float) -> np.ndarray:
    """``max(1, round(2 pi sin(theta_c) / dtheta))``: sectors of near-square cells."""
    return np.maximum(1, np.rint(2 * np.pi * np.sin(np.radians(theta_c_deg)) / dtheta_rad)).astype(int)


def polar_cells(resolution: int, dtheta_deg: float = 5.0, min_band_width_px: float = 2.0,
                min_pixels: int = 4) -> CellGrid:
    """Bands of ``dtheta_deg`` in ``theta_o`` split into near-square sectors in ``phi_o``.

    Band ``[theta_lo, theta_hi]`` (the last one ends at 90 deg, narrower when ``dtheta_deg``
    does not divide 90) has ``n_phi = max(1, round(2 pi sin(theta_c) / dtheta_rad))`` sectors of
    width ``360 / n_phi`` deg, sector 0 centred on ``phi_o = 0`` (the forward specular
    half-plane).  A band's radial width on the sensor is ``(sin theta_hi - sin theta_lo) R / 2``
    pixels; the top-down sensor cannot resolve ``theta_o`` in bands narrower than
    ``min_band_width_px``, which are merged into one *grazing band* ``[theta_g, 90]`` with the
    sector count of the band below it.  ``theta_g`` is the lower edge of the first narrow band,
    lowered by one more band if the merged band is itself narrower than ``min_band_width_px``,
    so that every band, the grazing one included, is resolved (at ``R = 256`` and 5 deg:
    ``theta_g = 75``).  Pixels belong to the cell holding their centre; a cell with fewer than
    ``min_pixels`` pixels is invalid.
    """
    if int(resolution) != resolution or resolution < 2:
        raise ValueError(f"resolution must be an integer >= 2, got {resolution}")
    if not 0 < dtheta_deg <= 90:
        raise ValueError(f"dtheta_deg must be in (0, 90], got {dtheta_deg}")
    if not min_band_width_px >= 0:
        raise ValueError(f"min_band_width_px must be >= 0, got {min_band_width_px}")
    if int(min_pixels) != min_pixels or min_pixels < 1:
        raise ValueError(f"min_pixels must be an integer >= 1, got {min_pixels}")
    r = int(resolution)
    n_full = int(np.floor(90.0 / dtheta_deg + 1e-9))
    edges = dtheta_deg * np.arange(n_full + 1)
    if edges[-1] < 90.0 - 1e-9:
        edges = np.append(edges, 90.0)
    edges[-1] = 90.0
    sin_e = np.sin(np.radians(edges))
    width_px = np.diff(sin_e) * r / 2
    narrow = np.flatnonzero(width_px < min_band_width_px)
    dtheta_rad = np.radians(dtheta_deg)
    n_phi = _n_sectors(0.5 * (edges[:-1] + edges[1:]), dtheta_rad)
    grazing_from = None
    if narrow.size:
        g = int(narrow[0])
        if g > 0 and (1.0 - sin_e[g]) * r / 2 < min_band_width_px:
            g -= 1
        grazing_from = float(edges[g])
        n_phi = np.append(n_phi[:g], n_phi[g - 1] if g > 0 else _n_sectors([(edges[g] + 90) / 2], dtheta_rad))
        edges = np.append(edges[: g + 1], 90.0)
        sin_e = np.sin(np.radians(edges))
    n_bands = len(n_phi)
    offset = np.concatenate([[0], np.cumsum(n_phi)])
    n_cells = int(offset[-1])

    band = np.repeat(np.arange(n_bands), n_phi)
    sector = np.arange(n_cells) - offset[band]
    width_deg = 360.0 / n_phi[band]
    phi_c = sector * width_deg
    theta_lo, theta_hi = edges[band], edges[band + 1]

    rho, phi_px, inside = _pixel_polar(r)
    b_px = np.clip(np.searchsorted(sin_e, rho, side="right") - 1, 0, n_bands - 1)
    n_px = n_phi[b_px]
    s_px = np.floor(phi_px / 360.0 * n_px + 0.5).astype(int) % n_px
    pixel_cell = np.where(inside, offset[b_px] + s_px, -1)
    n_pixels = np.bincount(pixel_cell[inside], minlength=n_cells)
    phi_lo, phi_hi = phi_c - width_deg / 2, phi_c + width_deg / 2
    solid = (np.cos(np.radians(theta_lo)) - np.cos(np.radians(theta_hi))) * np.radians(phi_hi - phi_lo)
    return CellGrid(
        kind="polar", resolution=r, pixel_cell=pixel_cell, n_pixels=n_pixels,
        theta_deg=0.5 * (theta_lo + theta_hi), phi_deg=phi_c, theta_lo_deg=theta_lo, theta_hi_deg=theta_hi,
        phi_lo_deg=phi_lo, phi_hi_deg=phi_hi, solid_angle_sr=solid, valid=n_pixels >= min_pixels,
        edge=np.zeros(n_cells, bool),
        grazing=(theta_lo >= grazing_from) if grazing_from is not None else np.zeros(n_cells, bool),
        grazing_from_deg=grazing_from)


def _block_solid_angle(grid: int, nodes: int = 32) -> np.ndarray:
    """Solid angle [sr] of the hemisphere above each ``G x G`` block of ``[-1, 1]^2`` (row 0 at y = +1).

    ``Omega = int dx [F(x, y)]_{y0}^{y1}`` with ``F = asin(clip(y / sqrt(1 - x^2), -1, 1))``.  For
    each block column and row edge ``y`` the ``x`` integral is split where the disk's rim
    crosses the edge (``x = +-sqrt(1 - y^2)``, where ``F`` has a kink) and each piece is
    integrated by ``nodes``-point Gauss-Legendre after ``x = lo + (hi - lo) (1 - cos p) / 2``,
    which removes the square-root behaviour at the piece's ends.
    """
    t, w = np.polynomial.legendre.leggauss(nodes)
    # x = lo + (hi - lo) (1 - cos p) / 2, p = pi (t + 1) / 2: smooths sqrt(x - lo) at both ends
    p = 0.5 * np.pi * (t + 1.0)
    t_x, w_x = 0.5 * (1.0 - np.cos(p)), w * 0.25 * np.pi * np.sin(p)  # node fraction, weight per (hi - lo)
    h = 2.0 / grid
    x0 = (-1.0 + h * np.arange(grid))[None, :]  # (1, G) block columns
    y = (1.0 - h * np.arange(grid + 1))[:, None]  # (G + 1, 1) row edges, top first
    kink = np.sqrt(np.clip(1.0 - y * y, 0.0, None))
    cuts = np.sort(np.clip(np.stack([-kink + 0 * x0, kink + 0 * x0]), x0, x0 + h), axis=0)
    bounds = [x0 + 0 * y, cuts[0], cuts[1], x0 + h + 0 * y]  # each (G + 1, G)
    f = np.zeros((grid + 1, grid))
    for lo, hi in zip(bounds[:-1], bounds[1:]):
        x = lo[..., None] + (hi - lo)[..., None] * t_x
        a = np.sqrt(np.clip(1.0 - x * x, 0.0, None))
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(a > 0, y[..., None] / a, 0.0)
        f += np.arcsin(np.clip(ratio, -1.0, 1.0)) @ w_x * (hi - lo)
    return f[:-1] - f[1:]


def cartesian_cells(resolution: int, grid: int) -> CellGrid:
    """Today's ``G x G`` analysis grid as a :class:`CellGrid` (cells in row-major order).

    A cell is the mean of the inside-disk pixels of its ``R/G x R/G`` block, exactly as
    :func:`simcore.analysis.difference.rebin`; valid = it has an inside pixel; ``edge`` = one of
    its 8 neighbours has none (or lies off the grid).
    """
    if int(grid) != grid or grid < 1 or int(resolution) != resolution or resolution % grid:
        raise ValueError(f"sensor resolution {resolution} is not a multiple of the analysis grid {grid}")
    r, g = int(resolution), int(grid)
    b = r // g
    _, _, inside = _pixel_polar(r)
    block = (np.arange(r) // b)[:, None] * g + (np.arange(r) // b)[None, :]
    pixel_cell = np.where(inside, block, -1)
    n_pixels = np.bincount(pixel_cell[inside], minlength=g * g)
    valid = n_pixels > 0
    outside = np.pad(~valid.reshape(g, g), 1, constant_values=True)
    near_out = np.zeros((g, g), bool)
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            near_out |= outside[1 + di: 1 + di + g, 1 + dj: 1 + dj + g]
    edge = valid & near_out.ravel()

    h = 2.0 / g
    xl = np.broadcast_to(-1.0 + h * np.arange(g)[None, :], (g, g))
    yt = np.broadcast_to(1.0 - h * np.arange(g)[:, None], (g, g))
    cx, cy = np.clip(0.0, xl, xl + h), np.clip(0.0, yt - h, yt)  # nearest block point to the origin
    rho_lo = np.hypot(cx, cy)
    corners = [(xl + dx, yt - dy) for dx in (0.0, h) for dy in (0.0, h)]
    rho_hi = np.minimum(1.0, np.max([np.hypot(*c) for c in corners], axis=0))
    theta_lo = np.degrees(np.arcsin(np.clip(rho_lo, 0.0, 1.0)))
    theta_hi = np.degrees(np.arcsin(rho_hi))
    phi_mid = np.degrees(np.arctan2(yt - h / 2, xl + h / 2))
    rel = []
    for px, py in corners:
        d = (np.degrees(np.arctan2(py, px)) - phi_mid + 180.0) % 360.0 - 180.0
        rel.append(np.where(np.hypot(px, py) > 0, d, np.nan))  # a corner at the origin has no direction
    rel = np.array(rel)
    contains_origin = rho_lo == 0.0
    interior = contains_origin & (np.abs(xl + h / 2) < h / 2) & (np.abs(yt - h / 2) < h / 2)
    lo_rel = np.where(interior, -180.0, np.nanmin(rel, axis=0))
    hi_rel = np.where(interior, 180.0, np.nanmax(rel, axis=0))
    theta_c, phi_c = cell_angles(g)
    return CellGrid(
        kind="cartesian", resolution=r, pixel_cell=pixel_cell, n_pixels=n_pixels,
        theta_deg=theta_c.ravel(), phi_deg=phi_c.ravel(), theta_lo_deg=theta_lo.ravel(),
        theta_hi_deg=theta_hi.ravel(), phi_lo_deg=(phi_mid + lo_rel).ravel(), phi_hi_deg=(phi_mid + hi_rel).ravel(),
        solid_angle_sr=_block_solid_angle(g).ravel(), valid=valid, edge=edge,
        grazing=np.zeros(g * g, bool), grazing_from_deg=None)


# ----------------------------------------------------------------------------- batch errors
@dataclass(frozen=True, eq=False)
class DMEstimate:
    """Merged difference magnitudes per cell and their delete-one jackknife standard errors.

    ``f_pol``, ``f_nonpol``: ``(C, K)`` merged S0 BRDF [1/sr]; ``dm`` ``(C, K)``, ``adm`` ``(C,)``,
    ``mdm`` ``(C,)`` (dimensionless, NaN where ``f_pol <= 0`` or the cell is invalid);
    ``se_dm``, ``se_adm``, ``se_mdm``: their standard errors (``inf`` where some delete-one
    ``f_pol`` is 0, NaN where an input is not finite); ``se_f_pol`` ``(C, K)``: the jackknife error
    of ``f_pol`` itself (what decides a cell's place in the lobe); ``n_batches`` = B; ``n_hit`` =
    total hits.
    """

    f_pol: np.ndarray
    f_nonpol: np.ndarray
    dm: np.ndarray
    adm: np.ndarray
    mdm: np.ndarray
    se_dm: np.ndarray
    se_adm: np.ndarray
    se_mdm: np.ndarray
    n_batches: int
    n_hit: float
    se_f_pol: np.ndarray | None = None


def _jackknife_se(theta_del: np.ndarray) -> np.ndarray:
    """``sqrt((B-1)/B sum_b (theta_(-b) - mean_b theta_(-b))^2)`` over axis 0."""
    b = theta_del.shape[0]
    shifted = theta_del - theta_del[0]  # exactly 0 when all delete-one values agree
    s1 = shifted.sum(axis=0)
    s2 = np.einsum("b...,b...->...", shifted, shifted)
    return np.sqrt((b - 1) / b * np.clip(s2 - s1 * s1 / b, 0.0, None))


def dm_estimate(pol, nonpol, n_hit) -> DMEstimate:
    """``DM``, ``ADM``, ``MDM`` of merged batches with delete-one jackknife standard errors.

    ``pol``, ``nonpol``: ``(B, C, K)`` non-negative S0 BRDF of each independent batch binned to
    cells (:meth:`CellGrid.bin`); ``n_hit``: ``(B,)`` photons that hit the surface per batch.
    The merged image is ``f = sum_b n_b f_b / N`` (``N = sum n_b``) and the delete-one merge
    ``f_(-b) = (N f - n_b f_b) / (N - n_b)``.  With ``DM = |f_pol - f_nonpol| / f_pol``, its
    wavelength mean ``ADM`` and maximum ``MDM`` computed on every delete-one merge, the
    jackknife standard error of a statistic ``T`` is
    ``se = sqrt((B - 1) / B sum_b (T_(-b) - mean T_(-))^2)``.  Needs ``B >= 8``.
    Where a delete-one ``f_pol`` is 0 (all signal of a cell in one batch) the error is ``inf``.
    """
    pol, nonpol = np.asarray(pol, float), np.asarray(nonpol, float)
    n = np.asarray(n_hit, float)
    if pol.ndim != 3 or pol.shape != nonpol.shape:
        raise ValueError(f"pol {pol.shape} and nonpol {nonpol.shape} must both be (B, C, K)")
    b = pol.shape[0]
    if b < MIN_BATCHES:
        raise ValueError(f"the jackknife needs at least {MIN_BATCHES} batches, got {b}")
    if n.shape != (b,) or not np.all(np.isfinite(n) & (n > 0)):
        raise ValueError(f"n_hit must hold {b} finite positive hit counts, got shape {n.shape}")
    # wavelength-outermost memory: the wavelength mean and maximum of the (B, C, K) delete-one
    # maps then combine whole slabs instead of reducing many short rows (much faster for small K)
    pol_t, non_t = (np.ascontiguousarray(np.moveaxis(x, -1, 0)) for x in (pol, nonpol))  # (K, B, C)
    pol, nonpol = np.moveaxis(pol_t, 0, -1), np.moveaxis(non_t, 0, -1)  # (B, C, K) views
    total = n.sum()
    n3 = n[:, None, None]
    f_pol = ((n / total) @ pol_t).T
    f_non = ((n / total) @ non_t).T
    # delete-one sums N_(-b) f_(-b); DM is a ratio, so the factor 1 / (N - n_b) is left out
    pol_del = total * f_pol - n3 * pol
    non_del = total * f_non - n3 * nonpol
    n_pos = np.count_nonzero(pol > 0, axis=0)
    zero_del = (n_pos == 0) | ((n_pos == 1) & (pol > 0))  # (B, C, K): every other batch is 0 here
    pol_del[zero_del] = 0.0  # exact 0 instead of a rounding residue of the subtraction
    dm, adm, mdm = dm_maps(f_pol, f_non)
    dm_d, adm_d, mdm_d = dm_maps(pol_del, non_del)
    finite = np.all(np.isfinite(pol) & np.isfinite(nonpol), axis=0)  # (C, K)
    inf_k = zero_del.any(axis=0) & finite
    with np.errstate(invalid="ignore"):
        se_dm = np.where(inf_k, np.inf, _jackknife_se(dm_d))
        se_adm = np.where(inf_k.any(-1), np.inf, _jackknife_se(adm_d))
        se_mdm = np.where(inf_k.any(-1), np.inf, _jackknife_se(mdm_d))
        se_f = _jackknife_se(pol_del / (total - n)[:, None, None])
    se_dm[~finite] = np.nan
    se_adm[~finite.all(-1)] = np.nan
    se_mdm[~finite.all(-1)] = np.nan
    se_f[~finite] = np.nan
    return DMEstimate(f_pol=f_pol, f_nonpol=f_non, dm=dm, adm=adm, mdm=mdm, se_dm=se_dm, se_adm=se_adm,
                      se_mdm=se_mdm, n_batches=b, n_hit=float(total), se_f_pol=se_f)


# ----------------------------------------------------------------------------- the lobe maximum
@dataclass(frozen=True)
class MaxInterval:
    """Interval ``[low, high]`` for the maximum of a map over ``n_cells`` masked entries.

    ``value``: the maximum of the estimates; ``argmax``: its flat index in ``values`` (-1 when
    there is none); ``z``: the simultaneous per-entry quantile used.  All NaN for an empty mask.
    """

    value: float
    low: float
    high: float
    argmax: int
    n_cells: int
    z: float


def simultaneous_z(m: int, confidence: float = 0.95, dof: float | None = None) -> float:
    """Bonferroni quantile ``z = Q(1 - (1 - confidence) / (2 m))`` of Student's t with ``dof``
    degrees of freedom, or of the standard normal when ``dof`` is None."""
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    if dof is not None and not dof > 0:
        raise ValueError(f"dof must be > 0 or None, got {dof}")
    if m < 1:
        raise ValueError(f"the number of entries m must be >= 1, got {m}")
    q = 1.0 - (1.0 - confidence) / (2.0 * m)
    from scipy.special import ndtri, stdtrit  # here: a chunk job bins cells without importing scipy (~0.5 s)

    return float(ndtri(q) if dof is None else stdtrit(dof, q))


def max_interval(values, se, mask, confidence: float = 0.95, dof: float | None = None) -> MaxInterval:
    """Simultaneous interval for ``max`` of the true map over the masked entries.

    With ``z`` = :func:`simultaneous_z` for ``m`` = number of masked entries, every entry obeys
    ``|x_i - mu_i| <= z se_i`` at once with probability >= ``confidence``, hence
    ``max_i (x_i - z se_i) <= max_i mu_i <= max_i (x_i + z se_i)``: these are ``low`` and
    ``high``.  ``mask`` broadcasts against ``values`` (for MDM pass ``dm``, ``se_dm`` and
    ``mask[:, None]``: ``m`` = cells x wavelengths).  A masked entry with a non-finite value or
    a NaN/inf error carries no information: it contributes ``-inf`` to ``low`` and ``+inf`` to
    ``high`` (the upper bound becomes ``inf``); ``value`` is the maximum over finite entries.
    An ``se`` of 0 gives a zero-width bound for its entry, never an infinite significance.
    """
    x = np.asarray(values, float)
    s = np.asarray(se, float)
    if s.shape != x.shape:
        raise ValueError(f"se {s.shape} must have the shape of values {x.shape}")
    try:
        mask = np.broadcast_to(np.asarray(mask, bool), x.shape)
    except ValueError:
        raise ValueError(f"mask {np.shape(mask)} does not broadcast to values {x.shape}") from None
    m = int(mask.sum())
    if m == 0:
        simultaneous_z(1, confidence, dof)  # validates the arguments
        return MaxInterval(float("nan"), float("nan"), float("nan"), -1, 0, float("nan"))
    if np.any(s[mask] < 0):
        raise ValueError("standard errors must be >= 0")
    z = simultaneous_z(m, confidence, dof)
    known = mask & np.isfinite(x) & np.isfinite(s)
    xm, sm = x[mask], s[mask]
    lo = np.where(known[mask], xm - z * np.where(known[mask], sm, 0.0), -np.inf)
    hi = np.where(known[mask], xm + z * np.where(known[mask], sm, 0.0), np.inf)
    value, arg = masked_max(x, mask)
    return MaxInterval(value=value, low=float(lo.max()), high=float(hi.max()), argmax=arg, n_cells=m, z=z)


def lobe_intervals(est: DMEstimate, mask, confidence: float = 0.95) -> dict:
    """``{"adm": MaxInterval, "mdm": MaxInterval}`` over the lobe ``mask`` ``(C,)``, Student-t
    with ``B - 1`` degrees of freedom; MDM runs over the (cell, wavelength) pairs (its ``argmax``
    is ``cell * K + wavelength``)."""
    mask = np.asarray(mask, bool)
    dof = est.n_batches - 1
    return {"adm": max_interval(est.adm, est.se_adm, mask, confidence, dof),
            "mdm": max_interval(est.dm, est.se_dm, mask[:, None], confidence, dof)}


# ----------------------------------------------------------------------------- answers
def _check_targets(rel_half_width: float, decision_level: float):
    if not 0 < rel_half_width < 1:
        raise ValueError(f"rel_half_width must be in (0, 1), got {rel_half_width}")
    if not decision_level > 0:
        raise ValueError(f"decision_level must be > 0, got {decision_level}")


def classify(iv: MaxInterval, rel_half_width: float = 0.2, decision_level: float = 0.01):
    """``"resolved"`` when ``value > 0`` and ``[low, high]`` lies within ``value (1 +- rel_half_width)``;
    else ``"bounded"`` when ``high < decision_level``; else None (not answered yet; also for an
    empty interval).  A value of 0 with zero errors is "bounded" (``0 < decision_level``), not
    "resolved"."""
    _check_targets(rel_half_width, decision_level)
    if not np.isfinite(iv.high):  # empty (NaN) or an entry without information (inf)
        return None
    if iv.value > 0 and iv.low >= iv.value * (1 - rel_half_width) and iv.high <= iv.value * (1 + rel_half_width):
        return "resolved"
    if iv.high < decision_level:
        return "bounded"
    return None


def photons_to_answer(values, se, mask, photons: int, rel_half_width: float = 0.2, decision_level: float = 0.01,
                      margin: float = 1.2, dof: float | None = None, confidence: float = 0.95) -> int:
    """Predicted total photons for the cheaper answer, from ``1/sqrt(N)`` scaling of every entry's error.

    At ``N`` photons each masked entry keeps its value ``x_i`` and its standard error shrinks to
    ``se_i sqrt(photons / N)``; the interval is then :func:`max_interval` of those entries, as
    the campaign will compute it, and ``N`` is the smallest photon count (to 0.1 %, by
    bisection) whose interval :func:`classify` answers.  Scaling every entry on its own matters
    when the bound is set by another entry than the maximum (a noisy cell whose ``x + z se``
    exceeds the maximum's): that entry's bound falls towards its value, below the maximum, and
    a scaling of the interval's half-widths as a whole would ask for several times the photons.

    When the degrees of freedom ``dof`` (batches - 1) are given, the batches grow with the
    photons (``B(N) = (dof + 1) N / photons``), so the Student-t quantile shrinks too.

    Returns the smallest integer above ``margin N``; ``photons`` when the interval already
    answers; :data:`UNREACHABLE_PHOTONS` when no photon count answers (an empty mask, a masked
    entry without a finite value or error, an answer beyond ``photons * 1e12``).
    """
    _check_targets(rel_half_width, decision_level)
    if not photons > 0:
        raise ValueError(f"photons must be > 0, got {photons}")
    if not margin >= 1:
        raise ValueError(f"margin must be >= 1, got {margin}")
    se = np.asarray(se, float)

    def answers(n: float) -> bool:
        n_dof = None if dof is None else max((dof + 1) * n / photons - 1, dof)
        return classify(max_interval(values, se * np.sqrt(photons / n), mask, confidence, n_dof),
                        rel_half_width, decision_level) is not None

    return photons_until(answers, photons, margin)


def photons_until(answers, photons: int, margin: float = 1.2) -> int:
    """The smallest photon count ``N >= photons`` (to 0.1 %, by bisection) for which ``answers(N)``
    holds, times ``margin``, plus one; ``photons`` when ``answers(photons)`` already holds;
    :data:`UNREACHABLE_PHOTONS` beyond ``photons * 1e12``.  ``answers`` must be monotone in ``N``
    (an interval that narrows as the photons grow)."""
    if answers(photons):
        return int(photons)
    lo, hi = float(photons), 2.0 * photons
    while not answers(hi):  # the interval narrows as N grows: find an N that answers, then bisect
        lo, hi = hi, 8.0 * hi
        if hi > photons * 1e12:
            return UNREACHABLE_PHOTONS
    while hi > lo * 1.001:
        mid = np.sqrt(lo * hi)
        lo, hi = (lo, mid) if answers(mid) else (mid, hi)
    return int(np.floor(margin * hi)) + 1


def clear_of(iv: MaxInterval, levels) -> bool:
    """True when no level lies inside ``[low, high]`` (each level is decided: below ``low`` or
    above ``high``); False for an empty or uninformative interval."""
    if not (np.isfinite(iv.low) and np.isfinite(iv.high)):
        return False
    return all(not iv.low <= float(level) <= iv.high for level in levels)


def photons_to_clear(iv: MaxInterval, photons: int, levels, margin: float = 1.2) -> int:
    """Predicted total photons for ``[low, high]`` to exclude every level, from ``1/sqrt(N)``
    scaling of the half-widths (the value held fixed, as in :func:`photons_to_answer`).

    A level above the value is cleared when ``value + u s < level``:
    ``N = photons (u / (level - value))^2``; one below it when ``value - l s > level``:
    ``N = photons (l / (value - level))^2`` (``u = high - value``, ``l = value - low``,
    ``s = sqrt(photons / N)``).  Returns the smallest integer above ``margin`` times the largest
    of these over the levels inside the interval; ``photons`` when :func:`clear_of` holds;
    :data:`UNREACHABLE_PHOTONS` when a level equals the value or a half-width is not finite.
    """
    if not photons > 0:
        raise ValueError(f"photons must be > 0, got {photons}")
    if not margin >= 1:
        raise ValueError(f"margin must be >= 1, got {margin}")
    if clear_of(iv, levels):
        return int(photons)
    v, u, l = iv.value, iv.high - iv.value, iv.value - iv.low
    if not (np.isfinite(v) and np.isfinite(u) and np.isfinite(l)):
        return UNREACHABLE_PHOTONS
    need = [float(photons)]
    for level in levels:
        level = float(level)
        if not iv.low <= level <= iv.high:
            continue
        if level == v:
            return UNREACHABLE_PHOTONS
        need.append(photons * ((u / (level - v)) if level > v else (l / (v - level))) ** 2)
    n = margin * max(need)
    return int(np.floor(n)) + 1 if n < UNREACHABLE_PHOTONS else UNREACHABLE_PHOTONS
