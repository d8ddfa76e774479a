"""What accuracy costs in time: error measures and their Monte Carlo scaling fits.

Errors are measured on the coarse analysis grid of :mod:`simcore.analysis.difference`
(sensor rebinned to ``G x G`` cells over the projected disk):

* lobe error: relative L2 distance of the polarised S0 BRDF (all orders, all wavelengths)
  from a reference, over the cells where the reference is >= 5 % of its maximum;
* ADM noise floor: the paired split-half floor of the maximum ADM (``analyse_images``).

Monte Carlo errors fall as ``c / sqrt(t)``; :func:`fit_inverse_sqrt` fits ``c`` through the
origin in log space and :func:`time_to_reach` inverts it.
"""

from __future__ import annotations

import warnings

import numpy as np

from .difference import HEADLINE, analyse_images, rebin


def s0_images(summary):
    """``(f_pol, f_nonpol)`` S0 BRDF images ``(R, R, K)`` (all orders) of an in-memory run."""
    up = summary["_images"]["up"]
    f_pol = None if up["pol"] is None else up["pol"].sum(axis=0)[..., 0, 0]
    f_nonpol = None if up["nonpol"] is None else up["nonpol"].sum(axis=0)
    return f_pol, f_nonpol


def lobe_error(image, reference, grid: int, fraction: float = HEADLINE) -> float:
    """Relative L2 error of ``image`` against ``reference`` over the reference's lobe."""
    a, valid = rebin(image, grid)
    b, _ = rebin(reference, grid)
    peak = np.nanmax(b.reshape(-1, b.shape[-1]), axis=0)
    lobe = valid[..., None] & (b >= fraction * peak)
    diff = np.where(lobe, a - b, 0.0)
    ref = np.where(lobe, b, 0.0)
    return float(np.sqrt(np.sum(diff**2) / np.sum(ref**2)))


def merged_halves(half_a, half_b, grid: int):
    """Rebinned merged images and the halves' stack, from two in-memory half runs."""
    n = np.array([half_a["counters"]["hit"], half_b["counters"]["hit"]], float)
    w = n / n.sum()
    out = {}
    for mode, i in (("pol", 0), ("nonpol", 1)):
        stack = np.stack([rebin(s0_images(h)[i], grid)[0] for h in (half_a, half_b)])
        out[mode] = stack
        out[f"merged_{mode}"] = np.tensordot(w, stack, axes=1)
    out["n_hit"] = n
    return out


def adm_noise_floor(halves, fraction: float = HEADLINE):
    """``(max ADM, paired noise floor, unpaired noise floor)`` at the headline threshold."""
    stats, _ = analyse_images(halves["merged_pol"], halves["merged_nonpol"],
                              halves={"pol": halves["pol"], "nonpol": halves["nonpol"], "n_hit": halves["n_hit"]},
                              thresholds=(fraction,))
    e = stats["thresholds"][f"{fraction:g}"]
    return e["max_adm"], e["noise_paired_adm"], e["noise_unpaired_adm"]


def independent_noise_floor(pol_a, pol_b, nonpol_a, nonpol_b, f_pol, mask):
    """Max over ``mask`` of the ADM noise of a pol-vs-nonpol difference from independent runs.

    The null image ``((pol_a - pol_b) - (nonpol_a - nonpol_b)) / 2`` has the variance of the
    difference of the two merged independent estimates and zero mean.
    """
    e = np.abs((pol_a - pol_b) - (nonpol_a - nonpol_b)) / 2.0
    with np.errstate(invalid="ignore", divide="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # cells without any f_pol > 0: NaN, masked below
        adm = np.nanmean(np.where(f_pol > 0, e / f_pol, np.nan), axis=-1)
    v = np.where(mask & np.isfinite(adm), adm, -np.inf)
    return float(v.max()) if np.isfinite(v).any() else float("nan")


def fit_inverse_sqrt(times, errors) -> float:
    """``c`` of ``error = c / sqrt(t)`` by least squares in log space (points with error > 0)."""
    t, e = np.asarray(times, float), np.asarray(errors, float)
    ok = (t > 0) & (e > 0) & np.isfinite(e)
    if not ok.any():
        return float("nan")
    return float(np.exp(np.mean(np.log(e[ok]) + 0.5 * np.log(t[ok]))))


def time_to_reach(c: float, target: float) -> float:
    """Time at which ``c / sqrt(t)`` reaches ``target``."""
    return float((c / target) ** 2)
