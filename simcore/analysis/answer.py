"""The campaign's question for one (simulation, angle) entry, answered with an interval.

*Does ignoring polarisation change this lobe, and by how much?*  The statistic is the paper's:
the maximum over the lobe cells of ``ADM`` (and, for conductors, ``MDM``), see
:mod:`simcore.analysis.difference`.  Its interval and the entry's status follow
docs/statistics.md:

* the per-cell standard errors come from the independent batches of the entry's chunks
  (``batches.npz`` of every chunk run: ``simulate.batches_per_chunk`` batches a chunk, :func:`simcore.run.write_batches`),
  by the delete-one jackknife (:func:`simcore.analysis.intervals.dm_estimate`);
* the interval of the maximum is the simultaneous (Bonferroni, Student-t) one of
  :func:`simcore.analysis.intervals.max_interval`;
* ``resolved``: the interval lies within +-``rel_half_width`` of the value; ``bounded``: its
  upper end is below ``decision_level``; otherwise the entry is open (and ``budget`` when the
  campaign has no photons left for it);
* the photons an open entry still needs are predicted from the 1/sqrt(N) scaling of the
  interval (:func:`simcore.analysis.intervals.photons_to_answer`).

The lobe (cells with ``f_pol >= fraction x peak`` at every wavelength) is taken on the merged
image, on analysis cells of comparable solid angle up to the horizon
(:func:`simcore.analysis.intervals.polar_cells`), or on the Cartesian grids kept for comparison.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from .difference import significant_mask
from .intervals import CellGrid, cartesian_cells, classify, dm_estimate, max_interval, photons_to_answer, polar_cells


@dataclass(frozen=True)
class Targets:
    """What counts as an answer (configs/campaign/*.yaml ``targets``)."""

    confidence: float = 0.95  #: two-sided confidence of every interval
    rel_half_width: float = 0.2  #: resolved: interval within +-this fraction of the value
    decision_level: float = 0.01  #: bounded: upper end of the interval below this (a fraction, 0.01 = 1 %)
    margin: float = 1.2  #: factor on the predicted photons still needed


@dataclass(frozen=True)
class CellSpec:
    """Analysis cells: ``polar`` (docs/statistics.md) or a Cartesian ``grid`` x ``grid``."""

    kind: str = "polar"
    dtheta_deg: float = 5.0
    min_band_width_px: float = 2.0
    min_pixels: int = 4
    grid: int | None = None  #: Cartesian cells per edge; for extra polar grids, their tag (the band width in degrees)

    def build(self, resolution: int) -> CellGrid:
        if self.kind == "polar":
            return polar_cells(resolution, self.dtheta_deg, self.min_band_width_px, self.min_pixels)
        if self.kind == "cartesian" and self.grid:
            if resolution % int(self.grid):
                raise InputError("analysis grid", f"{self.grid} does not divide the sensor resolution {resolution}")
            return cartesian_cells(resolution, int(self.grid))
        raise InputError("analysis cells", f"{self.kind!r}", "polar, or cartesian with a grid")

    @property
    def label(self) -> str:
        """``polar`` (the headline cells), ``polar{dtheta}`` (other band widths), ``g{grid}`` (Cartesian)."""
        if self.kind == "polar":
            return "polar" if self.grid is None else f"polar{self.grid}"
        return f"g{self.grid}"


# ----------------------------------------------------------------------------- batches
def binned_batches(chunk_dirs, cell_specs):
    """Every batch of every chunk run, binned to each cell grid.

    Returns ``(grids, binned, n_hit)``: ``grids[label]`` the :class:`CellGrid`,
    ``binned[label] = (pol (B, C, K), nonpol (B, C, K))``, ``n_hit (B,)``; a chunk's pixels are
    binned as soon as it is read, so memory stays at one chunk's images.
    """
    grids, parts, hits = {}, {}, []
    for d in chunk_dirs:
        path = Path(d) / "batches.npz"
        if not path.exists():
            raise InputError("chunk", f"{d} has no batches.npz (run with --batch-images)")
        with np.load(path) as b:
            if "pol" not in b or "nonpol" not in b:
                raise InputError("chunk", f"{path} lacks the polarised or the non-polarised images (needs polarisation: both)")
            pol, nonpol, n_hit = b["pol"], b["nonpol"], b["n_hit"]
        res = pol.shape[1]
        for spec in cell_specs:
            if spec.label not in grids:
                grids[spec.label] = spec.build(res)
            g = grids[spec.label]
            if g.resolution != res:
                raise InputError("chunk", f"{d} has sensor resolution {res}, not {g.resolution}")
            parts.setdefault(spec.label, []).append((g.bin(pol), g.bin(nonpol)))
        hits.append(np.asarray(n_hit, float))
    if not hits:
        raise InputError("chunks", "no chunk runs given", ">= 1")
    binned = {k: (np.concatenate([p for p, _ in v]), np.concatenate([n for _, n in v])) for k, v in parts.items()}
    return grids, binned, np.concatenate(hits)


# ----------------------------------------------------------------------------- one lobe
def _interval_dict(iv, grid: CellGrid, per_wavelength: bool, k: int):
    out = {"value": iv.value, "low": iv.low, "high": iv.high, "n_tests": int(iv.n_cells), "z": iv.z}
    cell = None
    if iv.argmax is not None and iv.argmax >= 0:
        cell = int(iv.argmax // k) if per_wavelength else int(iv.argmax)
    out["argmax_cell"] = cell
    out["argmax_theta_o_deg"] = float(grid.theta_deg[cell]) if cell is not None else None
    out["argmax_phi_o_deg"] = float(grid.phi_deg[cell]) if cell is not None else None
    out["argmax_edge"] = bool(grid.edge[cell]) if cell is not None else None
    return out


def lobe_answer(est, grid: CellGrid, fraction: float, targets: Targets, photons: int, conductor: bool) -> dict:
    """Max ADM (and MDM) over the ``fraction`` lobe with intervals, statuses and photons needed."""
    valid = grid.valid & np.all(np.isfinite(est.f_pol), axis=-1)
    mask = significant_mask(est.f_pol, fraction, valid)
    dof = est.n_batches - 1
    k = est.f_pol.shape[-1]
    out = {"fraction": fraction, "n_cells": int(mask.sum())}
    quantities = [("adm", est.adm, est.se_adm, False)]
    if conductor:
        mask_k = np.broadcast_to(mask[:, None], est.dm.shape)
        quantities.append(("mdm", est.dm.ravel(), est.se_dm.ravel(), True))
    for name, values, se, per_wl in quantities:
        m = mask_k.ravel() if per_wl else mask
        iv = max_interval(values, se, m, targets.confidence, dof)
        entry = _interval_dict(iv, grid, per_wl, k)
        entry["status"] = classify(iv, targets.rel_half_width, targets.decision_level)
        entry["photons_needed"] = int(photons_to_answer(iv, photons, targets.rel_half_width, targets.decision_level,
                                                        targets.margin, dof, targets.confidence))
        out[name] = entry
    return out


def entry_answer(chunk_dirs, summary_of_first: dict, targets: Targets, fractions, cell_specs, headline: float,
                 half: bool = False, batches=None) -> dict:
    """Intervals of one entry on every cell grid and lobe fraction; the headline answer on the first grid.

    ``half``: from the first half of the batches (in chunk order) only, half the photons (the
    stability check of doubling the photons; the chunks hold equal batches).
    ``batches``: the chunks' batches already binned to (at least) these cell grids, as returned by
    :func:`binned_batches`, so that several answers from the same chunks read them once."""
    grids, binned, n_hit = batches if batches is not None else binned_batches(chunk_dirs, cell_specs)
    photons = int(summary_of_first["photons"]) * len(chunk_dirs)
    if half:  # the first half of the batches, read once with the rest
        first = len(n_hit) // 2
        binned = {k: (pol[:first], nonpol[:first]) for k, (pol, nonpol) in binned.items()}
        photons, n_hit = photons * first // len(n_hit), n_hit[:first]
    layers = summary_of_first.get("layers", [])
    conductor = any(not str(layer).startswith("dielectric") for layer in layers)
    out = {"scene": summary_of_first.get("scene"), "theta_deg": summary_of_first["theta_deg"], "photons": photons,
           "chunks": len(chunk_dirs), "n_batches": int(len(n_hit)), "n_hit": float(n_hit.sum()),
           "layers": layers, "conductor": conductor, "targets": targets.__dict__, "grids": {}}
    for spec in cell_specs:
        g = grids[spec.label]
        est = dm_estimate(*binned[spec.label], n_hit)
        out["grids"][spec.label] = {
            "kind": g.kind, "n_cells": int(g.valid.sum()),
            "grazing_from_deg": g.grazing_from_deg,
            "lobes": {f"{f:g}": lobe_answer(est, g, float(f), targets, photons, conductor) for f in fractions},
        }
    head = out["grids"][cell_specs[0].label]["lobes"][f"{headline:g}"]
    statuses = [head["adm"]["status"]] + ([head["mdm"]["status"]] if conductor else [])
    needed = [head["adm"]["photons_needed"]] + ([head["mdm"]["photons_needed"]] if conductor else [])
    out["headline"] = {"grid": cell_specs[0].label, "fraction": headline, "answered": all(s is not None for s in statuses),
                       "photons_needed": int(max(needed))}
    return out


def read_json(path) -> dict:
    return json.loads(Path(path).read_text())
