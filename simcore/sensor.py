"""Hemisphere sensor images: BRDF normalisation and OpenEXR files.

Image layout (both sensors): pixel centre ``(x, y) = (sin t cos p, sin t sin p)`` of the exit
direction on ``[-1, 1]^2``; column 0 at ``x = -1``, row 0 at ``y = +1`` (a top-down view
with x to the right).  The lower sensor uses the same layout for downward directions.

A pixel's projected solid angle is its area ``(2/R)^2``, so ``f = sum of weights /
(N_hit * (2/R)^2)`` is the BRDF (per steradian) for unit incident flux, directly.
Stokes components are stored in the ``xy`` frame of :mod:`simcore.frames` (SCATMECH's
"xyxy" for the scattered light).

Channel names (``{wl}`` like ``540nm``; ``lower.`` prefixes the lower sensor):

* ``pol.{order}.S{c}.{wl}`` - polarised Stokes component ``c = 0..3`` for unpolarised input,
  ``order`` = ``single`` (exactly one facet interaction) or ``multi`` (more);
* ``pol.{order}.M{r}{c}.{wl}`` - Mueller-matrix BRDF element (runs with ``--mueller``); the
  columns refer to the incident beam's ``xy`` frame;
* ``nonpol.{order}.S0.{wl}`` - non-polarised simulation;
* the same names without ``{order}.`` hold the sum of both orders.
"""

from __future__ import annotations

import numpy as np

from .io import atomic_path

ORDERS = ("single", "multi")


def wavelength_tag(wl_nm: float) -> str:
    return f"{wl_nm:g}nm"


def brdf_images(sums, n_hit: int, resolution: int, wavelengths_nm, traced_channels: int):
    """Normalise chunk sums into BRDF images.

    Returns ``{side: {"pol": (2, R, R, K, 4, m) or None, "nonpol": (2, R, R, K) or None}}``
    with ``K = len(wavelengths_nm)`` (a collapsed single traced channel is broadcast).
    """
    k = len(wavelengths_nm)
    norm = 1.0 / (max(n_hit, 1) * (2.0 / resolution) ** 2)
    out = {}
    for side in set(sums.pol) | set(sums.nonpol):
        entry = {"pol": None, "nonpol": None}
        if side in sums.pol:
            pol = sums.pol[side] * norm
            if traced_channels == 1 and k > 1:
                pol = np.broadcast_to(pol, pol.shape[:3] + (k,) + pol.shape[4:])
            entry["pol"] = pol
        if side in sums.nonpol:
            nonpol = sums.nonpol[side] * norm
            if traced_channels == 1 and k > 1:
                nonpol = np.broadcast_to(nonpol, nonpol.shape[:3] + (k,))
            entry["nonpol"] = nonpol
        out[side] = entry
    return out


def batch_images(batches, resolution: int, n_wavelengths: int) -> dict:
    """The per-batch S0 BRDF images of a run (``RunResult.sums.batches`` of :mod:`simcore.engine`).

    ``pol``, ``nonpol``: ``(B, R, R, K)`` float32, each batch normalised like ``sensor.exr``
    (weight sum / (N_hit,b * pixel area)), a collapsed traced channel broadcast to the K
    wavelengths (a read-only view, stride 0 along K, materialised only when written; absent when
    the run did not carry that mode); ``n_hit``: ``(B,)``.  The
    N_hit-weighted mean of the batches is the run's own image (to float32 rounding).
    """
    n_hit = np.array([b[0] for b in batches], np.int64)
    arrays = {"n_hit": n_hit}
    area = (2.0 / resolution) ** 2
    for i, mode in ((1, "pol"), (2, "nonpol")):
        if batches and batches[0][i] is not None:
            imgs = np.stack([b[i] / (max(n, 1) * area) for n, b in zip(n_hit, batches)])
            arrays[mode] = np.broadcast_to(imgs.astype(np.float32), imgs.shape[:3] + (n_wavelengths,))
    return arrays


def exr_channels(images, wavelengths_nm) -> dict:
    """Flatten BRDF images into named float32 channels (see module docstring)."""
    ch = {}
    for side, entry in images.items():
        prefix = "" if side == "up" else "lower."
        for ki, wl in enumerate(wavelengths_nm):
            tag = wavelength_tag(wl)
            if entry["pol"] is not None:
                pol = entry["pol"]
                m = pol.shape[-1]
                for r in range(4):
                    for c in range(m):
                        name = f"S{r}" if m == 1 else f"M{r}{c}"
                        per_order = [pol[o, :, :, ki, r, c] for o in range(2)]
                        for o, img in zip(ORDERS, per_order):
                            ch[f"{prefix}pol.{o}.{name}.{tag}"] = img.astype(np.float32)
                        ch[f"{prefix}pol.{name}.{tag}"] = (per_order[0] + per_order[1]).astype(np.float32)
            if entry["nonpol"] is not None:
                per_order = [entry["nonpol"][o, :, :, ki] for o in range(2)]
                for o, img in zip(ORDERS, per_order):
                    ch[f"{prefix}nonpol.{o}.S0.{tag}"] = img.astype(np.float32)
                ch[f"{prefix}nonpol.S0.{tag}"] = (per_order[0] + per_order[1]).astype(np.float32)
    return ch


def write_exr(path, channels: dict):
    """Write channels atomically (:func:`simcore.io.atomic_path`)."""
    import OpenEXR

    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with atomic_path(path) as tmp, OpenEXR.File(header, {k: np.ascontiguousarray(v) for k, v in channels.items()}) as f:
        f.write(str(tmp))


def read_exr(path) -> dict:
    """All channels of an EXR file as float32 arrays keyed by name."""
    import OpenEXR

    with OpenEXR.File(str(path)) as f:
        return {name: np.array(ch.pixels) for name, ch in f.channels().items()}


def pixel_directions(resolution: int):
    """Pixel-centre ``(x, y)`` grids, ``inside`` mask of the unit disk, and ``cos t``."""
    r = resolution
    c = -1.0 + (np.arange(r) + 0.5) * 2.0 / r
    x = np.broadcast_to(c[None, :], (r, r))
    y = np.broadcast_to(-c[:, None], (r, r))  # row 0 at y = +1
    rho2 = x * x + y * y
    inside = rho2 < 1.0
    cos_t = np.sqrt(np.clip(1.0 - rho2, 0.0, 1.0))
    return x, y, inside, cos_t


def stokes_from_channels(channels: dict, wavelengths_nm, mode="pol", order=None, side="up"):
    """Stack Stokes images ``(R, R, K, 4)`` for unpolarised input from EXR channels.

    For a Mueller run the Stokes vector is the first Mueller column.  For ``nonpol`` only
    ``s0`` exists; ``s1..s3`` are returned as 0.
    """
    prefix = "" if side == "up" else "lower."
    mid = "" if order in (None, "all") else f"{order}."
    first = next(iter(channels.values()))
    out = np.zeros(first.shape + (len(wavelengths_nm), 4))
    for ki, wl in enumerate(wavelengths_nm):
        tag = wavelength_tag(wl)
        for r in range(4 if mode == "pol" else 1):
            for name in (f"S{r}", f"M{r}0"):
                key = f"{prefix}{mode}.{mid}{name}.{tag}"
                if key in channels:
                    out[:, :, ki, r] = channels[key]
                    break
            else:
                raise KeyError(f"channel {prefix}{mode}.{mid}S{r}.{tag} not in sensor file")
    return out


def mueller_from_channels(channels: dict, wavelengths_nm, order=None, side="up"):
    """Mueller images ``(R, R, K, 4, 4)``, or None when the run has no Mueller channels."""
    prefix = "" if side == "up" else "lower."
    mid = "" if order in (None, "all") else f"{order}."
    if f"{prefix}pol.{mid}M00.{wavelength_tag(wavelengths_nm[0])}" not in channels:
        return None
    first = next(iter(channels.values()))
    out = np.zeros(first.shape + (len(wavelengths_nm), 4, 4))
    for ki, wl in enumerate(wavelengths_nm):
        for r in range(4):
            for c in range(4):
                out[:, :, ki, r, c] = channels[f"{prefix}pol.{mid}M{r}{c}.{wavelength_tag(wl)}"]
    return out
