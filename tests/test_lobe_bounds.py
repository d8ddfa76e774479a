"""The lobe maximum with the mask's uncertainty (simcore.analysis.lobe_bounds): surely- and
possibly-in cells, and coverage of the maximum over the *true* lobe when a cell sits on the
threshold, with ``pol`` noisy on its own (not sharing its batch noise with ``nonpol``), so that
the data-chosen lobe varies from run to run."""

import numpy as np
import pytest

from simcore.analysis.difference import significant_mask
from simcore.analysis.intervals import dm_estimate, max_interval
from simcore.analysis.lobe_bounds import lobe_bounds, robust_lobe_intervals, robust_max_interval

B, K = 32, 3
FRACTION = 0.05


def truth():
    """Peak 1, a threshold cell just inside the 5 % lobe with the largest ADM, a plateau, a
    background outside the lobe."""
    f = np.array([1.0, 0.052] + [0.3] * 10 + [0.01] * 8)
    adm = np.array([0.02, 0.10] + [0.04] * 10 + [0.3] * 8)
    return f, adm


def batches(rng, rel_noise=0.3, dm_noise=0.02):
    f, adm = truth()
    c = f.size
    pol = f[None, :, None] * (1 + rel_noise * rng.standard_normal((B, c, K)))
    nonpol = pol * (1 - adm[None, :, None]) * (1 + dm_noise * rng.standard_normal((B, c, K)))
    n_hit = np.full(B, 1000.0)
    return np.clip(pol, 1e-9, None), np.clip(nonpol, 0, None), n_hit


def test_far_cells_are_decided_and_the_threshold_cell_is_not():
    est = dm_estimate(*batches(np.random.default_rng(1)))
    lobe = lobe_bounds(est.f_pol, est.se_f_pol, FRACTION, confidence=0.975, dof=B - 1)
    assert lobe.surely[0] and lobe.surely[2:12].all()  # the peak and the plateau
    assert not lobe.possibly[12:].any()  # the background, five times below the threshold
    assert lobe.undecided[1] and lobe.undecided.sum() == 1  # only the threshold cell is open
    assert (lobe.surely <= lobe.observed).all() and (lobe.observed <= lobe.possibly).all()
    assert np.array_equal(lobe.observed, significant_mask(est.f_pol, FRACTION))


def test_the_interval_reports_both_candidates_when_the_threshold_cell_matters():
    est = dm_estimate(*batches(np.random.default_rng(2)))
    r = robust_lobe_intervals(est, FRACTION)
    adm = r["adm"]
    assert adm.threshold_matters and adm.n_undecided == 1
    assert adm.value_surely == pytest.approx(0.04, abs=0.01)  # the plateau
    assert adm.value_possibly == pytest.approx(0.10, abs=0.02)  # the threshold cell
    assert adm.low <= adm.value_surely <= adm.value_possibly <= adm.high
    # MDM runs over (cell, wavelength): at least the ADM
    assert r["mdm"].value_possibly >= adm.value_possibly and r["mdm"].high >= adm.high


def test_a_cell_far_from_the_threshold_leaves_the_interval_as_the_plain_one_would_be():
    f, adm = truth()
    rng = np.random.default_rng(3)
    pol, nonpol, n = batches(rng)
    keep = np.r_[0, 2:20]  # without the threshold cell nothing is undecided
    est = dm_estimate(pol[:, keep], nonpol[:, keep], n)
    r = robust_lobe_intervals(est, FRACTION)
    assert r["lobe"].undecided.sum() == 0 and not r["adm"].threshold_matters
    plain = max_interval(est.adm, est.se_adm, significant_mask(est.f_pol, FRACTION), 0.95, B - 1)
    assert r["adm"].value == plain.value
    assert plain.low >= r["adm"].low and plain.high <= r["adm"].high  # wider: the error rate is split


def test_coverage_of_the_maximum_over_the_true_lobe():
    """Over independent runs, the robust interval covers the true maximum (0.10, the threshold
    cell's) at least at its 95 %, within three binomial standard errors; the interval conditional
    on the data-chosen lobe does not (it misses whenever the noise drops the threshold cell)."""
    f, adm = truth()
    true_max = adm[f >= FRACTION * f.max()].max()
    rng = np.random.default_rng(12345)
    runs, robust_hit, plain_hit, dropped = 400, 0, 0, 0
    for _ in range(runs):
        est = dm_estimate(*batches(rng))
        r = robust_lobe_intervals(est, FRACTION)["adm"]
        robust_hit += r.low <= true_max <= r.high
        mask = significant_mask(est.f_pol, FRACTION)
        plain = max_interval(est.adm, est.se_adm, mask, 0.95, B - 1)
        plain_hit += plain.low <= true_max <= plain.high
        dropped += not mask[1]
    se = np.sqrt(0.95 * 0.05 / runs)
    assert robust_hit / runs >= 0.95 - 3 * se, robust_hit / runs
    assert dropped > 0.1 * runs  # the lobe does vary: the threshold cell drops out often
    assert plain_hit / runs < 0.95 - 3 * se, plain_hit / runs  # the gap the robust interval closes


def test_bad_input_is_refused():
    with pytest.raises(ValueError):
        lobe_bounds(np.ones((3, 2)), np.ones((3, 1)), FRACTION)
    with pytest.raises(ValueError):
        lobe_bounds(np.ones((3, 2)), np.ones((3, 2)), 1.5)
    lobe = lobe_bounds(np.ones((3, 2)), np.zeros((3, 2)), FRACTION)
    with pytest.raises(ValueError):
        robust_max_interval(np.ones(4), np.ones(4), lobe)
    empty = lobe_bounds(np.zeros((3, 2)), np.zeros((3, 2)), FRACTION)
    assert not empty.possibly.any() and np.isnan(robust_max_interval(np.ones(3), np.ones(3), empty).high)


def test_more_photons_decide_the_threshold_cell_and_the_prediction_asks_for_them():
    """The prediction scales the errors of f_pol and of ADM alike: a threshold cell 4 % above the
    threshold is decided with enough photons (the interval then answers, after the predicted
    count and not before); one exactly on the threshold never is."""
    from simcore.analysis.intervals import UNREACHABLE_PHOTONS, classify
    from simcore.analysis.lobe_bounds import photons_to_answer_robust

    est = dm_estimate(*batches(np.random.default_rng(4), rel_noise=0.1, dm_noise=0.005))
    photons = 10**6
    assert classify(robust_lobe_intervals(est, FRACTION)["adm"].as_max_interval(), 0.2, 0.01) is None
    n = photons_to_answer_robust(est, FRACTION, "adm", photons, margin=1.0)
    assert photons < n < UNREACHABLE_PHOTONS
    for scale, answered in ((1.02, True), (0.98, False)):  # just past, and just short of, the prediction
        s = np.sqrt(photons / (scale * n))
        dof = max(B * scale * n / photons - 1, B - 1)
        r = robust_lobe_intervals(est, FRACTION, se_scale=s, dof=dof)["adm"]
        assert (classify(r.as_max_interval(), 0.2, 0.01) is not None) == answered
    # the threshold cell put exactly on the threshold: no photon count decides it, and it sets the answer
    on = dm_estimate(*batches(np.random.default_rng(4), rel_noise=0.1, dm_noise=0.005))
    f_on = on.f_pol.copy()
    f_on[1] = FRACTION * f_on[0]
    on = type(on)(**{**on.__dict__, "f_pol": f_on})
    assert photons_to_answer_robust(on, FRACTION, "adm", photons) == UNREACHABLE_PHOTONS


def test_lobe_answer_reports_the_robust_interval_beside_the_one_given_the_mask():
    """The campaign's answer of a lobe (simcore.analysis.answer.lobe_answer): value, low, high and
    status are the robust interval's; the conditional one sits beside it; the error rate of one
    look is 1/looks of the whole."""
    from simcore.analysis.answer import Targets, lobe_answer
    from simcore.analysis.intervals import polar_cells

    grid = polar_cells(32)
    c = grid.valid.size
    rng = np.random.default_rng(5)
    f = np.full(c, 0.001)
    adm = np.full(c, 0.3)
    f[0], adm[0] = 1.0, 0.02
    f[1], adm[1] = 0.052, 0.10
    f[2:12], adm[2:12] = 0.3, 0.04
    pol = f[None, :, None] * (1 + 0.3 * rng.standard_normal((B, c, K)))
    nonpol = pol * (1 - adm[None, :, None]) * (1 + 0.02 * rng.standard_normal((B, c, K)))
    est = dm_estimate(np.clip(pol, 1e-9, None), np.clip(nonpol, 0, None), np.full(B, 1000.0))
    one, three = (lobe_answer(est, grid, FRACTION, Targets(looks=k), 10**6, conductor=True) for k in (1, 3))
    r = robust_lobe_intervals(est, FRACTION, grid.valid & np.all(np.isfinite(est.f_pol), axis=-1))
    a = one["adm"]
    assert (a["low"], a["high"]) == (r["adm"].low, r["adm"].high)
    assert a["threshold_matters"] and a["status"] is None
    mask = significant_mask(est.f_pol, FRACTION, grid.valid)
    given = max_interval(est.adm, est.se_adm, mask, 0.95, B - 1)
    assert (a["low_given_mask"], a["high_given_mask"]) == (given.low, given.high)
    assert one["cells_surely"] <= one["n_cells"] <= one["cells_possibly"]
    for q in ("adm", "mdm"):  # three looks: each at 1 - 0.05/3, so wider
        assert three[q]["low"] <= one[q]["low"] and three[q]["high"] >= one[q]["high"]
        assert three[q]["z"] > one[q]["z"]
