"""Interval statistics (docs/statistics.md): cells, jackknife errors, the lobe maximum.

* :func:`polar_cells` partitions the projected disk exactly (every inside pixel in one cell,
  solid angles summing to 2 pi, pixel centres inside their cell's bounds) with a grazing band
  where bands are narrower than the limit; :func:`cartesian_cells` reproduces
  :func:`simcore.analysis.difference.rebin`.
* :func:`dm_estimate` agrees with a plain delete-one loop and its errors are calibrated.
* :func:`max_interval` covers a known true maximum at the stated confidence on synthetic maps
  (normal, skewed and heavy-tailed batch noise; B = 8, 16, 32), while the naive
  ``max(x) +- 1.96 se[argmax]`` under-covers; ``python tests/test_intervals.py`` prints the
  coverage table of docs/statistics.md.
* :func:`classify` and :func:`photons_to_answer` follow their definitions, and a zero error
  never means infinite significance.
"""

from __future__ import annotations

import dataclasses
import math
import sys

import numpy as np
import pytest
from scipy import stats

from simcore.analysis.difference import dm_maps, rebin
from simcore.analysis.intervals import (
    UNREACHABLE_PHOTONS, MaxInterval, cartesian_cells, classify, dm_estimate, lobe_intervals,
    max_interval, photons_to_answer, polar_cells, simultaneous_z,
)
from simcore.sensor import pixel_directions


def _pixel_angles(resolution):
    x, y, inside, _ = pixel_directions(resolution)
    theta = np.degrees(np.arcsin(np.clip(np.hypot(x, y), 0.0, 1.0)))
    return theta, np.degrees(np.arctan2(y, x)), inside


def _in_phi_range(phi, lo, hi):
    """``phi`` (any branch) within ``[lo, hi]`` modulo 360."""
    return (phi - lo + 1e-9) % 360.0 <= (hi - lo) + 2e-9


# ----------------------------------------------------------------------------- polar cells
@pytest.mark.parametrize("resolution", [64, 256])
def test_polar_cells_partition_the_disk(resolution):
    g = polar_cells(resolution)
    theta, phi, inside = _pixel_angles(resolution)
    assert g.kind == "polar" and g.resolution == resolution and g.pixel_cell.shape == (resolution,) * 2
    assert np.array_equal(g.pixel_cell >= 0, inside)
    assert np.array_equal(g.n_pixels, np.bincount(g.pixel_cell[inside], minlength=g.n_cells))
    assert math.isclose(g.solid_angle_sr.sum(), 2 * math.pi, rel_tol=1e-12)
    cell = g.pixel_cell[inside]
    assert np.all(theta[inside] >= g.theta_lo_deg[cell] - 1e-9)
    assert np.all(theta[inside] <= g.theta_hi_deg[cell] + 1e-9)
    assert np.all(_in_phi_range(phi[inside], g.phi_lo_deg[cell], g.phi_hi_deg[cell]))
    assert np.array_equal(g.valid, g.n_pixels >= 4)
    assert not g.edge.any()


def test_polar_bands_sectors_and_grazing_band():
    r, dtheta = 256, 5.0
    g = polar_cells(r, dtheta_deg=dtheta, min_band_width_px=2.0)
    lows = np.unique(g.theta_lo_deg)
    highs = np.unique(g.theta_hi_deg)
    width_px = (np.sin(np.radians(highs)) - np.sin(np.radians(lows))) * r / 2
    assert np.all(width_px >= 2.0)  # every band, the grazing one included, resolves theta
    tg = g.grazing_from_deg
    assert tg == 75.0  # [80, 85] is 1.46 px, [85, 90] 0.49 px, [80, 90] still 1.95 px at 256^2
    assert np.array_equal(g.grazing, g.theta_lo_deg >= tg)
    assert np.all(g.theta_hi_deg[g.grazing] == 90.0) and np.all(g.theta_lo_deg[g.grazing] == tg)
    for lo in lows:
        band = g.theta_lo_deg == lo
        n_phi = band.sum()
        if lo < tg:
            expect = max(1, round(2 * math.pi * math.sin(math.radians(lo + dtheta / 2)) / math.radians(dtheta)))
            assert g.theta_hi_deg[band][0] == lo + dtheta
        else:
            expect = int((g.theta_lo_deg == tg - dtheta).sum())  # as the band below
        assert n_phi == expect
        first = np.flatnonzero(band)[0]
        assert g.phi_deg[first] == 0.0 and g.phi_lo_deg[first] == -g.phi_hi_deg[first]
        assert np.allclose(g.phi_hi_deg[band] - g.phi_lo_deg[band], 360.0 / n_phi)
    # the cells are near-square below the grazing band: radial / azimuthal extent within 1.5x
    ok = ~g.grazing & (g.theta_lo_deg > 0)
    ratio = dtheta / ((g.phi_hi_deg - g.phi_lo_deg) * np.sin(np.radians(g.theta_deg)))
    assert np.all((ratio[ok] > 1 / 1.5) & (ratio[ok] < 1.5))


def test_polar_cells_without_grazing_band_and_small_cells():
    g = polar_cells(64, min_band_width_px=0.0)
    assert g.grazing_from_deg is None and not g.grazing.any() and g.theta_hi_deg.max() == 90.0
    g = polar_cells(16, dtheta_deg=10.0, min_band_width_px=0.0, min_pixels=4)
    assert (~g.valid).any() and np.array_equal(g.valid, g.n_pixels >= 4)
    odd = polar_cells(64, dtheta_deg=7.0)  # 7 does not divide 90: the last band before the merge is narrower
    assert math.isclose(odd.solid_angle_sr.sum(), 2 * math.pi, rel_tol=1e-12)


@pytest.mark.parametrize("kwargs, word", [
    ({"resolution": 1}, "resolution"), ({"resolution": 64, "dtheta_deg": 0.0}, "dtheta_deg"),
    ({"resolution": 64, "dtheta_deg": 95.0}, "dtheta_deg"), ({"resolution": 64, "min_pixels": 0}, "min_pixels"),
    ({"resolution": 64, "min_band_width_px": -1.0}, "min_band_width_px"),
])
def test_polar_cells_bad_input(kwargs, word):
    with pytest.raises(ValueError, match=word):
        polar_cells(**kwargs)


def test_bin_is_the_mean_over_each_cells_pixels():
    rng = np.random.default_rng(3)
    g = polar_cells(32, dtheta_deg=10.0, min_pixels=6)
    images = rng.random((2, 3, 32, 32, 4))
    out = g.bin(images)
    assert out.shape == (2, 3, g.n_cells, 4)
    for c in range(g.n_cells):
        if g.valid[c]:
            expect = images[..., g.pixel_cell == c, :].mean(axis=-2)
            np.testing.assert_allclose(out[..., c, :], expect, rtol=1e-12)
        else:
            assert np.all(np.isnan(out[..., c, :]))
    with pytest.raises(ValueError, match="32, 32, K"):
        g.bin(np.zeros((16, 16, 4)))


def test_bin_sums_float32_images_in_float64():
    """Batch images are float32 on disk; their cell means are accumulated in float64."""
    rng = np.random.default_rng(4)
    g = polar_cells(32, dtheta_deg=10.0, min_pixels=6)
    images = (rng.random((3, 32, 32, 2)) * 1e3).astype(np.float32)
    out = g.bin(images)
    assert out.dtype == np.float64
    np.testing.assert_allclose(out, g.bin(images.astype(np.float64)), rtol=1e-14, equal_nan=True)
    np.testing.assert_array_equal(g.bin(images.astype(np.int64)), g.bin(images.astype(np.int64).astype(float)))


def test_bin_of_one_channel_broadcast_to_k_wavelengths_is_the_bin_of_its_copy():
    """A run that traces one channel for K wavelengths hands over a stride-0 view along K; it is
    binned once and broadcast, with the numbers of binning the materialised images."""
    from simcore.analysis.merge import batch_halves

    rng = np.random.default_rng(5)
    g = polar_cells(32, dtheta_deg=10.0, min_pixels=6)
    one = (rng.random((4, 32, 32, 1)) * 1e3).astype(np.float32)
    view = np.broadcast_to(one, (4, 32, 32, 3))
    assert view.strides[-1] == 0
    np.testing.assert_array_equal(g.bin(view), g.bin(view.copy()))
    n_hit = np.array([10, 12, 11, 9])
    fast, full = batch_halves({"pol": view, "n_hit": n_hit}), batch_halves({"pol": view.copy(), "n_hit": n_hit})
    assert fast["pol"].shape == full["pol"].shape == (2, 32, 32, 3)
    np.testing.assert_array_equal(fast["pol"], full["pol"])


# ----------------------------------------------------------------------------- cartesian cells
def test_cartesian_cells_reproduce_rebin():
    rng = np.random.default_rng(4)
    r, grid = 64, 16
    c = cartesian_cells(r, grid)
    images = rng.random((r, r, 3))
    expect, valid = rebin(images, grid)
    assert c.kind == "cartesian" and c.grazing_from_deg is None and not c.grazing.any()
    assert np.array_equal(c.valid, valid.ravel())
    np.testing.assert_allclose(c.bin(images), expect.reshape(-1, 3), rtol=1e-12, equal_nan=True)
    np.testing.assert_allclose(c.bin(images[None])[0], expect.reshape(-1, 3), rtol=1e-12, equal_nan=True)


def test_cartesian_edge_cells_and_bounds():
    r, grid = 64, 16
    c = cartesian_cells(r, grid)
    out = np.pad(~c.valid.reshape(grid, grid), 1, constant_values=True)
    for i in range(grid):
        for j in range(grid):
            k = i * grid + j
            assert c.edge[k] == (c.valid[k] and bool(out[i:i + 3, j:j + 3].any()))
    assert c.edge.any() and (c.valid & ~c.edge).any()
    theta, phi, inside = _pixel_angles(r)
    cell = c.pixel_cell[inside]
    assert np.all((theta[inside] >= c.theta_lo_deg[cell] - 1e-9) & (theta[inside] <= c.theta_hi_deg[cell] + 1e-9))
    assert np.all(_in_phi_range(phi[inside], c.phi_lo_deg[cell], c.phi_hi_deg[cell]))


def _ray_solid_angle(x0, x1, y0, y1, n=200_000):
    """Solid angle of the hemisphere above ``[x0, x1] x [y0, y1]`` in polar form:
    ``int dphi [sqrt(1 - rho_in^2) - sqrt(1 - rho_out^2)]`` along each ray (rho clipped at 1)."""
    phi = (np.arange(n) + 0.5) * 2 * np.pi / n
    c, s = np.cos(phi), np.sin(phi)
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.sort([x0 / c, x1 / c], axis=0)
        ty = np.sort([y0 / s, y1 / s], axis=0)
    t_in = np.clip(np.maximum(tx[0], ty[0]), 0.0, 1.0)
    t_out = np.clip(np.minimum(tx[1], ty[1]), 0.0, 1.0)
    ok = t_out > t_in
    g = np.sqrt(1 - t_in[ok] ** 2) - np.sqrt(1 - t_out[ok] ** 2)
    return g.sum() * 2 * np.pi / n


def test_cartesian_solid_angles():
    grid = 16
    c = cartesian_cells(64, grid)
    assert math.isclose(c.solid_angle_sr.sum(), 2 * math.pi, rel_tol=1e-12)
    h = 2.0 / grid
    # inside, at the rim, a sliver, the top edge of the disk, one straddling the x axis
    for i, j in [(5, 6), (1, 3), (0, 5), (0, 7), (7, 15)]:
        expect = _ray_solid_angle(-1 + j * h, -1 + (j + 1) * h, 1 - (i + 1) * h, 1 - i * h)
        got = c.solid_angle_sr[i * grid + j]
        assert abs(got - expect) <= 1e-5 * max(expect, 1e-2), (i, j, got, expect)
    with pytest.raises(ValueError, match="multiple"):
        cartesian_cells(64, 12)


# ----------------------------------------------------------------------------- jackknife
def _loop_estimate(pol, nonpol, n_hit):
    """Delete-one jackknife by re-merging the remaining batches (reference for dm_estimate)."""
    b = len(n_hit)
    merged = [np.average(x, axis=0, weights=n_hit) for x in (pol, nonpol)]
    stats_del = []
    for i in range(b):
        keep = np.arange(b) != i
        fp = np.average(pol[keep], axis=0, weights=n_hit[keep])
        fn = np.average(nonpol[keep], axis=0, weights=n_hit[keep])
        stats_del.append(dm_maps(fp, fn))
    se = [np.sqrt((b - 1) / b * np.sum((np.array(t) - np.mean(t, axis=0)) ** 2, axis=0)) for t in zip(*stats_del)]
    return merged, dm_maps(*merged), se


def test_dm_estimate_matches_a_delete_one_loop():
    rng = np.random.default_rng(5)
    b, c, k = 9, 20, 3
    pol = rng.uniform(1.0, 2.0, (b, c, k))
    nonpol = pol * rng.uniform(0.8, 1.1, (b, c, k))
    n_hit = rng.integers(500, 1500, b).astype(float)
    est = dm_estimate(pol, nonpol, n_hit)
    (fp, fn), (dm, adm, mdm), (se_dm, se_adm, se_mdm) = _loop_estimate(pol, nonpol, n_hit)
    np.testing.assert_allclose(est.f_pol, fp, rtol=1e-12)
    np.testing.assert_allclose(est.f_nonpol, fn, rtol=1e-12)
    for got, want in ((est.dm, dm), (est.adm, adm), (est.mdm, mdm), (est.se_dm, se_dm), (est.se_adm, se_adm),
                      (est.se_mdm, se_mdm)):
        np.testing.assert_allclose(got, want, rtol=1e-8)
    assert est.n_batches == b and est.n_hit == n_hit.sum()


def test_dm_estimate_inf_and_nan_errors():
    b = 8
    pol = np.ones((b, 4, 2))
    nonpol = 0.9 * pol
    pol[:, 1, 0] = 0.0
    pol[3, 1, 0] = 2.0  # cell 1, wavelength 0: all its signal in batch 3
    pol[:, 2, :] = 0.0  # cell 2: no signal at all
    nonpol[:, 2, :] = 0.0
    pol[5, 3, 1] = np.nan  # cell 3: an invalid value
    est = dm_estimate(pol, nonpol, np.full(b, 100.0))
    assert np.isfinite(est.dm[1, 0]) and est.se_dm[1, 0] == np.inf and np.isfinite(est.se_dm[1, 1])
    assert est.se_adm[1] == np.inf and est.se_mdm[1] == np.inf
    assert np.all(np.isnan(est.dm[2])) and np.all(est.se_dm[2] == np.inf) and est.se_adm[2] == np.inf
    assert np.isnan(est.se_dm[3, 1]) and np.isnan(est.se_adm[3]) and np.isnan(est.se_mdm[3])
    assert np.all(est.se_dm[0] == 0.0)  # identical batches: no spread, and no division by it anywhere


@pytest.mark.parametrize("shapes, n_hit, word", [
    (((7, 3, 2), (7, 3, 2)), np.ones(7), "at least 8 batches"),
    (((8, 3, 2), (8, 3, 3)), np.ones(8), r"\(B, C, K\)"),
    (((8, 3), (8, 3)), np.ones(8), r"\(B, C, K\)"),
    (((8, 3, 2), (8, 3, 2)), np.ones(7), "n_hit"),
    (((8, 3, 2), (8, 3, 2)), np.r_[np.ones(7), 0.0], "n_hit"),
])
def test_dm_estimate_bad_input(shapes, n_hit, word):
    with pytest.raises(ValueError, match=word):
        dm_estimate(np.ones(shapes[0]), np.ones(shapes[1]), n_hit)


# ----------------------------------------------------------------------------- synthetic campaign
N_CELLS, N_WL = 200, 2
SE_DM = 0.004  # standard error of a merged per-wavelength DM
SIGMA_COMMON = 0.2  # per-batch relative noise shared by both modes (same photon paths)
SKEW_PHOTONS = 16  # skewed noise: mean of 16 exponential photon weights (skewness 2/sqrt(16) = 0.5)


def true_dm(scenario):
    """``(C, K)`` true DM: ``peak`` = a bump to 0.05 on a 0.01 background; ``plateau`` = half the
    cells a bump, half flat at the bump's maximum 0.05; ``null`` = no difference at all."""
    i = np.arange(N_CELLS)[:, None]
    k = np.arange(N_WL)[None, :]
    if scenario == "peak":
        return (0.01 + 0.04 * np.exp(-((i - N_CELLS / 2) / 10.0) ** 2)) * (1 + 0.1 * (k - 1))
    if scenario == "plateau":
        return np.where(i < N_CELLS / 2, 0.01 + 0.04 * np.exp(-((i - N_CELLS / 4) / 10.0) ** 2), 0.05) + 0 * k
    return np.zeros((N_CELLS, N_WL))


def unit_noise(kind, rng, shape, photons=SKEW_PHOTONS):
    """Zero-mean unit-variance batch noise: normal, skewed (standardised mean of ``photons``
    exponential weights, skewness ``2/sqrt(photons)``) or heavy-tailed (Student t, 3 dof)."""
    if kind == "normal":
        return rng.standard_normal(shape)
    if kind == "skewed":
        return (rng.gamma(photons, 1.0, shape) - photons) / math.sqrt(photons)
    if kind == "heavy":
        return rng.standard_t(3, shape) / math.sqrt(3.0)
    raise ValueError(kind)


def synthetic_batches(dm, kind, n_batches, n_repeats, rng, photons=SKEW_PHOTONS):
    """Paired batches ``(B, n_repeats * C, K)`` of independent repeats side by side, and ``n_hit``.

    ``pol_b = f c_b`` and ``nonpol_b = f (1 - dm) c_b + f s_b h_b`` with a lobe profile ``f``, a
    log-normal factor ``c_b`` common to both modes and the paired noise ``h_b``; ``s_b`` makes
    the merged DM's standard error ``SE_DM`` for unequal batch sizes ``n_b``.
    """
    n_hit = rng.integers(9000, 11001, n_batches).astype(float)
    scale = SE_DM * np.sqrt(n_hit.sum() / n_hit)[:, None, None]
    f = np.tile(1.0 + 20.0 * np.exp(-((np.arange(N_CELLS) - N_CELLS / 2) / 60.0) ** 2), n_repeats)[:, None]
    shape = (n_batches, n_repeats * N_CELLS)
    common = np.exp(SIGMA_COMMON * rng.standard_normal(shape + (1,)) - SIGMA_COMMON ** 2 / 2)
    pol = np.broadcast_to(f * common, shape + (N_WL,))
    nonpol = f * (1 - np.tile(dm, (n_repeats, 1))) * common + f * scale * unit_noise(kind, rng, shape + (N_WL,), photons)
    return pol, nonpol, n_hit


PER_CELL = ("f_pol", "f_nonpol", "dm", "adm", "mdm", "se_dm", "se_adm", "se_mdm")
SCENARIOS = ("peak", "plateau", "null")
NOISES = ("normal", "skewed", "heavy")


def coverage(scenario, kind, n_batches, n_repeats=300, seed=0, photons=SKEW_PHOTONS, chunk=50):
    """Fractions of repeats whose interval covers the true maximum: simultaneous ADM, naive ADM
    (``max +- 1.96 se[argmax]``), simultaneous MDM; and the mean ADM half-width."""
    rng = np.random.default_rng([seed, n_batches, NOISES.index(kind), SCENARIOS.index(scenario), photons])
    dm = true_dm(scenario)
    true_adm, true_mdm = dm.mean(-1).max(), dm.max()
    lobe = np.ones(N_CELLS, bool)
    hits = np.zeros(3)
    width = 0.0
    for start in range(0, n_repeats, chunk):
        n = min(chunk, n_repeats - start)
        est = dm_estimate(*synthetic_batches(dm, kind, n_batches, n, rng, photons))
        for r in range(n):
            cells = slice(r * N_CELLS, (r + 1) * N_CELLS)
            sub = dataclasses.replace(est, **{f: getattr(est, f)[cells] for f in PER_CELL})
            iv = lobe_intervals(sub, lobe)
            adm, mdm = iv["adm"], iv["mdm"]
            half = 1.96 * sub.se_adm[adm.argmax]
            hits += (adm.low <= true_adm <= adm.high, abs(adm.value - true_adm) <= half,
                     mdm.low <= true_mdm <= mdm.high)
            width += (adm.high - adm.low) / 2
    return (*(hits / n_repeats), width / n_repeats)


def _binomial_floor(p, n):
    return p - 3 * math.sqrt(p * (1 - p) / n)


@pytest.mark.parametrize("kind", ["normal", "skewed", "heavy"])
@pytest.mark.parametrize("n_batches", [8, 16, 32])
def test_simultaneous_interval_covers_the_true_maximum(n_batches, kind):
    n_repeats = 300
    floor = _binomial_floor(0.95, n_repeats)
    for scenario in ("peak", "plateau"):
        adm, naive, mdm, _ = coverage(scenario, kind, n_batches, n_repeats)
        assert adm >= floor, f"{scenario}: ADM interval covers {adm:.3f} < {floor:.3f}"
        assert mdm >= floor, f"{scenario}: MDM interval covers {mdm:.3f} < {floor:.3f}"
        if scenario == "plateau":  # many cells at the maximum: the max of their noise is biased up
            assert naive < floor, f"naive max +- 1.96 se covers {naive:.3f}, not below {floor:.3f}"


def test_jackknife_errors_are_calibrated():
    """Per cell, ``(adm - true) / se_adm`` behaves as Student t with B - 1 dof (normal noise)."""
    b, n_repeats = 16, 60
    rng = np.random.default_rng(11)
    dm = true_dm("plateau")
    est = dm_estimate(*synthetic_batches(dm, "normal", b, n_repeats, rng))
    flat = np.tile(np.arange(N_CELLS) >= N_CELLS / 2, n_repeats)  # DM 0.05, far from 0
    t = (est.adm[flat] - dm.mean(-1).max()) / est.se_adm[flat]
    inside = np.mean(np.abs(t) <= stats.t.ppf(0.975, b - 1))
    n = t.size
    assert abs(inside - 0.95) <= 3 * math.sqrt(0.95 * 0.05 / n), f"{inside:.4f} of {n} within the 95 % t bound"


# ----------------------------------------------------------------------------- max_interval
def test_simultaneous_z():
    assert math.isclose(simultaneous_z(1), stats.norm.ppf(0.975), rel_tol=1e-12)
    assert math.isclose(simultaneous_z(50, 0.9, dof=7), stats.t.ppf(1 - 0.1 / 100, 7), rel_tol=1e-10)
    assert simultaneous_z(100) > simultaneous_z(10) and simultaneous_z(10, dof=7) > simultaneous_z(10)
    for bad in ({"confidence": 1.0}, {"confidence": 0.0}, {"dof": 0}):
        with pytest.raises(ValueError):
            simultaneous_z(10, **bad)


def test_max_interval_bounds_and_special_values():
    x = np.array([0.1, 0.3, 0.25, 0.9])
    se = np.array([0.01, 0.02, 0.1, 0.0])
    mask = np.array([True, True, True, False])
    iv = max_interval(x, se, mask)
    z = simultaneous_z(3)
    assert iv == MaxInterval(0.3, max(x[:3] - z * se[:3]), max(x[:3] + z * se[:3]), 1, 3, z)
    assert iv.high == 0.25 + z * 0.1  # a lower cell with a larger error can hold the upper bound
    # an entry without information opens the upper bound, never narrows anything
    iv_nan = max_interval(np.r_[x[:3], np.nan], se, np.ones(4, bool))
    assert iv_nan.high == np.inf and iv_nan.value == 0.3 and iv_nan.low == max(x[:3] - iv_nan.z * se[:3])
    iv_inf = max_interval(x, np.r_[se[:3], np.inf], np.ones(4, bool))
    assert iv_inf.high == np.inf and iv_inf.value == 0.9 and iv_inf.argmax == 3
    assert iv_inf.low == max(x[:3] - iv_inf.z * se[:3])
    # zero errors: a zero-width bound, not an infinite significance
    iv0 = max_interval(np.zeros(5), np.zeros(5), np.ones(5, bool))
    assert (iv0.value, iv0.low, iv0.high) == (0.0, 0.0, 0.0)
    empty = max_interval(x, se, np.zeros(4, bool))
    assert empty.n_cells == 0 and empty.argmax == -1
    assert all(math.isnan(v) for v in (empty.value, empty.low, empty.high, empty.z))
    with pytest.raises(ValueError, match=">= 0"):
        max_interval(x, -se, mask)
    with pytest.raises(ValueError, match="shape"):
        max_interval(x, se[:3], mask)
    with pytest.raises(ValueError, match="broadcast"):
        max_interval(x, se, mask[:3])


def test_mdm_runs_over_cell_wavelength_pairs():
    rng = np.random.default_rng(6)
    b, c, k = 8, 10, 4
    pol = rng.uniform(1.0, 2.0, (b, c, k))
    est = dm_estimate(pol, pol * rng.uniform(0.7, 1.0, (b, c, k)), np.full(b, 1000.0))
    lobe = np.zeros(c, bool)
    lobe[2:7] = True
    iv = lobe_intervals(est, lobe)
    assert iv["mdm"].n_cells == 5 * k and iv["adm"].n_cells == 5
    assert iv["mdm"].z == simultaneous_z(5 * k, 0.95, b - 1) and iv["adm"].z == simultaneous_z(5, 0.95, b - 1)
    cell, wl = divmod(iv["mdm"].argmax, k)
    assert lobe[cell] and iv["mdm"].value == est.dm[cell, wl] == est.mdm[lobe].max()
    assert iv["adm"].value == est.adm[lobe].max()


# ----------------------------------------------------------------------------- answers
def _iv(value, low, high):
    return MaxInterval(value, low, high, 0, 10, 3.0)


def test_classify():
    assert classify(_iv(0.05, 0.045, 0.058)) == "resolved"
    assert classify(_iv(0.05, 0.035, 0.058)) is None  # lower half-width 30 %
    assert classify(_iv(0.004, 0.0, 0.009)) == "bounded"
    assert classify(_iv(0.004, 0.0, 0.011)) is None
    assert classify(_iv(0.005, 0.0045, 0.0055)) == "resolved"  # both hold: the value is resolved
    assert classify(_iv(0.0, 0.0, 0.0)) == "bounded"  # noise-free, no difference: 0 < 0.01, not "resolved"
    assert classify(_iv(0.0, 0.0, 0.0), decision_level=1e-12) == "bounded"
    assert classify(_iv(0.05, 0.05, 0.05)) == "resolved"  # noise-free difference
    assert classify(_iv(0.004, 0.0, np.inf)) is None
    assert classify(max_interval(np.ones(3), np.ones(3), np.zeros(3, bool))) is None
    assert classify(_iv(0.3, 0.28, 0.33), rel_half_width=0.1, decision_level=0.5) == "resolved"
    for bad in ({"rel_half_width": 0.0}, {"rel_half_width": 1.0}, {"decision_level": 0.0}):
        with pytest.raises(ValueError):
            classify(_iv(0.05, 0.04, 0.06), **bad)


def _answer_at(values, se, mask, photons, n, dof=None):
    """What classify says of the interval at ``n`` photons: every error scaled by sqrt(photons / n),
    with ``(dof + 1) n / photons - 1`` degrees of freedom when ``dof`` is given."""
    n_dof = None if dof is None else (dof + 1) * n / photons - 1
    return classify(max_interval(np.asarray(values, float), np.asarray(se, float) * math.sqrt(photons / n), mask, 0.95, n_dof))


@pytest.mark.parametrize("x, se, answer, closed_form", [
    # one entry, z = 1.96: resolved needs 1.96 se s <= 0.2 x, bounded needs x + 1.96 se s < 0.01
    (0.05, 0.01, "resolved", (1.96 * 0.01 / (0.2 * 0.05)) ** 2),
    (0.002, 0.005, "bounded", (1.96 * 0.005 / (0.01 - 0.002)) ** 2),
    (0.008, 0.004, "bounded", (1.96 * 0.004 / (0.01 - 0.008)) ** 2),
])
def test_photons_to_answer_scaling(x, se, answer, closed_form):
    photons, mask = 10**6, np.ones(1, bool)
    n = photons_to_answer([x], [se], mask, photons, margin=1.0)
    z = simultaneous_z(1)
    assert n == pytest.approx(photons * closed_form * (z / 1.96) ** 2, rel=0.002)
    assert _answer_at([x], [se], mask, photons, n) == answer
    assert _answer_at([x], [se], mask, photons, 0.99 * n) is None  # to the bisection's 0.1 %, 1 % fewer do not answer
    assert abs(photons_to_answer([x], [se], mask, photons, margin=1.2) - 1.2 * n) <= 2


def test_photons_to_answer_scales_each_entry():
    """A noisy entry below the maximum sets the upper bound now; with more photons its bound falls
    towards its own value, so far fewer photons answer than a scaling of the interval's
    half-widths as a whole predicts."""
    photons = 10**6
    x, se, mask = np.array([0.05, 0.03]), np.array([0.002, 0.03]), np.ones(2, bool)
    iv = max_interval(x, se, mask)
    assert iv.high == pytest.approx(0.03 + iv.z * 0.03)  # the noisy entry's bound, above the maximum's
    n = photons_to_answer(x, se, mask, photons, margin=1.0)
    # the noisy entry's bound must fall to 1.2 x 0.05: 0.03 + z 0.03 s <= 0.06
    assert n == pytest.approx(photons * (iv.z * 0.03 / 0.03) ** 2, rel=0.002)
    assert _answer_at(x, se, mask, photons, n) == "resolved"
    assert _answer_at(x, se, mask, photons, 0.99 * n) is None
    as_a_whole = photons * ((iv.high - iv.value) / (0.2 * iv.value)) ** 2
    assert n < as_a_whole / 3


def test_photons_to_answer_with_shrinking_quantile():
    """With dof given, N also buys degrees of freedom: the quantile shrinks with the errors."""
    m, dof, photons = 300, 15, 10**6
    x, se = np.full(m, 0.01), np.full(m, 0.004)
    x[0], mask = 0.05, np.ones(m, bool)
    normal = photons_to_answer(x, se, mask, photons, margin=1.0)
    # the quantile held at its value for 15 dof: the errors scaled by z_t / z_normal, normal after
    fixed_t = photons_to_answer(x, se * simultaneous_z(m, 0.95, dof) / simultaneous_z(m), mask, photons, margin=1.0)
    n = photons_to_answer(x, se, mask, photons, margin=1.0, dof=dof)
    assert photons < normal < n < fixed_t  # more batches: a smaller quantile, fewer photons than at fixed z
    assert _answer_at(x, se, mask, photons, n, dof) == "resolved"
    assert _answer_at(x, se, mask, photons, 0.99 * n, dof) is None
    # many batches already: the quantile barely moves, and the prediction is the normal one
    assert photons_to_answer(x, se, mask, photons, margin=1.0, dof=10**7) == pytest.approx(normal, rel=0.003)


def test_photons_to_answer_special_cases():
    one = np.ones(1, bool)
    assert photons_to_answer([0.05], [0.001], one, 1234) == 1234  # answered: the current count
    assert photons_to_answer([0.0], [0.0], one, 1234) == 1234  # noise-free zero is bounded now
    assert photons_to_answer([0.05, 0.01], [0.01, np.inf], np.ones(2, bool), 1234) == UNREACHABLE_PHOTONS
    assert photons_to_answer([0.05, np.nan], [0.01, 0.01], np.ones(2, bool), 1234) == UNREACHABLE_PHOTONS
    assert photons_to_answer(np.ones(2), np.ones(2), np.zeros(2, bool), 1234) == UNREACHABLE_PHOTONS
    with pytest.raises(ValueError, match="photons"):
        photons_to_answer([0.05], [0.01], one, 0)
    with pytest.raises(ValueError, match="margin"):
        photons_to_answer([0.05], [0.01], one, 10, margin=0.5)


def test_noise_free_batches_end_to_end():
    """Identical batches: zero errors give a zero-width interval, never an infinite significance."""
    b = 8
    pol = np.ones((b, 5, 3))
    same = dm_estimate(pol, pol.copy(), np.full(b, 10.0))
    iv = lobe_intervals(same, np.ones(5, bool))["adm"]
    assert (iv.value, iv.low, iv.high) == (0.0, 0.0, 0.0) and classify(iv) == "bounded"
    half = dm_estimate(pol, 0.5 * pol, np.full(b, 10.0))
    iv = lobe_intervals(half, np.ones(5, bool))["adm"]
    assert (iv.value, iv.low, iv.high) == (0.5, 0.5, 0.5) and classify(iv) == "resolved"
    assert photons_to_answer(half.adm, half.se_adm, np.ones(5, bool), 100) == 100


# ----------------------------------------------------------------------------- the docs' table
def coverage_table(n_repeats=300):
    """Rows of docs/statistics.md: coverage of the simultaneous ADM and MDM intervals, naive ADM."""
    rows = []
    configs = [(s, k, SKEW_PHOTONS) for s in SCENARIOS for k in NOISES]
    configs += [("plateau", "skewed", 1), ("plateau", "skewed", 4)]
    for scenario, kind, photons in configs:
        for b in (8, 16, 32):
            adm, naive, mdm, half = coverage(scenario, kind, b, n_repeats, photons=photons)
            noise = f"skewed ({2 / math.sqrt(photons):.2g})" if kind == "skewed" else kind
            rows.append(f"| {scenario} | {noise} | {b} | {adm:.3f} | {mdm:.3f} | {naive:.3f} | {half:.4f} |")
    return rows


if __name__ == "__main__":
    print(f"| true map | batch noise (skewness) | B | ADM simultaneous | MDM simultaneous | ADM naive | "
          f"ADM half-width |\n|---|---|---|---|---|---|---|", file=sys.stdout)
    print("\n".join(coverage_table()))


def test_the_stopping_rule_keeps_its_confidence_over_the_looks():
    """An entry that stops at the first of three looks where :func:`classify` answers (the
    campaign's rounds, here at 1, 2 and 4 times the photons) reports an interval that misses the
    truth with probability at most 1 - confidence when every look runs at
    ``Targets.look_confidence`` (Bonferroni over the looks).  One cell with a normal estimate and
    exact errors, so each look's interval is exact and only the stopping rule spends the error
    rate.  The true maximum, 0.8 %, lies just below the 1 % decision level: a look whose noise
    happens to be low stops as "bounded", and at 95 % per look the procedure misses about 7 % of
    the time (measured 7.1 % at 40 000 repeats), which the test requires to be seen."""
    from simcore.analysis.answer import Targets

    rng = np.random.default_rng(2024)
    truth, se1, reps = 0.008, 0.006, 20000
    looks = np.array([1.0, 2.0, 4.0])
    # running means: look l averages the first looks[l] unit batches
    x = truth + se1 * np.cumsum(rng.standard_normal((reps, 3)) * np.sqrt(np.diff(np.r_[0.0, looks])), axis=1) / looks
    se = se1 / np.sqrt(looks)

    def miss_rate(confidence):
        z = simultaneous_z(1, confidence)
        missed = 0
        for row in x:
            for look in range(3):
                iv = MaxInterval(value=row[look], low=row[look] - z * se[look], high=row[look] + z * se[look],
                                 argmax=0, n_cells=1, z=z)
                if classify(iv, 0.2, 0.01) is not None or look == 2:
                    missed += not iv.low <= truth <= iv.high
                    break
        return missed / reps

    binom = np.sqrt(0.05 * 0.95 / reps)
    adjusted = miss_rate(Targets(looks=3).look_confidence)
    assert adjusted <= 0.05 + 3 * binom, adjusted
    naive = miss_rate(0.95)
    assert naive > 0.05 + 3 * binom, naive  # per-look 95 % is not 95 % for the procedure
    assert Targets(looks=3).look_confidence == pytest.approx(1 - 0.05 / 3)
