"""Resampling simcore's Mueller-matrix BRDF onto the table of Mitsuba 3's ``measured_polarized``.

Pure, vectorised functions: the table's grid, the Rusinkiewicz angles and their inverse, the
plugin's Stokes frames, the change from simcore's sensor frames to them, the lookup of a
sensor image in a direction, the incidence interpolation, and a replica of the plugin's
multilinear lookup.  Running the simulations and writing the files is
:mod:`simcore.export.pbrdf_export`.

The layout, the frames and the mapping from simcore's conventions: docs/pbrdf.md and
docs/conventions.md, section 9.  In short, per table node ``(phi_d, theta_d, theta_h)`` with
``phi_h = 0``: ``w_src = cos theta_d h + sin theta_d u`` (towards the source) and
``w_out = cos theta_d h - sin theta_d u`` (the exit direction), ``h`` the half vector, ``u`` the
unit tangent at ``phi_d`` about it; both Stokes frames share ``e_x = u x h``
(``= normalise(w_src x w_out)``), the normal of the plane of reflection; ``e_y = k x e_x``;
``s3`` has Mitsuba's sign, minus simcore's (:data:`S3_SIGN`).
"""

from __future__ import annotations

import numpy as np

from ..frames import xy_axis
from ..optics.mueller import frame_rotation

#: the plugin reads exactly this many wavelengths (``wvls``, uint16 nm)
N_WAVELENGTHS = 5
#: ... and renders 450-650 nm (its ``wavelength`` parameter's range)
WAVELENGTH_RANGE_NM = (450.0, 650.0)
#: default ``(n_phi_d, n_theta_d, n_theta_h)``: 6 deg in phi_d, 2 deg in theta_d, 90 theta_h
#: nodes dense near 0; 252 540 nodes, 80.8 MB as float32
DEFAULT_GRID = (61, 46, 90)
#: the largest table the exporter writes (bytes of ``M``)
MAX_TABLE_BYTES = 100 * 10**6
#: Mitsuba's Stokes vector is simcore's with ``s3`` negated (docs/conventions.md, section 9):
#: ``M_mitsuba = D M_simcore D`` with ``D = diag(S3_SIGN)``
S3_SIGN = np.array([1.0, 1.0, 1.0, -1.0])


def incidence_angles_deg(k: int) -> np.ndarray:
    """The ``k`` incidence angles a table is filled from: the midpoints ``(j + 1/2) 90 deg / k``,
    ``j = 0..k-1`` of ``k`` equal bands of [0, 90) deg (beyond the outer ones the table holds
    the nearest run at the same half vector; at normal incidence the BRDF is flat in theta_i)."""
    return (np.arange(k) + 0.5) * 90.0 / k


def table_grid(n_phi_d: int, n_theta_d: int, n_theta_h: int):
    """The node positions in radians: ``phi_d`` uniform on [-pi, pi] (both ends, so the plugin's
    clamped lookup never leaves the table), ``theta_d`` uniform on [0, pi/2], ``theta_h`` on
    [0, pi/2] as ``(j / (n - 1))^2 pi/2`` (dense near the specular peak, like MERL's tables)."""
    phi_d = np.linspace(-np.pi, np.pi, n_phi_d)
    theta_d = np.linspace(0.0, np.pi / 2, n_theta_d)
    theta_h = (np.arange(n_theta_h) / (n_theta_h - 1)) ** 2 * (np.pi / 2)
    return phi_d, theta_d, theta_h


def table_bytes(grid) -> int:
    n_phi_d, n_theta_d, n_theta_h = grid
    return int(n_phi_d) * int(n_theta_d) * int(n_theta_h) * N_WAVELENGTHS * 16 * 4


def _normalise(v):
    """Unit vectors; NaN for zero vectors (e.g. the half vector of opposite directions)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / np.linalg.norm(v, axis=-1, keepdims=True)


def rusinkiewicz_directions(phi_d_rad, theta_d_rad, theta_h_rad):
    """``(w_src, w_out, e_x)`` (..., 3) of Rusinkiewicz angles with ``phi_h = 0`` (the inverse of
    :func:`directions_to_rusinkiewicz`): the direction towards the source, the exit direction, and
    the plugin's Stokes axis ``u x h`` of both beams."""
    pd, td, th = np.broadcast_arrays(*(np.asarray(a, float) for a in (phi_d_rad, theta_d_rad, theta_h_rad)))
    zero = np.zeros_like(th)
    h = np.stack([np.sin(th), zero, np.cos(th)], axis=-1)
    t = np.stack([np.cos(th), zero, -np.sin(th)], axis=-1)
    b = np.stack([zero, np.ones_like(th), zero], axis=-1)
    u = np.cos(pd)[..., None] * t + np.sin(pd)[..., None] * b
    w_src = np.cos(td)[..., None] * h + np.sin(td)[..., None] * u
    w_out = np.cos(td)[..., None] * h - np.sin(td)[..., None] * u
    return w_src, w_out, np.cross(u, h)


def directions_to_rusinkiewicz(w_src, w_out):
    """``(phi_d, theta_h, theta_d)`` in radians, as the plugin computes them from the direction
    towards the source and the exit direction (``phi_d`` in (-pi, pi])."""
    w_src, w_out = np.asarray(w_src, float), np.asarray(w_out, float)
    h = _normalise(w_src + w_out)
    n = np.array([0.0, 0.0, 1.0])
    b = _normalise(np.cross(np.broadcast_to(n, h.shape), h))
    t = _normalise(np.cross(b, h))
    theta_d = np.arccos(np.clip(np.sum(h * w_src, -1), -1, 1))
    theta_h = np.arccos(np.clip(h[..., 2], -1, 1))
    i_prj = _normalise(w_src - np.sum(w_src * h, -1, keepdims=True) * h)
    phi_d = np.arctan2(np.clip(np.sum(b * i_prj, -1), -1, 1), np.clip(np.sum(t * i_prj, -1), -1, 1))
    return phi_d, theta_h, theta_d


def plugin_axis(w_src, w_out, fallback=None):
    """The plugin's Stokes axis of both beams, ``normalise(w_src x w_out)``; ``fallback`` where
    the two directions are parallel (retro-reflection)."""
    c = np.cross(w_src, w_out)
    norm = np.linalg.norm(c, axis=-1, keepdims=True)
    ok = norm > 1e-9
    out = c / np.where(ok, norm, 1.0)
    if fallback is not None:
        out = np.where(ok, out, fallback)
    return out


def rotate_about_z(v, angle_rad):
    c, s = np.cos(angle_rad)[..., None], np.sin(angle_rad)[..., None]
    return np.concatenate([c * v[..., :1] - s * v[..., 1:2], s * v[..., :1] + c * v[..., 1:2], v[..., 2:]], axis=-1)


def to_incidence_plane(w_src, *vectors):
    """Rotate ``w_src`` and ``vectors`` about z so that the source lies at azimuth 180 deg
    (simcore's incidence, docs/conventions.md section 1); returns ``(theta_i_deg, w_src', vectors')``."""
    angle = np.pi - np.arctan2(w_src[..., 1], w_src[..., 0])
    rotated = [rotate_about_z(v, angle) for v in (w_src,) + vectors]
    theta_i_deg = np.degrees(np.arccos(np.clip(rotated[0][..., 2], -1.0, 1.0)))
    return (theta_i_deg, *rotated)


def incidence_weights(theta_i_deg, nodes_deg):
    """Linear interpolation in the incidence angle between the bracketing nodes, clamped at
    the outer ones: ``(lo, hi, w_hi)`` with the value ``(1 - w_hi) F[lo] + w_hi F[hi]``."""
    nodes = np.asarray(nodes_deg, float)
    if len(nodes) == 1:
        z = np.zeros(np.shape(theta_i_deg), int)
        return z, z, np.zeros(np.shape(theta_i_deg))
    t = np.clip(theta_i_deg, nodes[0], nodes[-1])
    lo = np.clip(np.searchsorted(nodes, t, side="right") - 1, 0, len(nodes) - 2)
    w_hi = (t - nodes[lo]) / (nodes[lo + 1] - nodes[lo])
    return lo, lo + 1, w_hi


def aligned_exit(theta_run_deg, h, w_out, use_aligned=None):
    """The exit direction of the run at incidence ``theta_run_deg`` (source at azimuth 180 deg)
    that shares the half vector ``h`` of the node: ``2 (w_src.h) h - w_src``, where it stays in
    the upper hemisphere and ``use_aligned`` (default everywhere) allows; the node's own exit
    direction ``w_out`` elsewhere.  Returns ``(w_src_run, w_out_run, aligned)``."""
    t = np.radians(np.asarray(theta_run_deg, float))
    w_src = np.stack(np.broadcast_arrays(-np.sin(t), np.zeros_like(t), np.cos(t)), axis=-1)
    w_src = np.broadcast_to(w_src, h.shape)
    cos_d = np.sum(w_src * h, -1, keepdims=True)
    reflected = 2.0 * cos_d * h - w_src
    ok = (cos_d[..., 0] > 0.0) & (reflected[..., 2] > 1e-6)
    if use_aligned is not None:
        ok &= use_aligned
    return w_src, np.where(ok[..., None], reflected, w_out), ok


def sensor_weights(w_out, resolution: int):
    """Bilinear weights of the four pixel centres around ``w_out`` on a sensor image
    (docs/conventions.md, section 6), pixels outside the unit disk left out and the rest
    renormalised: ``(flat pixel indices (n, 4), weights (n, 4))``; all weights 0 where no
    neighbour lies inside the disk."""
    r = resolution
    u = (w_out[..., 0] + 1.0) * r / 2.0 - 0.5  # column coordinate of pixel centres
    v = (1.0 - w_out[..., 1]) * r / 2.0 - 0.5  # row coordinate (row 0 at y = +1)
    j0, i0 = np.floor(u).astype(int), np.floor(v).astype(int)
    fu, fv = u - j0, v - i0
    idx, wts = [], []
    for di, dj, w in ((0, 0, (1 - fv) * (1 - fu)), (0, 1, (1 - fv) * fu), (1, 0, fv * (1 - fu)), (1, 1, fv * fu)):
        i, j = np.clip(i0 + di, 0, r - 1), np.clip(j0 + dj, 0, r - 1)
        xc, yc = -1.0 + (j + 0.5) * 2.0 / r, 1.0 - (i + 0.5) * 2.0 / r
        idx.append(i * r + j)
        wts.append(np.where(xc * xc + yc * yc < 1.0, w, 0.0))
    idx, wts = np.stack(idx, -1), np.stack(wts, -1)
    total = wts.sum(-1, keepdims=True)
    return idx, np.where(total > 0, wts / np.where(total > 0, total, 1.0), 0.0)


def rotate_mueller(m, c_out, s_out, c_in, s_in):
    """``R_out M R_in^T`` for Mueller matrices ``(..., 4, 4)`` (leading axes: nodes, then
    anything that broadcasts, e.g. wavelengths) with ``R = [[1,0,0,0],[0,c,s,0],[0,-s,c,0],[0,0,0,1]]``
    (docs/conventions.md, section 3); the angle arrays have the nodes' shape."""
    extra = m.ndim - 2 - np.ndim(c_out)
    def ex(a):
        return np.reshape(a, np.shape(a) + (1,) * (extra + 1))
    co, so, ci, si = ex(c_out), ex(s_out), ex(c_in), ex(s_in)
    out = m.copy()
    r1, r2 = m[..., 1, :], m[..., 2, :]
    out[..., 1, :] = co * r1 + so * r2
    out[..., 2, :] = -so * r1 + co * r2
    c1, c2 = out[..., :, 1].copy(), out[..., :, 2].copy()
    out[..., :, 1] = ci * c1 + si * c2
    out[..., :, 2] = -si * c1 + ci * c2
    return out


def sensor_to_plugin_rotations(w_src, w_out, e_plugin):
    """``(c_out, s_out, c_in, s_in)``: the frame rotations from simcore's sensor frames (rows:
    the exit direction's xyxy frame; columns: the incident beam's, ``e_x = -y``, the source at
    azimuth 180 deg) to the plugin's axis ``e_plugin`` of both beams."""
    k_in = -w_src
    e_in = np.broadcast_to(np.array([0.0, -1.0, 0.0]), w_src.shape)
    c_in, s_in = frame_rotation(e_in, e_plugin, k_in)
    c_out, s_out = frame_rotation(xy_axis(w_out), e_plugin, w_out)
    return c_out, s_out, c_in, s_in


def plugin_mueller(m_sensor, w_src, w_out, e_plugin):
    """Mueller matrices ``(n, ..., 4, 4)`` in simcore's sensor frames -> the plugin's frames and
    Stokes sign (``D R_out M R_in^T D``)."""
    rot = sensor_to_plugin_rotations(w_src, w_out, e_plugin)
    d = S3_SIGN[:, None] * S3_SIGN[None, :]
    return rotate_mueller(m_sensor, *rot) * d


def gather_image(image_flat, idx, wts):
    """Bilinear value of an image ``(R*R, ...)`` at lookups ``(idx, wts)`` of :func:`sensor_weights`."""
    vals = image_flat[idx]  # (n, 4, ...)
    return np.einsum("nk,nk...->n...", wts, vals)


def run_pixel_spread(image_flat, resolution, theta_run_deg, h, w_out_node, e_node, use_aligned=None):
    """Half the range of the four pixels that :func:`run_value` interpolates between, each in the
    node's plugin frames and times the same ``cos theta_i cos theta_o``: ``(n, K, 4, 4)``, a
    first-order bound on how far a pixel's average (what the sensor holds) is from the value at
    a direction inside it (what the table claims to hold)."""
    w_src, w_out, _ = aligned_exit(theta_run_deg, h, w_out_node, use_aligned)
    e = plugin_axis(w_src, w_out, fallback=e_node)
    idx, wts = sensor_weights(w_out, resolution)
    rot = sensor_to_plugin_rotations(w_src, w_out, e)
    vals = image_flat[idx]  # (n, 4, K, 4, 4)
    corners = np.stack([rotate_mueller(vals[:, c], *rot) for c in range(4)], axis=1)
    used = (wts > 0)[:, :, None, None, None]
    hi = np.where(used, corners, -np.inf).max(axis=1)
    lo = np.where(used, corners, np.inf).min(axis=1)
    spread = np.where(np.isfinite(hi - lo), (hi - lo) / 2.0, 0.0)
    return spread * (w_src[:, 2] * w_out[:, 2])[:, None, None, None]


def run_value(image_flat, resolution, theta_run_deg, h, w_out_node, e_node, use_aligned=None):
    """What the run at incidence ``theta_run_deg`` (its sensor image ``(R*R, K, 4, 4)`` in
    simcore's frames) gives for nodes with half vector ``h`` and exit direction ``w_out_node``
    (both after :func:`to_incidence_plane`): the plugin-frame Mueller matrices ``(n, K, 4, 4)``
    at the exit direction of :func:`aligned_exit`, times ``cos theta_i cos theta_o`` of that pair
    of directions (the quantity interpolated in the incidence angle, :func:`incidence_factor`)."""
    w_src, w_out, _ = aligned_exit(theta_run_deg, h, w_out_node, use_aligned)
    e = plugin_axis(w_src, w_out, fallback=e_node)
    idx, wts = sensor_weights(w_out, resolution)
    m = plugin_mueller(gather_image(image_flat, idx, wts), w_src, w_out, e)
    return m * (w_src[:, 2] * w_out[:, 2])[:, None, None, None]


def incidence_factor(theta_i_deg, w_out, thetas_deg, h, aligned):
    """``cos theta_i cos theta_o`` of nodes: the table interpolates ``f cos theta_i cos theta_o``
    between runs (for one facet reflection ``D F G / 4``, smooth in the incidence angle at a fixed
    half vector) and divides by this factor (:func:`run_value`).  Beyond the outer runs the factor
    is that run's own, so the table holds ``f`` there."""
    factor = np.cos(np.radians(theta_i_deg)) * w_out[..., 2]
    for outside, t in ((theta_i_deg < thetas_deg[0], thetas_deg[0]), (theta_i_deg > thetas_deg[-1], thetas_deg[-1])):
        sel = np.flatnonzero(outside)
        if len(sel):
            w_src_run, w_out_run, _ = aligned_exit(t, h[sel], w_out[sel], aligned[sel])
            factor[sel] = w_src_run[:, 2] * w_out_run[:, 2]
    return factor


#: nodes with a direction closer to the horizon than this cosine (0.06 deg) count as undefined
HORIZON_COS = 1e-3


def node_geometry(grid_rad):
    """Per node of the full grid (flattened, C order over ``(phi_d, theta_d, theta_h)``): whether
    reflection is defined (both directions above the horizon, :data:`HORIZON_COS`), and, in the incidence
    plane of :func:`to_incidence_plane`, ``theta_i_deg``, ``h``, ``w_out`` and the plugin axis."""
    pd, td, th = np.meshgrid(*grid_rad, indexing="ij")
    w_src, w_out, e = rusinkiewicz_directions(pd.ravel(), td.ravel(), th.ravel())
    h = _normalise(w_src + w_out)
    valid = (w_src[:, 2] > HORIZON_COS) & (w_out[:, 2] > HORIZON_COS)
    theta_i_deg, _, h, w_out, e = to_incidence_plane(w_src, h, w_out, e)
    return {"valid": valid, "theta_i_deg": theta_i_deg, "h": h, "w_out": w_out, "e": e}


def second_difference_error(table, axes=(0, 1, 2)):
    """A measured bound on the error of multilinear interpolation between nodes: per node, the sum
    over the grid axes of ``|f[i-1] - 2 f[i] + f[i+1]| / 8`` (the largest error of linear
    interpolation, ``h^2 |f''| / 8``, with ``h^2 f''`` estimated by the second difference;
    non-uniform theta_h spacing is treated as locally uniform).  NaN neighbours count as 0; at
    the ends of an axis the neighbouring node's estimate is used."""
    f = np.nan_to_num(np.asarray(table, np.float64))
    err = np.zeros_like(f)
    for ax in axes:
        if f.shape[ax] < 3:
            continue
        d2 = np.abs(np.diff(f, n=2, axis=ax)) / 8.0
        first = np.take(d2, [0], axis=ax)
        last = np.take(d2, [d2.shape[ax] - 1], axis=ax)
        err += np.concatenate([first, d2, last], axis=ax)
    return err


def table_lookup(axes_rad, table, phi_d, theta_d, theta_h):
    """The plugin's lookup (``Marginal2D::eval``): multilinear in ``(phi_d, theta_d, theta_h)``
    between the bracketing nodes, the weights clamped to [0, 1] at the table's ends; a NaN
    corner makes the value NaN (the plugin then returns 0).  ``table``: ``(P, D, H, ...)``."""
    pts = [np.asarray(a, float) for a in np.broadcast_arrays(phi_d, theta_d, theta_h)]
    idx, wts = [], []
    for nodes, x in zip(axes_rad, pts):
        nodes = np.asarray(nodes, float)
        i = np.clip(np.searchsorted(nodes, x, side="right") - 1, 0, len(nodes) - 2)
        w = np.clip((x - nodes[i]) / (nodes[i + 1] - nodes[i]), 0.0, 1.0)
        idx.append(i)
        wts.append(w)
    out = 0.0
    for a in (0, 1):
        for b in (0, 1):
            for c in (0, 1):
                w = (wts[0] if a else 1 - wts[0]) * (wts[1] if b else 1 - wts[1]) * (wts[2] if c else 1 - wts[2])
                v = table[idx[0] + a, idx[1] + b, idx[2] + c]
                out = out + np.reshape(w, w.shape + (1,) * (v.ndim - w.ndim)) * v
    return out


def reciprocal_node(n_phi_d: int) -> np.ndarray:
    """For each phi_d node of :func:`table_grid`, the node of ``phi_d + pi`` (source and exit
    swapped), modulo 2 pi; needs an odd ``n_phi_d`` (then ``pi`` is a whole number of steps)."""
    half = (n_phi_d - 1) // 2
    j = np.arange(n_phi_d)
    return np.where(j + half <= n_phi_d - 1, j + half, j - half)


#: ``Q = diag(1, 1, -1, 1)`` of Mueller reciprocity, ``M(o -> i) = Q M(i -> o)^T Q`` for frames that
#: keep ``e_x`` when the beam is reversed (the plugin's do: ``e_x = normalise(w_src x w_out)`` only
#: changes sign)
RECIPROCITY_Q = np.array([1.0, 1.0, -1.0, 1.0])
