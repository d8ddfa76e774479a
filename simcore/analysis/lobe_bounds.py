"""The lobe maximum when the lobe itself is estimated: an interval that covers the mask's
uncertainty as well as the values' (docs/statistics.md, section 7).

The estimand is ``max_{c in L} ADM_c`` (or MDM) over the *true* lobe
``L = {c : f_pol(c, k) >= t max_c' f_pol(c', k) at every wavelength k}``.  The campaign's interval
(:func:`simcore.analysis.intervals.max_interval`) takes the lobe chosen from the same data as if
it were ``L``: a cell whose ``f_pol`` lies near ``t`` times the peak enters or leaves it with the
noise, and when its own ADM is the largest, the answer jumps with it.  Here the error rate
``alpha = 1 - confidence`` is split between the two parts (Bonferroni):

1. **The mask** (``alpha_mask``): simultaneous intervals on ``f_pol`` of every valid cell and
   wavelength, ``f -+ z se_f`` (Student-t, ``B - 1`` degrees of freedom, ``m = cells x
   wavelengths``).  On that event the true peak of wavelength ``k`` lies in
   ``[max_c (f - z se_f), max_c (f + z se_f)] = [P_lo(k), P_hi(k)]``, so every cell with
   ``f - z se_f >= t P_hi`` at every wavelength is *surely* in ``L``, and every cell of ``L`` has
   ``f + z se_f >= t P_lo`` at every wavelength (it is *possibly* in): ``surely ⊆ L ⊆ possibly``.
2. **The values** (``alpha - alpha_mask``): simultaneous intervals on ADM over the possibly-in
   cells (``m = |possibly| >= |L|`` on the mask's event, so Bonferroni over ``L`` holds).  Then
   ``max_{surely} (x - z se) <= max_L ADM <= max_{possibly} (x + z se)``.

Both events hold at once with probability ``>= confidence``.  Cells far from the threshold are
decided; the *undecided* ones (possibly but not surely in) are those whose place in the lobe is
within the noise.  When one of them could carry the maximum, the two candidate answers
(the maximum over the surely-in cells, and over the possibly-in ones) are both reported.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .difference import masked_max
from .intervals import DMEstimate, MaxInterval, classify, photons_until, simultaneous_z


@dataclass(frozen=True, eq=False)
class LobeBounds:
    """Which cells are in the true lobe, as far as the data tell (module docstring).

    ``surely``, ``possibly``, ``observed`` ``(C,)`` bool: surely in, possibly in, and in the lobe of
    the point estimates (``surely ⊆ observed ⊆ possibly``); ``z`` the simultaneous quantile of the
    ``f_pol`` intervals; ``confidence`` the mask's own (``1 - alpha_mask``).
    """

    surely: np.ndarray
    possibly: np.ndarray
    observed: np.ndarray
    z: float
    confidence: float

    @property
    def undecided(self) -> np.ndarray:
        return self.possibly & ~self.surely


@dataclass(frozen=True)
class RobustMaxInterval:
    """``[low, high]`` for the maximum over the true lobe (module docstring).

    ``value``: the maximum of the estimates over the observed lobe (the campaign's point value);
    ``value_surely`` / ``value_possibly``: the candidate maxima over the surely-in and the
    possibly-in cells; ``threshold_matters``: an undecided cell sets the upper end (its upper bound exceeds every
    surely-in cell's), so the answer depends on which side of the threshold it lies;
    ``n_surely``, ``n_possibly``, ``n_undecided``: cell counts; ``z``: the values' quantile.
    """

    value: float
    low: float
    high: float
    value_surely: float
    value_possibly: float
    threshold_matters: bool
    n_surely: int
    n_possibly: int
    n_undecided: int
    z: float

    def as_max_interval(self) -> MaxInterval:
        return MaxInterval(value=self.value, low=self.low, high=self.high, argmax=-1, n_cells=self.n_possibly, z=self.z)


def lobe_bounds(f_pol, se_f_pol, fraction: float, valid=None, confidence: float = 0.975,
                dof: float | None = None) -> LobeBounds:
    """Surely-in, possibly-in and observed lobe cells at threshold ``fraction`` of the peak.

    ``f_pol``, ``se_f_pol``: ``(C, K)`` merged S0 and its standard error; ``valid`` ``(C,)``: cells
    that may be in a lobe at all; ``confidence``: of the simultaneous ``f_pol`` intervals over every
    valid (cell, wavelength).  A cell with a non-finite value or error is possibly in whenever it is
    valid, never surely in."""
    f = np.asarray(f_pol, float)
    s = np.asarray(se_f_pol, float)
    if f.ndim != 2 or s.shape != f.shape:
        raise ValueError(f"f_pol {f.shape} and se_f_pol {s.shape} must both be (C, K)")
    if not 0 < fraction < 1:
        raise ValueError(f"fraction must be in (0, 1), got {fraction}")
    valid = np.ones(f.shape[0], bool) if valid is None else np.asarray(valid, bool)
    known = np.isfinite(f) & np.isfinite(s) & valid[:, None]
    m = int(max(known.sum(), 1))
    z = simultaneous_z(m, confidence, dof)
    lo = np.where(known, f - z * np.where(known, s, 0.0), -np.inf)
    hi = np.where(known, f + z * np.where(known, s, 0.0), np.inf)
    lo_v, hi_v = np.where(valid[:, None], lo, -np.inf), np.where(valid[:, None], hi, -np.inf)
    peak_lo = np.max(np.where(known, lo, -np.inf), axis=0)  # (K,): the true peak is at least this
    peak_hi = np.max(np.where(valid[:, None], hi, -np.inf), axis=0)  # and at most this
    surely = valid & np.all(known & (lo_v >= fraction * peak_hi) & (peak_hi > 0), axis=-1)
    possibly = valid & np.all((hi_v >= fraction * np.maximum(peak_lo, 0.0)) & (hi_v > 0), axis=-1)
    f0 = np.where(np.isfinite(f), f, 0.0)
    peak = np.max(np.where(valid[:, None], f0, 0.0), axis=0)
    observed = valid & np.all((f0 >= fraction * peak) & (peak > 0), axis=-1)
    return LobeBounds(surely=surely, possibly=possibly | observed, observed=observed, z=z, confidence=confidence)


def robust_max_interval(values, se, lobe: LobeBounds, confidence: float = 0.975,
                        dof: float | None = None) -> RobustMaxInterval:
    """The interval of the maximum over the true lobe (module docstring, part 2).

    ``values``, ``se``: ``(C,)`` (ADM) or ``(C, K)`` (DM, for MDM: the maximum over cells and
    wavelengths); ``lobe``: :func:`lobe_bounds`; ``confidence``: of the values' simultaneous
    intervals over the possibly-in cells (``1 - alpha + alpha_mask``)."""
    x = np.asarray(values, float)
    s = np.asarray(se, float)
    if s.shape != x.shape or x.shape[0] != lobe.possibly.shape[0]:
        raise ValueError(f"values {x.shape} and se {s.shape} must match the lobe's {lobe.possibly.shape[0]} cells")
    shape = (-1,) + (1,) * (x.ndim - 1)
    surely = np.broadcast_to(lobe.surely.reshape(shape), x.shape)
    possibly = np.broadcast_to(lobe.possibly.reshape(shape), x.shape)
    observed = np.broadcast_to(lobe.observed.reshape(shape), x.shape)
    m = int(possibly.sum())
    nan = float("nan")
    if m == 0:
        return RobustMaxInterval(nan, nan, nan, nan, nan, False, 0, 0, 0, nan)
    z = simultaneous_z(m, confidence, dof)
    known = np.isfinite(x) & np.isfinite(s)
    lo = np.where(known, x - z * np.where(known, s, 0.0), -np.inf)
    hi = np.where(known, x + z * np.where(known, s, 0.0), np.inf)
    low = float(np.max(np.where(surely, lo, -np.inf))) if surely.any() else -np.inf
    low = max(low, 0.0) if np.isfinite(low) else 0.0  # a difference magnitude is >= 0
    high = float(np.max(np.where(possibly, hi, -np.inf)))
    # the answer depends on the threshold when an undecided cell sets the upper end
    undecided = possibly & ~surely
    high_surely = float(np.max(np.where(surely, hi, -np.inf))) if surely.any() else -np.inf
    threshold_matters = bool(undecided.any() and float(np.max(np.where(undecided, hi, -np.inf))) > high_surely)
    value, _ = masked_max(x, observed)
    v_surely, _ = masked_max(x, surely)
    v_possibly, _ = masked_max(x, possibly)
    return RobustMaxInterval(value=value, low=low, high=high, value_surely=v_surely, value_possibly=v_possibly,
                             threshold_matters=threshold_matters, n_surely=int(lobe.surely.sum()),
                             n_possibly=int(lobe.possibly.sum()), n_undecided=int(lobe.undecided.sum()), z=z)


def robust_lobe_intervals(est: DMEstimate, fraction: float, valid=None, confidence: float = 0.95,
                          mask_share: float = 0.5, se_scale: float = 1.0, dof: float | None = None) -> dict:
    """``{"lobe": LobeBounds, "adm": RobustMaxInterval, "mdm": RobustMaxInterval}`` of one estimate:
    ``mask_share`` of the error rate ``1 - confidence`` goes to the mask, the rest to the values;
    Student-t with ``dof`` degrees of freedom throughout (default ``B - 1``).  ``se_scale``
    multiplies every standard error (the prediction of :func:`photons_to_answer_robust`)."""
    if est.se_f_pol is None:
        raise ValueError("the estimate carries no error of f_pol (dm_estimate computes it)")
    if not 0 < mask_share < 1:
        raise ValueError(f"mask_share must be in (0, 1), got {mask_share}")
    alpha = 1.0 - confidence
    dof = est.n_batches - 1 if dof is None else dof
    lobe = lobe_bounds(est.f_pol, se_scale * est.se_f_pol, fraction, valid, 1.0 - mask_share * alpha, dof)
    value_conf = 1.0 - (1.0 - mask_share) * alpha
    return {"lobe": lobe, "adm": robust_max_interval(est.adm, se_scale * est.se_adm, lobe, value_conf, dof),
            "mdm": robust_max_interval(est.dm, se_scale * est.se_dm, lobe, value_conf, dof)}


def photons_to_answer_robust(est: DMEstimate, fraction: float, quantity: str, photons: int, valid=None,
                             rel_half_width: float = 0.2, decision_level: float = 0.01, margin: float = 1.2,
                             confidence: float = 0.95, mask_share: float = 0.5) -> int:
    """Predicted total photons for :func:`~simcore.analysis.intervals.classify` to answer the
    mask-robust interval of ``quantity`` (``"adm"`` or ``"mdm"``), as
    :func:`~simcore.analysis.intervals.photons_to_answer` predicts the conditional one: at ``N``
    photons every error (of ``f_pol`` and of the values) shrinks by ``sqrt(photons / N)`` and the
    batches grow with the photons; the estimates stay.  An undecided cell whose ``f_pol`` sits on
    the threshold is decided only as its error shrinks, so the prediction spends photons where
    the mask is undecided; one that sits exactly on it is never decided
    (:data:`~simcore.analysis.intervals.UNREACHABLE_PHOTONS` when it sets the answer)."""
    if quantity not in ("adm", "mdm"):
        raise ValueError(f"quantity must be 'adm' or 'mdm', got {quantity!r}")
    if not photons > 0:
        raise ValueError(f"photons must be > 0, got {photons}")
    if not margin >= 1:
        raise ValueError(f"margin must be >= 1, got {margin}")
    dof = est.n_batches - 1

    def answers(n: float) -> bool:
        n_dof = max((dof + 1) * n / photons - 1, dof)
        iv = robust_lobe_intervals(est, fraction, valid, confidence, mask_share, np.sqrt(photons / n), n_dof)[quantity]
        return classify(iv.as_max_interval(), rel_half_width, decision_level) is not None

    return photons_until(answers, photons, margin)
