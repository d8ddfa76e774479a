"""The approximate skip of the effect planner: does a scene need polarisation at all
(``simcore run --tolerance TOL``)?

The fast model decides first (:data:`FAST_MODEL`, the position-free Smith layered model,
``RunOptions(model="smith")``).  It runs paired (polarised and non-polarised on the same paths)
in independent batches and the campaign's own statistics give the headline answer: the maximum
over the 5 % lobe of ``ADM`` (for conductors of ``MDM``, the maximum over wavelengths too) with
its simultaneous interval (:mod:`simcore.analysis.answer`, docs/statistics.md).  Photons are
added, as predicted from the ``1/sqrt(N)`` scaling of the interval, until the interval clears
the tolerance or the fast model's photon cap is reached (:func:`model_bound`):

* the interval's upper end times the model-discrepancy margin ``D`` below TOL: polarisation is
  skipped, decided by the fast model on that upper end;
* its lower end above TOL: polarisation is kept, decided by the fast model on that lower end (a
  wrong keep costs time, never accuracy, so it needs no margin);
* otherwise (the interval straddles TOL, or its upper end lies within the factor ``D`` below it):
  the brute-force pilot decides (:func:`pilot_difference`).

The fast model describes the same roughness statistics as the heightfield, not the same surface,
so its interval bounds the fast model, not the heightfield.  ``D`` (:attr:`FastPilot.discrepancy`)
is the largest ratio of the heightfield tracer's value to the fast model's upper interval end seen
on *other* scenes (:func:`discrepancy_margins`): the campaign measures it by leaving each
simulation out in turn (rule ``fast_margin``, ``{outdir}/smith/fast_margin.md``), so that no
scene's skip rests on a margin fitted to that scene.

The brute-force pilot traces the scene's heightfields with the paired estimator in two
independent halves (seeds derived from the run's seed), rebins the hemisphere to a coarse
analysis grid and computes the largest difference magnitude ``max DM`` (max over wavelengths
and over cells where ``f_pol >= 5 %`` of its maximum, see :mod:`simcore.analysis.difference`)
together with its paired split-half noise floor; polarisation is switched off when
``max DM + 2 * noise floor < TOL``.

The plan records which model decided and on what bound (``Plan.pilot``; the skip's
``error_bound``).  The two models describe the same statistics of the surface but not the same
surface (position-free Smith walk vs one heightfield realisation): how far the fast model's
bound holds for the heightfield tracer is measured by the campaign's ``smith_compare`` target
(workflow/README.md).  A Mueller-matrix run is never skipped (polarised inputs need it).
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field, replace

import numpy as np

from .analysis.answer import CellSpec, Targets, lobe_answer
from .analysis.difference import HEADLINE, analyse_images, rebin
from .analysis.intervals import UNREACHABLE_PHOTONS, MaxInterval, clear_of, dm_estimate, photons_to_clear
from .analysis.merge import weighted_energy
from .engine import SUM_SLOTS, RunOptions, simulate
from .errors import InputError
from .plan import Plan, Skip, make_plan
from .sensor import batch_images

PILOT_FRACTION = 0.1
PILOT_MIN, PILOT_MAX = 100_000, 1_000_000
PILOT_GRID = 16
NOISE_MULTIPLIER = 2.0

#: the model the planner asks first
FAST_MODEL = "smith"
#: the model of the brute-force pilot (and of ``simcore run`` by default)
BRUTE_FORCE_MODEL = "heightfield"
#: the model-discrepancy margin of ``simcore run --tolerance`` (:attr:`FastPilot.discrepancy`):
#: the largest ratio of the heightfield's max ADM (MDM) to the fast model's 95 % upper end over the
#: 64 campaign entries, 1.60 (sim01 at 65 deg, ``global`` in ``reports/fast_margin.md``, from
#: ``reports/smith_compare.csv``), rounded up.  The campaign's own planner decisions use the
#: held-out margins of that table instead.
MODEL_DISCREPANCY = 1.7


@dataclass(frozen=True)
class FastPilot:
    """How the planner asks the fast model (the defaults of ``simcore run --tolerance``)."""

    model: str = FAST_MODEL  #: the model that decides first
    photons: int = 200_000  #: photons of its first run
    max_photons: int = 3_200_000  #: cap on its photons per decision; a still straddling interval goes to the brute force
    targets: Targets = field(default_factory=Targets)  #: confidence of the interval, margin on predicted photons
    cells: CellSpec = field(default_factory=CellSpec)  #: the analysis cells of the lobe maximum
    fraction: float = HEADLINE  #: the lobe: cells with ``f_pol >=`` this fraction of the peak
    #: the model-discrepancy margin: the fast model skips only when ``discrepancy x`` its upper end
    #: is below the tolerance (``inf``: it never skips, the brute force decides every skip)
    discrepancy: float = MODEL_DISCREPANCY

    def validate(self):
        if not 8 <= int(self.photons) <= int(self.max_photons):
            raise InputError("fast pilot photons", f"{self.photons!r} (cap {self.max_photons!r})", "8..max_photons")
        if not 0 < self.fraction < 1:
            raise InputError("fast pilot fraction", f"{self.fraction!r}", "(0, 1)")
        if not float(self.discrepancy) >= 1.0:
            raise InputError("fast pilot discrepancy", f"{self.discrepancy!r}", "[1, inf]")


def discrepancy_margins(groups, brute, fast_high) -> dict:
    """The model-discrepancy margin of the fast model, measured on held-out groups.

    ``groups`` (e.g. the simulation of each campaign entry), ``brute`` (the heightfield tracer's
    value of the headline quantity) and ``fast_high`` (the fast model's upper interval end on the
    same entry) are equal-length sequences.  An entry's ratio is ``brute / fast_high``: how far the
    heightfield lies above what the fast model bounds (``inf`` where the fast model's upper end is
    0 and the heightfield is not; entries with a non-finite value are left out).  Returns
    ``{"global": D, "held_out": {group: D_g}, "ratios": [...]}``: ``D`` is the largest ratio over
    every entry, ``D_g`` the largest over the entries of the *other* groups, both at least 1 (the
    fast model's own interval already covers its noise); ``inf`` where no entry measures it (then
    the fast model never decides a skip).
    """
    groups = [str(g) for g in groups]
    brute = np.asarray(brute, float)
    high = np.asarray(fast_high, float)
    if not (len(groups) == brute.size == high.size):
        raise InputError("discrepancy entries", f"{len(groups)}, {brute.size}, {high.size}", "equal lengths")
    ok = np.isfinite(brute) & np.isfinite(high) & (high >= 0) & (brute >= 0)
    ratio = np.full(brute.size, np.nan)
    positive, zero = ok & (high > 0), ok & (high == 0)
    ratio[positive] = brute[positive] / high[positive]
    ratio[zero] = np.where(brute[zero] > 0, np.inf, 1.0)  # the fast model bounds 0, the heightfield is not

    def largest(mask):
        r = ratio[mask & ok]
        return float(max(1.0, r.max())) if r.size else float("inf")

    g = np.asarray(groups)
    return {"global": largest(np.ones(len(groups), bool)),
            "held_out": {name: largest(g != name) for name in dict.fromkeys(groups)},
            "ratios": [None if np.isnan(r) else float(r) for r in ratio]}


def pilot_photons(photons: int) -> int:
    return int(min(max(photons * PILOT_FRACTION, PILOT_MIN), PILOT_MAX))


def is_conductor(scene) -> bool:
    """Some layer is not a dielectric (the campaign then also reports ``MDM``)."""
    return any(layer.material.kind != "dielectric" for layer in scene.layers)


# ----------------------------------------------------------------------------- the fast model
def _interval(entry: dict) -> MaxInterval:
    return MaxInterval(value=entry["value"], low=entry["low"], high=entry["high"], argmax=-1,
                       n_cells=entry["n_tests"], z=entry["z"])


def _cpu_seconds() -> float:
    """User + system CPU time of this process and its finished child processes (workers)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def _run_seed(seed: int, tag: int, run: int) -> int:
    return int(np.random.SeedSequence([int(seed), int(tag), int(run)]).generate_state(1)[0])


def model_bound(scene, theta_deg: float, *, model: str, photons: int, max_photons: int, levels=None,
                targets: Targets = Targets(), cells: CellSpec = CellSpec(), fraction: float = HEADLINE,
                quantity: str | None = None, seed: int = 1, workers: int | None = 1,
                max_interactions: int = 256, seed_tag: int = 0x5317) -> dict:
    """Run ``model`` paired on ``scene`` until its headline interval is decided.

    Each run traces ``n`` photons (a multiple of :data:`~simcore.engine.SUM_SLOTS`) in
    :data:`~simcore.engine.SUM_SLOTS` independent batches; the batches of all runs so far are
    binned to ``cells`` and the lobe maximum and its interval computed as in the campaign
    (:func:`simcore.analysis.answer.lobe_answer`).  Decided means, with ``levels`` given: no level
    lies inside the interval of ``quantity`` (``"adm"``, or ``"mdm"``; default ``"mdm"`` for a
    conductor, else ``"adm"``; :func:`~simcore.analysis.intervals.clear_of`); without ``levels``:
    the campaign's targets answer ``ADM`` (and ``MDM`` for a conductor).  Until then the next run
    brings the total to the predicted need (at least ``photons`` more), stopping at
    ``max_photons``.  Run ``r`` draws from ``SeedSequence([seed, seed_tag, r])``.

    Returns a JSON-ready record: ``model``, ``photons`` (total), ``runs``, ``cpu_s`` and
    ``wall_s`` (the runs' CPU time, worker processes included, and wall time), ``quantity``, ``value``/``low``/``high`` of its
    interval, ``confidence``, ``decided``, ``levels``, the lobe answer ``lobe`` (both
    quantities, with statuses against ``targets``) and the hit-weighted ``energy`` split.
    """
    conductor = is_conductor(scene)
    quantity = quantity or ("mdm" if conductor else "adm")
    if quantity not in ("adm", "mdm"):
        raise InputError("quantity", f"{quantity!r}", "adm, mdm")
    if not 1 <= int(photons) <= int(max_photons):
        raise InputError("photons", f"{photons!r} (cap {max_photons!r})", "1..max_photons")
    scene = replace(scene, polarisation="both")
    plan = make_plan(scene, "both", False, False)
    grid = cells.build(scene.sensor.resolution)
    k = len(scene.wavelengths_nm)
    pol, nonpol, hits, energies, run_hits = [], [], [], [], []
    total, runs, cpu_s, wall_s = 0, 0, 0.0, 0.0
    n = int(photons)
    while True:
        n = max(SUM_SLOTS, (n // SUM_SLOTS) * SUM_SLOTS)
        opts = RunOptions(theta_deg=float(theta_deg), photons=n, seed=_run_seed(seed, seed_tag, runs), workers=workers,
                          polarisation="both", max_interactions=max_interactions, chunk_photons=n // SUM_SLOTS,
                          batch_images=True, model=model)
        t0, c0 = time.perf_counter(), _cpu_seconds()
        run = simulate(scene, plan, opts)
        wall_s += time.perf_counter() - t0
        cpu_s += _cpu_seconds() - c0
        arrays = batch_images(run.sums.batches, scene.sensor.resolution, k)
        pol.append(grid.bin(arrays["pol"]))
        nonpol.append(grid.bin(arrays["nonpol"]))
        hits.append(arrays["n_hit"].astype(float))
        energies.append(run.summary["energy"])
        run_hits.append(float(run.summary["counters"]["hit"]))
        total += n
        runs += 1
        est = dm_estimate(np.concatenate(pol), np.concatenate(nonpol), np.concatenate(hits))
        lobe = lobe_answer(est, grid, fraction, targets, total, conductor)
        iv = _interval(lobe[quantity])
        if levels is not None:
            decided = clear_of(iv, levels)
            need = total if decided else photons_to_clear(iv, total, levels, targets.margin)
        else:
            names = ["adm"] + (["mdm"] if conductor else [])
            decided = all(lobe[q]["status"] is not None for q in names)
            need = max(int(lobe[q]["photons_needed"]) for q in names)
        if decided or total >= max_photons:
            break
        n = (max_photons if need >= UNREACHABLE_PHOTONS else min(need, max_photons)) - total
        n = min(max(n, int(photons)), int(max_photons) - total)
    return {"model": model, "photons": int(total), "runs": runs, "cpu_s": cpu_s, "wall_s": wall_s, "quantity": quantity,
            "value": iv.value, "low": iv.low, "high": iv.high, "confidence": targets.confidence,
            "decided": bool(decided), "levels": None if levels is None else [float(v) for v in levels],
            "fraction": fraction, "cells": grid.kind, "conductor": conductor, "lobe": lobe,
            "energy": weighted_energy(energies, run_hits)}


# ----------------------------------------------------------------------------- the brute force
def pilot_difference(scene, opts, photons: int):
    """Run the paired pilot; return the headline statistics of :func:`analyse_images`."""
    seeds = np.random.SeedSequence([int(opts.seed), 0x9170]).generate_state(2)
    images, n_hit = [], []
    t0 = time.perf_counter()
    for seed in seeds:
        o = RunOptions(theta_deg=opts.theta_deg, photons=photons // 2, seed=int(seed), workers=opts.workers,
                       polarisation="both", max_interactions=opts.max_interactions, chunk_photons=opts.chunk_photons)
        run = simulate(scene, make_plan(scene, o.polarisation, o.mueller, o.lower_sensor), o)
        up = run.images["up"]
        images.append((up["pol"].sum(axis=0)[..., 0, 0], up["nonpol"].sum(axis=0)))
        n_hit.append(run.summary["counters"]["hit"])
    wall_s = time.perf_counter() - t0
    res = scene.sensor.resolution
    grid = PILOT_GRID if res % PILOT_GRID == 0 else res
    n = np.asarray(n_hit, float)
    w = n / n.sum()
    binned = {mode: np.stack([rebin(img[i], grid)[0] for img in images]) for i, mode in enumerate(("pol", "nonpol"))}
    f_pol = np.tensordot(w, binned["pol"], axes=1)
    f_nonpol = np.tensordot(w, binned["nonpol"], axes=1)
    stats, _ = analyse_images(f_pol, f_nonpol, halves={"pol": binned["pol"], "nonpol": binned["nonpol"], "n_hit": n},
                              thresholds=(HEADLINE,))
    entry = stats["thresholds"][f"{HEADLINE:g}"]
    return {"model": BRUTE_FORCE_MODEL, "photons": int(photons), "grid": grid, "threshold": HEADLINE,
            "max_dm": entry["max_mdm"], "noise_floor": entry["noise_paired_mdm"], "cells": entry["n_cells"],
            "wall_s": wall_s}


# ----------------------------------------------------------------------------- the decision
def fast_verdict(bound: dict, tolerance: float, discrepancy: float = 1.0) -> str | None:
    """``"skip polarisation"`` when the fast model's upper end times ``discrepancy`` is below
    ``tolerance``, ``"keep polarisation"`` when its lower end is above it, None otherwise (the
    brute force decides)."""
    if np.isfinite(bound["high"]) and bound["high"] * float(discrepancy) < tolerance:
        return "skip polarisation"
    if np.isfinite(bound["low"]) and bound["low"] > tolerance:
        return "keep polarisation"
    return None


def apply_pilot(scene, plan: Plan, opts, fast: FastPilot | None = None, brute_photons: int | None = None) -> Plan:
    """Return ``plan`` with polarisation switched off when the pilot shows it is negligible.

    The fast model decides first (``fast``, default :class:`FastPilot`); the brute-force pilot
    runs only when its interval straddles ``opts.tolerance`` (or the fast model rejects the
    scene: the reason is recorded), with ``brute_photons`` photons (default
    :func:`pilot_photons` of the run's photons).  ``Plan.pilot`` holds ``decided_by`` (the model),
    ``decision``, ``bound`` (``{"quantity", "end", "value"}``: the end of the interval, or the
    brute-force ``max DM + 2 x noise floor``, the decision rests on), ``upper_bound``, and the
    records of the fast model (``fast``) and of the brute force (``brute_force``) where they ran.
    """
    if not plan.polarised or plan.mueller:
        why = "Mueller matrices requested" if plan.mueller else "no polarised transport to skip"
        return replace(plan, pilot={"evaluated": False, "reason": why, "tolerance": opts.tolerance})
    fast = fast or FastPilot()
    fast.validate()
    tol = float(opts.tolerance)
    pilot_scene = replace(scene, polarisation="both")
    record = {"evaluated": True, "tolerance": tol, "discrepancy": float(fast.discrepancy)}
    decision = None
    try:
        # photons until the interval clears both tol / D (a skip) and tol (a keep), or the cap
        levels = [tol / float(fast.discrepancy), tol] if np.isfinite(fast.discrepancy) else [tol]
        bound = model_bound(pilot_scene, opts.theta_deg, model=fast.model, photons=fast.photons,
                            max_photons=fast.max_photons, levels=sorted(set(levels)), targets=fast.targets, cells=fast.cells,
                            fraction=fast.fraction, seed=opts.seed, workers=opts.workers,
                            max_interactions=opts.max_interactions)
        bound.pop("energy")
        record["fast"] = bound
        decision = fast_verdict(bound, tol, fast.discrepancy)
    except InputError as exc:
        record["fast"] = {"model": fast.model, "error": str(exc)}
    if decision is not None:
        end = "high" if decision == "skip polarisation" else "low"
        # the bound on the heightfield's difference: the fast model's end, times the margin for a skip
        upper = bound["high"] * (float(fast.discrepancy) if end == "high" else 1.0)
        record.update(decided_by=fast.model, decision=decision, upper_bound=upper,
                      bound={"quantity": bound["quantity"], "end": end, "value": bound[end]})
        reason = (f"{fast.model} model ({bound['photons']} photons): max {bound['quantity'].upper()} over the "
                  f"{100 * fast.fraction:g} % lobe {bound['value']:.4f}, {100 * bound['confidence']:g} % interval "
                  f"[{bound['low']:.4f}, {bound['high']:.4f}], upper end x model discrepancy {fast.discrepancy:.3g} "
                  f"< tolerance {tol:g}; "
                  f"the non-polarised result stands in")
    else:
        result = pilot_difference(pilot_scene, opts, int(brute_photons or pilot_photons(opts.photons)))
        upper = result["max_dm"] + NOISE_MULTIPLIER * result["noise_floor"]
        decision = "skip polarisation" if np.isfinite(upper) and upper < tol else "keep polarisation"
        record.update(brute_force=result, decided_by=BRUTE_FORCE_MODEL, decision=decision, upper_bound=upper,
                      bound={"quantity": "max DM + 2 x noise floor", "end": "high", "value": upper},
                      max_dm=result["max_dm"], noise_floor=result["noise_floor"], photons=result["photons"])
        reason = (f"paired pilot ({result['photons']} photons): max DM {result['max_dm']:.4f} + {NOISE_MULTIPLIER:g} x "
                  f"noise floor {result['noise_floor']:.4f} = {upper:.4f} < tolerance {tol:g}; "
                  f"the non-polarised result stands in")
    if decision != "skip polarisation":
        return replace(plan, pilot=record)
    skipped = list(plan.skipped) + [Skip("polarised transport", reason, exact=False, error_bound=float(record["upper_bound"]))]
    simulated = [s for s in plan.simulated if not s.startswith(("polarised transport", "non-polarised"))]
    simulated.append(f"non-polarised scalar intensity (polarisation skipped, decided by the {record['decided_by']} model)")
    return replace(plan, polarised=False, nonpol=True, skipped=skipped, simulated=simulated, pilot=record)
