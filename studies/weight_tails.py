"""How heavy is the tail of the photon weights in the lobe cells of campaign entries? (prints a table; not a test)

    nice -n 10 python studies/weight_tails.py [--entries sim03:50,sim04:50,sim15:10,sim07:60] [--photons 1048576]
        [--event-mixture 0,0.5]

The campaign's per-cell errors come from batches (docs/statistics.md, section 2); a cell whose
sum is carried by a few photons of large weight has a wide, unstable interval.  This script
traces one entry as the campaign does (its scene, both modes, the headline 5-degree polar cells
on the 256^2 sensor) and records every photon that leaves upwards: its cell, its interaction count
and its two weights, the polarised ``S0`` and the non-polarised intensity (means over the traced
channels), recorded around the tracer's exit binning (:func:`simcore.tracer._bin_exits`).

Per entry and for three groups of lobe cells (all lobe cells; the grazing band; the 5 lobe cells
with the largest relative error of the paired difference ``sum(w_pol - w_nonpol) / sum(w_pol)``),
it prints:

* ``photons/cell``: the median number of photons per cell;
* ``max/mean``: the median over cells of the largest polarised weight over the mean weight;
* ``ess/n``: the median effective sample size ``(sum w)^2 / sum w^2`` over the photon count;
* ``top1% var``: the median share of ``sum d^2`` (``d = w_pol - w_nonpol``, the paired difference
  whose relative error sets ADM's) carried by the top 1 % of photons by ``|d|``;
* ``d/w``: the median ratio ``sum |d| / sum w_pol``; the event probability's per-event
  factors (docs/conventions.md) bound ``w_nonpol <= 1`` per event, while ``w_pol / w_nonpol``
  can grow with every event of a strongly polarised state;
* ``nint (top1%)``: the median interaction count of the photons with the 1 % largest ``|d|``,
  beside that of all photons.
"""

from __future__ import annotations

import argparse
import contextlib
import time
from pathlib import Path

import numpy as np

from simcore import engine, tracer
from simcore.analysis.difference import significant_mask
from simcore.analysis.intervals import polar_cells
from simcore.plan import make_plan
from simcore.scene import load_scene
from simcore.surfaces.stack import LayerStack

ROOT = Path(__file__).resolve().parents[1]


class ExitRecorder:
    """Every upward exit's sensor pixel, interaction count and both weights (channel means)."""

    def __init__(self, resolution: int):
        self.resolution = resolution
        self.parts = []

    def _wrap(self, original):
        def bin_exits(setup, exits, out, k, pol_rows, nonpol_rows):
            recs = exits.records["up"]
            if recs and pol_rows is not None and nonpol_rows is not None:
                ids = np.concatenate([r.id for r in recs])
                d = np.concatenate([r.d for r in recs])
                ca = np.concatenate([r.ca for r in recs])
                sa = np.concatenate([r.sa for r in recs])
                w = tracer._rotate_z(d, ca, -sa)
                self.parts.append((tracer.sensor_pixel(w, self.resolution), np.concatenate([r.nint for r in recs]),
                                   pol_rows[ids, :, 0, 0].mean(axis=1), nonpol_rows[ids].mean(axis=1)))
            return original(setup, exits, out, k, pol_rows, nonpol_rows)

        return bin_exits

    @contextlib.contextmanager
    def recording(self):
        saved = tracer._bin_exits
        tracer._bin_exits = self._wrap(saved)
        try:
            yield self
        finally:
            tracer._bin_exits = saved

    def arrays(self):
        return tuple(np.concatenate(col) for col in zip(*self.parts))


def trace_entry(scene_name: str, theta_deg: float, photons: int, chunk: int, seed: int, beta: float = 0.0):
    scene = load_scene(ROOT / "configs" / "scenes" / f"{scene_name}.yaml")
    opts = engine.RunOptions(theta_deg=theta_deg, photons=photons, seed=seed, workers=1, polarisation="both",
                             chunk_photons=chunk, event_mixture=beta)
    opts.validate()
    plan = make_plan(scene, "both")
    setup = engine.trace_setup(scene, plan, opts)
    stack = LayerStack(engine.heightfield_specs(scene), thickness=scene.thickness)
    tracer.warm_up(setup, stack)
    rec = ExitRecorder(scene.sensor.resolution)
    cpu0 = time.process_time()
    with rec.recording():
        for c, n in enumerate(engine.chunk_sizes(photons, chunk)):
            tracer.trace_chunk(setup, stack, n, engine.chunk_rng(seed, c), into=tracer.ChunkSums())
    return scene.sensor.resolution, rec.arrays(), time.process_time() - cpu0


def cell_stats(cell, nint, w_pol, w_non, cells):
    """Per cell of ``cells``: the statistics of the module docstring (NaN for empty cells)."""
    order = np.argsort(cell, kind="stable")
    cell, nint, w_pol, w_non = cell[order], nint[order], w_pol[order], w_non[order]
    starts = np.searchsorted(cell, cells)
    ends = np.searchsorted(cell, cells, side="right")
    rows = []
    for a, b in zip(starts, ends):
        n = b - a
        if n < 2:
            rows.append(None)
            continue
        wp, wn, ni = w_pol[a:b], w_non[a:b], nint[a:b]
        d = wp - wn
        top = np.argsort(-np.abs(d))[:max(1, n // 100)]
        rows.append({"n": n, "max_over_mean": wp.max() / wp.mean(), "ess_over_n": wp.sum() ** 2 / (wp ** 2).sum() / n,
                     "top1_var": (d[top] ** 2).sum() / max((d ** 2).sum(), 1e-300),
                     "d_over_w": np.abs(d).sum() / wp.sum(),
                     "rel_se_d": np.sqrt(n * (d ** 2).sum() - d.sum() ** 2) / max(abs(d.sum()), 1e-300) / np.sqrt(n),
                     "nint_top": float(np.median(ni[top])), "nint_all": float(np.median(ni))})
    return rows


def summarise(rows):
    rows = [r for r in rows if r is not None]
    if not rows:
        return None
    return {k: float(np.median([r[k] for r in rows])) for k in rows[0]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--entries", default="sim03:50,sim04:50,sim15:10,sim07:60", help="scene:theta, comma separated")
    ap.add_argument("--photons", type=int, default=1 << 20)
    ap.add_argument("--chunk-photons", type=int, default=1 << 15)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--dtheta-deg", type=float, default=5.0)
    ap.add_argument("--fraction", type=float, default=0.05, help="lobe threshold (fraction of the peak)")
    ap.add_argument("--event-mixture", default="0", help="comma-separated betas of the event choice (simcore.tracer)")
    args = ap.parse_args(argv)
    cols = ("n", "max_over_mean", "ess_over_n", "top1_var", "d_over_w", "rel_se_d", "nint_top", "nint_all")
    print("entry  beta  group  cells  " + "  ".join(cols) + "  (medians over the group's cells)")
    for entry, beta in ((e, float(b)) for e in args.entries.split(",") for b in args.event_mixture.split(",")):
        name, theta = entry.split(":")
        res, (pixel, nint, w_pol, w_non), cpu_s = trace_entry(name, float(theta), args.photons, args.chunk_photons,
                                                               args.seed, beta)
        grid = polar_cells(res, args.dtheta_deg)
        cell_of_pixel = grid.pixel_cell.ravel()
        cell = cell_of_pixel[pixel]
        inside = cell >= 0
        cell, nint, w_pol, w_non = cell[inside], nint[inside], w_pol[inside], w_non[inside]
        # the lobe on the cells' polarised BRDF (a channel mean here; the campaign's lobe needs every channel)
        f_pol = np.bincount(cell, weights=w_pol, minlength=grid.n_cells) / np.maximum(grid.n_pixels, 1)
        lobe = np.nonzero(significant_mask(f_pol[:, None], args.fraction, grid.valid))[0]
        stats = cell_stats(cell, nint, w_pol, w_non, lobe)
        rel = np.array([r["rel_se_d"] if r is not None else np.inf for r in stats])
        groups = {"lobe": stats, "grazing": [s for s, c in zip(stats, lobe) if grid.grazing[c]],
                  "worst5": [stats[i] for i in np.argsort(-rel)[:5]]}
        for gname, rows in groups.items():
            s = summarise(rows)
            line = "  ".join(f"{s[k]:.3g}" for k in cols) if s else "(no cells)"
            print(f"{entry}  {beta:g}  {gname}  {len(rows)}  {line}")
        print(f"{entry}  {beta:g}: {len(w_pol)} exits, {cpu_s:.0f} CPU-s", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
