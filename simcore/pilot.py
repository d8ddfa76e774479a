"""The approximate skip of the effect planner: a paired pilot run decides whether a scene
needs polarisation at all (``simcore run --tolerance TOL``).

The pilot traces the scene with the paired estimator in two independent halves (seeds
derived from the run's seed), rebins the hemisphere to a coarse analysis grid and computes
the largest difference magnitude ``max DM`` (max over wavelengths and over cells where
``f_pol >= 5 %`` of its maximum, see :mod:`simcore.analysis.difference`) together with its
paired split-half noise floor.  Polarisation is switched off when
``max DM + 2 * noise floor < TOL``; the decision, the pilot's estimate and its noise floor
are recorded in the plan.  A Mueller-matrix run is never skipped (polarised inputs need it).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .analysis.difference import HEADLINE, analyse_images, rebin
from .engine import RunOptions, simulate
from .plan import Plan, Skip, make_plan

PILOT_FRACTION = 0.1
PILOT_MIN, PILOT_MAX = 100_000, 1_000_000
PILOT_GRID = 16
NOISE_MULTIPLIER = 2.0


def pilot_photons(photons: int) -> int:
    return int(min(max(photons * PILOT_FRACTION, PILOT_MIN), PILOT_MAX))


def pilot_difference(scene, opts, photons: int):
    """Run the paired pilot; return the headline statistics of :func:`analyse_images`."""
    seeds = np.random.SeedSequence([int(opts.seed), 0x9170]).generate_state(2)
    images, n_hit = [], []
    for seed in seeds:
        o = RunOptions(theta_deg=opts.theta_deg, photons=photons // 2, seed=int(seed), workers=opts.workers,
                       polarisation="both", max_interactions=opts.max_interactions, chunk_photons=opts.chunk_photons)
        run = simulate(scene, make_plan(scene, o.polarisation, o.mueller, o.lower_sensor), o)
        up = run.images["up"]
        images.append((up["pol"].sum(axis=0)[..., 0, 0], up["nonpol"].sum(axis=0)))
        n_hit.append(run.summary["counters"]["hit"])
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
    return {"photons": int(photons), "grid": grid, "threshold": HEADLINE, "max_dm": entry["max_mdm"],
            "noise_floor": entry["noise_paired_mdm"], "cells": entry["n_cells"]}


def apply_pilot(scene, plan: Plan, opts) -> Plan:
    """Return ``plan`` with polarisation switched off when the pilot shows it is negligible."""
    if not plan.polarised or plan.mueller:
        why = "Mueller matrices requested" if plan.mueller else "no polarised transport to skip"
        return replace(plan, pilot={"evaluated": False, "reason": why, "tolerance": opts.tolerance})
    pilot_scene = replace(scene, polarisation="both")
    result = pilot_difference(pilot_scene, opts, pilot_photons(opts.photons))
    bound = result["max_dm"] + NOISE_MULTIPLIER * result["noise_floor"]
    result.update(evaluated=True, tolerance=opts.tolerance, upper_bound=bound,
                  decision="skip polarisation" if bound < opts.tolerance else "keep polarisation")
    if not np.isfinite(bound) or bound >= opts.tolerance:
        return replace(plan, pilot=result)
    skipped = list(plan.skipped) + [Skip(
        "polarised transport",
        f"paired pilot ({result['photons']} photons): max DM {result['max_dm']:.4f} + {NOISE_MULTIPLIER:g} x noise floor "
        f"{result['noise_floor']:.4f} = {bound:.4f} < tolerance {opts.tolerance:g}; the non-polarised result stands in",
        exact=False, error_bound=float(bound))]
    simulated = [s for s in plan.simulated if not s.startswith(("polarised transport", "non-polarised"))]
    simulated.append("non-polarised scalar intensity (polarisation skipped by the pilot)")
    return replace(plan, polarised=False, nonpol=True, skipped=skipped, simulated=simulated, pilot=result)
