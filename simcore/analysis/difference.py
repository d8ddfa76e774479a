"""Difference magnitudes between polarised and non-polarised BRDFs (paper §5).

Per analysis cell and wavelength ``DM_l = |f_pol - f_nonpol| / f_pol``; ``ADM`` = mean over
wavelengths, ``MDM`` = max over wavelengths.  ``f`` is the S0 BRDF image (all bounce orders).

Analysis grid.  The ``R x R`` sensor is rebinned to ``G x G`` cells (``G`` divides ``R``):
each cell is the mean of the sensor pixels of its block whose centres lie inside the unit
disk (the projected hemisphere; sensor pixels have equal projected solid angle, so this is
the projected-solid-angle average of the BRDF).  Cells without such a pixel are invalid.

Significant cells.  For a threshold ``t`` (1 %, 5 %, 10 %; 5 % is the headline), a cell is
significant when ``f_pol >= t * max(f_pol)`` at **every** wavelength (maxima per
wavelength).  A simulation reports the maximum ADM (and MDM) over significant cells.
(``thresholds_projected``: the same with the lobe defined on the sensor's projected image
``f_pol cos(theta_o)`` -- what the top-down sensor and a render show -- instead of the BRDF,
whose 1/cos growth towards the horizon shrinks the lobe of grazing incidence to a few cells.)

Noise floor (the one used to flag results): the *paired split-half* floor.  The chunks are
split into two independent halves A and B (see :mod:`simcore.analysis.merge`) with paired
differences ``d_A = f_pol^A - f_nonpol^A`` and ``d_B``.  The null image
``e = (d_A - d_B) sqrt(N_A N_B) / (N_A + N_B)`` has the same variance as the merged paired
difference ``d = (N_A d_A + N_B d_B) / (N_A + N_B)`` but zero mean, so running the very same
statistic on ``|e| / f_pol`` (same cells, same maximum over cells) gives the value the
maximum would take from noise alone.  A maximum below ``significance_ratio`` (default 3)
times its floor is flagged as not a result.  Also reported (not used for flags): the
*unpaired* floor, the same statistic between the two halves of one mode,
``|f_pol^A - f_pol^B| / f_pol`` -- what two independent half-size runs disagree by, i.e.
the noise an unpaired pol-vs-nonpol comparison would carry; it shows what the paired
estimator gains.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np

from ..sensor import pixel_directions, read_exr, wavelength_tag

DEFAULT_THRESHOLDS = (0.01, 0.05, 0.10)
HEADLINE = 0.05
CORE_FRACTION = 0.5  # "main specular lobe": f_pol >= 50 % of its maximum


# ----------------------------------------------------------------------------- grid
def rebin(images, grid: int, inside=None):
    """Mean of the inside-disk pixels of each ``R/grid`` block: ``(R, R, ...) -> (G, G, ...)``.

    Returns ``(binned, valid)``; invalid cells (no inside pixel) hold NaN.
    """
    images = np.asarray(images, float)
    r = images.shape[0]
    if images.shape[1] != r or r % grid:
        raise ValueError(f"sensor resolution {r} is not a multiple of the analysis grid {grid}")
    if inside is None:
        inside = pixel_directions(r)[2]
    b = r // grid
    extra = images.shape[2:]
    w = inside.astype(float).reshape(grid, b, grid, b)
    img = images.reshape((grid, b, grid, b) + extra)
    wsum = w.sum(axis=(1, 3))
    wexp = w.reshape(w.shape + (1,) * len(extra))
    total = (img * wexp).sum(axis=(1, 3))
    valid = wsum > 0
    with np.errstate(invalid="ignore", divide="ignore"):
        out = total / wsum.reshape(wsum.shape + (1,) * len(extra))
    out[~valid] = np.nan
    return out, valid


def cell_angles(grid: int):
    """``(theta_o, phi_o)`` in degrees of the analysis cell centres (sensor layout)."""
    x, y, _, _ = pixel_directions(grid)
    rho = np.sqrt(x * x + y * y)
    theta = np.degrees(np.arcsin(np.clip(rho, 0.0, 1.0)))
    phi = np.degrees(np.arctan2(y, x)) % 360.0
    return theta, phi


# ----------------------------------------------------------------------------- statistics
def dm_maps(f_pol, f_nonpol):
    """``DM (G, G, K)``, ``ADM (G, G)``, ``MDM (G, G)``; NaN where ``f_pol <= 0``."""
    f_pol = np.asarray(f_pol, float)
    with np.errstate(invalid="ignore", divide="ignore"):
        dm = np.where(f_pol > 0, np.abs(f_pol - np.asarray(f_nonpol, float)) / f_pol, np.nan)
    return dm, dm.mean(axis=-1), dm.max(axis=-1)


def significant_mask(f_pol, fraction: float, valid=None):
    """Cells where ``f_pol >= fraction * max(f_pol)`` at every wavelength."""
    f = np.nan_to_num(np.asarray(f_pol, float), nan=0.0)
    peak = f.reshape(-1, f.shape[-1]).max(axis=0)
    mask = np.all((f >= fraction * peak) & (peak > 0), axis=-1)
    if valid is not None:
        mask &= valid
    return mask


def masked_max(values, mask):
    """``(max, flat index)`` of ``values`` over ``mask`` (NaN, -1 when empty)."""
    v = np.where(mask & np.isfinite(values), values, -np.inf)
    if not np.isfinite(v).any():
        return float("nan"), -1
    i = int(np.argmax(v))
    return float(v.ravel()[i]), i


def paired_null(d_a, d_b, n_a, n_b):
    """Zero-mean image with the variance of the merged paired difference (module docstring)."""
    return (np.asarray(d_a, float) - np.asarray(d_b, float)) * np.sqrt(n_a * n_b) / (n_a + n_b)


def _threshold_stats(f_mask, adm, mdm, valid, noise, thresholds, significance_ratio, theta, phi, maps, prefix):
    """Max ADM/MDM (+ noise floors, location) over the cells where ``f_mask`` passes each threshold."""
    out = {}
    for t in thresholds:
        mask = significant_mask(f_mask, t, valid)
        maps[f"{prefix}mask_{t:g}"] = mask
        a_max, a_i = masked_max(adm, mask)
        m_max, _ = masked_max(mdm, mask)
        entry = {
            "n_cells": int(mask.sum()), "max_adm": a_max, "max_mdm": m_max,
            "mean_adm": float(np.nanmean(adm[mask])) if mask.any() else float("nan"),
            "argmax_theta_o_deg": float(theta.ravel()[a_i]) if a_i >= 0 else None,
            "argmax_phi_o_deg": float(phi.ravel()[a_i]) if a_i >= 0 else None,
        }
        if noise:
            entry["noise_paired_adm"] = masked_max(noise["paired"][0], mask)[0]
            entry["noise_paired_mdm"] = masked_max(noise["paired"][1], mask)[0]
            entry["noise_unpaired_adm"] = masked_max(noise["unpaired"][0], mask)[0]
            entry["noise_unpaired_mdm"] = masked_max(noise["unpaired"][1], mask)[0]
            for q in ("adm", "mdm"):
                floor = entry[f"noise_paired_{q}"]
                value = entry[f"max_{q}"]
                # a floor of exactly 0 with a maximum of 0 is no evidence of anything (not "infinitely significant")
                ratio = value / floor if floor and floor > 0 else (float("inf") if value > 0 else 0.0)
                entry[f"ratio_{q}"] = float(ratio)
                entry[f"significant_{q}"] = bool(np.isfinite(value) and value > 0 and ratio >= significance_ratio)
        out[f"{t:g}"] = entry
    return out


def analyse_images(f_pol, f_nonpol, halves=None, thresholds=DEFAULT_THRESHOLDS, significance_ratio=3.0,
                   single=None, f_projected=None):
    """All difference statistics of one simulation on the analysis grid.

    ``f_pol``, ``f_nonpol``: ``(G, G, K)`` (already rebinned; NaN = invalid cell);
    ``halves``: ``{"pol": (2,G,G,K), "nonpol": (2,G,G,K), "n_hit": (2,)}`` or None;
    ``single``: ``(f_pol_single, f_nonpol_single)`` for the single-scattering check;
    ``f_projected``: ``f_pol * cos(theta_o)`` on the grid (the sensor's projected image): when
    given, ``thresholds_projected`` repeats the statistics with the lobe defined on it.
    Returns ``(stats, maps)``.
    """
    g = f_pol.shape[0]
    valid = np.all(np.isfinite(f_pol), axis=-1)
    dm, adm, mdm = dm_maps(f_pol, f_nonpol)
    theta, phi = cell_angles(g)
    maps = {"dm": dm, "adm": adm, "mdm": mdm, "f_pol": f_pol, "f_nonpol": f_nonpol}
    noise = {}
    if halves is not None:
        n_a, n_b = (float(v) for v in halves["n_hit"])
        d = halves["pol"] - halves["nonpol"]
        e = paired_null(d[0], d[1], n_a, n_b)
        with np.errstate(invalid="ignore", divide="ignore"):
            dm_p = np.where(f_pol > 0, np.abs(e) / f_pol, np.nan)
            dm_u = np.where(f_pol > 0, np.abs(halves["pol"][0] - halves["pol"][1]) / f_pol, np.nan)
        noise = {"paired": (dm_p.mean(-1), dm_p.max(-1)), "unpaired": (dm_u.mean(-1), dm_u.max(-1))}
        maps.update(noise_paired_adm=noise["paired"][0], noise_paired_mdm=noise["paired"][1],
                    noise_unpaired_adm=noise["unpaired"][0])
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # invalid cells are all-NaN: their mean is NaN
        f_mean = np.nanmean(np.where(valid[..., None], f_pol, np.nan), axis=-1) if valid.any() else np.zeros((g, g))
    peak_val, peak_i = masked_max(f_mean, valid)
    stats = {
        "grid": g, "n_wavelengths": int(f_pol.shape[-1]),
        "peak": {"theta_o_deg": float(theta.ravel()[peak_i]) if peak_i >= 0 else None,
                 "phi_o_deg": float(phi.ravel()[peak_i]) if peak_i >= 0 else None, "f_pol": peak_val},
    }
    stats["thresholds"] = _threshold_stats(f_pol, adm, mdm, valid, noise, thresholds, significance_ratio, theta, phi, maps, "")
    if f_projected is not None:
        stats["thresholds_projected"] = _threshold_stats(f_projected, adm, mdm, valid, noise, thresholds,
                                                         significance_ratio, theta, phi, maps, "proj_")
    # where is the difference?  core = main specular lobe, rim = headline lobe minus core
    core = significant_mask(f_pol, CORE_FRACTION, valid)
    lobe = significant_mask(f_pol, min(thresholds), valid)
    rim = lobe & ~core
    stats["core_mean_adm"] = float(np.nanmean(adm[core])) if core.any() else float("nan")
    stats["rim_mean_adm"] = float(np.nanmean(adm[rim])) if rim.any() else float("nan")
    if single is not None:
        fs_pol, fs_non = single
        mask = significant_mask(fs_pol, 0.01, np.all(np.isfinite(fs_pol), axis=-1))
        dm_s = dm_maps(fs_pol, fs_non)[2]
        stats["single_scatter_max_dm"] = masked_max(dm_s, mask)[0]
    stats["significance_ratio"] = significance_ratio
    return stats, maps


# ----------------------------------------------------------------------------- files
def s0_stack(channels, wavelengths_nm, mode, order=None):
    mid = "" if order in (None, "all") else f"{order}."
    return np.stack([channels[f"{mode}.{mid}S0.{wavelength_tag(w)}"].astype(float) for w in wavelengths_nm], axis=-1)


def analyse_run(merged_dir, grid: int, thresholds=DEFAULT_THRESHOLDS, significance_ratio=3.0):
    """Statistics and maps of a merged run directory (``summary.json``, ``sensor.exr``, ``halves.npz``)."""
    merged_dir = Path(merged_dir)
    summary = json.loads((merged_dir / "summary.json").read_text())
    channels = read_exr(merged_dir / "sensor.exr")
    wl = summary["wavelengths_nm"]
    res = summary["sensor"]["resolution"]
    inside = pixel_directions(res)[2]
    cos_t = pixel_directions(res)[3]
    s0_pol = s0_stack(channels, wl, "pol")
    f_pol = rebin(s0_pol, grid, inside)[0]
    f_proj = rebin(s0_pol * cos_t[..., None], grid, inside)[0]
    f_non = rebin(s0_stack(channels, wl, "nonpol"), grid, inside)[0]
    single = (rebin(s0_stack(channels, wl, "pol", "single"), grid, inside)[0],
              rebin(s0_stack(channels, wl, "nonpol", "single"), grid, inside)[0])
    halves = None
    hp = merged_dir / "halves.npz"
    if hp.exists():
        h = np.load(hp)
        halves = {"n_hit": h["n_hit"],
                  "pol": np.stack([rebin(h["pol"][i], grid, inside)[0] for i in range(2)]),
                  "nonpol": np.stack([rebin(h["nonpol"][i], grid, inside)[0] for i in range(2)])}
    stats, maps = analyse_images(f_pol, f_non, halves, thresholds, significance_ratio, single, f_proj)
    layers = summary.get("layers", [])
    stats.update({
        "scene": summary.get("scene"), "theta_deg": summary["theta_deg"], "photons": summary["photons"],
        "n_hit": summary["counters"]["hit"], "wavelengths_nm": wl, "sensor_resolution": res, "layers": layers,
        "conductor": any(not str(l).startswith("dielectric") for l in layers),
        "traced_channels": summary.get("plan", {}).get("traced_channels"),
        "lost_sideways_fraction": summary["counters"]["lost_sideways"] / max(summary["counters"]["hit"], 1),
    })
    return stats, maps
