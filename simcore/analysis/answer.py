"""The campaign's question for one (simulation, angle) entry, answered with an interval.

*Does ignoring polarisation change this lobe, and by how much?*  The statistic is the paper's:
the maximum over the lobe cells of ``ADM`` (and, for conductors, ``MDM``), see
:mod:`simcore.analysis.difference`.  Its interval and the entry's status follow
docs/statistics.md:

* the per-cell standard errors come from the independent batches of the entry's chunks
  (``simulate.batches_per_chunk`` batches a chunk: the campaign's chunk jobs bin them to the
  analysis cells as they finish, ``cells.npz`` of :func:`write_batch_cells`; other runs keep
  their pixels, ``batches.npz`` of :func:`simcore.run.write_batches`),
  by the delete-one jackknife (:func:`simcore.analysis.intervals.dm_estimate`);
* the interval of the maximum over the *true* lobe covers the lobe mask's uncertainty as well
  as the values' (:func:`simcore.analysis.lobe_bounds.robust_lobe_intervals`, docs/statistics.md
  section 7); the simultaneous (Bonferroni, Student-t) interval conditional on the data-chosen
  lobe (:func:`simcore.analysis.intervals.max_interval`, section 3) is kept beside it;
* an adaptive entry is looked at once a round and spends ``1/looks`` of the error rate at each
  look (:attr:`Targets.look_confidence`, section 8);
* ``resolved``: the interval lies within +-``rel_half_width`` of the value; ``bounded``: its
  upper end is below ``decision_level``; otherwise the entry is open (and, when the campaign has
  no photons left for it, ``threshold`` if a cell on the lobe threshold could change the answer,
  else ``budget``);
* the photons an open entry still needs are predicted from the 1/sqrt(N) scaling of every lobe
  cell's errors, of ``f_pol`` and of the values
  (:func:`simcore.analysis.lobe_bounds.photons_to_answer_robust`).

The lobe (cells with ``f_pol >= fraction x peak`` at every wavelength) is taken on the merged
image, on analysis cells of comparable solid angle up to the horizon
(:func:`simcore.analysis.intervals.polar_cells`), or on the Cartesian grids kept for comparison.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .. import io
from ..errors import InputError
from .difference import significant_mask
from .intervals import CellGrid, cartesian_cells, classify, dm_estimate, max_interval, polar_cells
from .lobe_bounds import photons_to_answer_robust, robust_lobe_intervals


@dataclass(frozen=True)
class Targets:
    """What counts as an answer (configs/campaign/*.yaml ``targets``)."""

    confidence: float = 0.95  #: two-sided confidence of the whole procedure (every look, mask and values)
    rel_half_width: float = 0.2  #: resolved: interval within +-this fraction of the value
    decision_level: float = 0.01  #: bounded: upper end of the interval below this (a fraction, 0.01 = 1 %)
    margin: float = 1.2  #: factor on the predicted photons still needed
    looks: int = 1  #: the looks at which an entry may stop (the campaign's rounds); each gets 1/looks of the error rate
    mask_share: float = 0.5  #: the share of each look's error rate spent on the lobe mask (docs/statistics.md, section 7)

    def __post_init__(self):
        if not (isinstance(self.looks, int) and self.looks >= 1):
            raise InputError("targets.looks", f"{self.looks!r}", "a whole number >= 1")
        if not 0 < self.mask_share < 1:
            raise InputError("targets.mask_share", f"{self.mask_share!r}", "(0, 1)")

    @property
    def look_confidence(self) -> float:
        """The confidence of one look's interval, ``1 - (1 - confidence) / looks`` (Bonferroni over
        the looks: the entry's reported interval misses with probability at most ``1 - confidence``
        whichever look it stops at; docs/statistics.md, section 8)."""
        return 1.0 - (1.0 - self.confidence) / self.looks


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
#: A chunk run's batches binned to the campaign's analysis cells (written by the chunk job,
#: :func:`write_batch_cells`); :func:`binned_batches` reads it instead of ``batches.npz``.
CELLS_FILE = "cells.npz"


def bin_batches(arrays, cell_specs, grids=None, source: str = "the batches") -> dict:
    """The batch images of one run (the arrays of :func:`simcore.sensor.batch_images`:
    ``pol``, ``nonpol`` ``(B, R, R, K)``, ``n_hit`` ``(B,)``) binned to each cell grid:
    ``{label: (pol (B, C, K), nonpol (B, C, K))}`` (cell means, float64, NaN in invalid cells).
    ``grids``: a dict of :class:`CellGrid` by label, filled with the grids it builds; ``source``
    names the batches in errors."""
    if "pol" not in arrays or "nonpol" not in arrays:
        raise InputError("chunk", f"{source} lack the polarised or the non-polarised images (needs polarisation: both)")
    pol, nonpol = arrays["pol"], arrays["nonpol"]
    res = pol.shape[1]
    grids = {} if grids is None else grids
    out = {}
    for spec in cell_specs:
        if spec.label not in grids:
            grids[spec.label] = spec.build(res)
        g = grids[spec.label]
        if g.resolution != res:
            raise InputError("chunk", f"{source} have sensor resolution {res}, not {g.resolution}")
        out[spec.label] = (g.bin(pol), g.bin(nonpol))
    return out


def write_batch_cells(path, arrays, cell_specs) -> None:
    """``cells.npz`` of a chunk run: ``n_hit (B,)``, the sensor ``resolution`` and, per cell grid
    ``label``, ``{label}.pol`` and ``{label}.nonpol`` ``(B, C, K)`` from :func:`bin_batches`, with
    ``{label}.spec`` (the :class:`CellSpec` as JSON, checked on reading).  Stored uncompressed
    (27 MB for a 9-wavelength chunk of the default preset, against 52 MB of deflated pixels), it is
    read in a fraction of a second: the interval jobs no longer re-bin every chunk's batch images."""
    out = {"n_hit": np.asarray(arrays["n_hit"]), "resolution": np.int64(arrays["pol"].shape[1])}
    specs = {spec.label: spec for spec in cell_specs}
    for label, (pol, nonpol) in bin_batches(arrays, specs.values()).items():
        out[f"{label}.pol"], out[f"{label}.nonpol"] = pol, nonpol
        out[f"{label}.spec"] = np.array(json.dumps(asdict(specs[label]), sort_keys=True))
    io.write_npz(path, compress=False, **out)


def _read_batch_cells(path: Path, cell_specs, grids: dict):
    with np.load(path) as b:
        res, out = int(b["resolution"]), {}
        for spec in cell_specs:
            key = f"{spec.label}.spec"
            if key not in b:
                raise InputError("chunk", f"{path} has no {spec.label} cells (rerun the chunk: the analysis cells changed)")
            if json.loads(str(b[key])) != asdict(spec):
                raise InputError("chunk", f"{path} holds other {spec.label} cells than asked for (rerun the chunk)")
            out[spec.label] = (b[f"{spec.label}.pol"], b[f"{spec.label}.nonpol"])
            if spec.label not in grids:
                grids[spec.label] = spec.build(res)
            if grids[spec.label].resolution != res:
                raise InputError("chunk", f"{path} has sensor resolution {res}, not {grids[spec.label].resolution}")
        return out, b["n_hit"]


def binned_batches(chunk_dirs, cell_specs):
    """Every batch of every chunk run, binned to each cell grid.

    Returns ``(grids, binned, n_hit)``: ``grids[label]`` the :class:`CellGrid`,
    ``binned[label] = (pol (B, C, K), nonpol (B, C, K))``, ``n_hit (B,)``.  A chunk's
    ``cells.npz`` (:func:`write_batch_cells`, the campaign's chunks) is read as it is; otherwise
    its ``batches.npz`` is binned as soon as it is read, so memory stays at one chunk's images.
    Both give the same numbers.
    """
    grids, parts, hits = {}, {}, []
    for d in chunk_dirs:
        d = Path(d)
        if (d / CELLS_FILE).exists():
            binned, n_hit = _read_batch_cells(d / CELLS_FILE, cell_specs, grids)
        else:
            path = d / "batches.npz"
            if not path.exists():
                raise InputError("chunk", f"{d} has no {CELLS_FILE} or batches.npz (run with --batch-images)")
            with np.load(path) as b:
                arrays = {k: b[k] for k in ("pol", "nonpol", "n_hit") if k in b}
            binned = bin_batches(arrays, cell_specs, grids, source=str(path))
            n_hit = arrays["n_hit"]
        for label, pair in binned.items():
            parts.setdefault(label, []).append(pair)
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
    """Max ADM (and MDM) over the ``fraction`` lobe with intervals, statuses and photons needed.

    ``value``, ``low``, ``high``, ``status`` and ``photons_needed`` are those of the interval over
    the true lobe (:func:`simcore.analysis.lobe_bounds.robust_lobe_intervals`, at
    :attr:`Targets.look_confidence`); ``low_given_mask``, ``high_given_mask`` and
    ``status_given_mask`` those of the interval conditional on the lobe chosen from the data
    (:func:`~simcore.analysis.intervals.max_interval`, docs/statistics.md section 3), which
    ``n_cells`` counts; ``value_surely``, ``value_possibly``, ``cells_surely``, ``cells_possibly``
    and ``threshold_matters`` describe the mask's uncertainty (section 7)."""
    valid = grid.valid & np.all(np.isfinite(est.f_pol), axis=-1)
    mask = significant_mask(est.f_pol, fraction, valid)
    dof = est.n_batches - 1
    k = est.f_pol.shape[-1]
    confidence = targets.look_confidence
    robust = robust_lobe_intervals(est, fraction, valid, confidence, targets.mask_share)
    out = {"fraction": fraction, "n_cells": int(mask.sum()), "cells_surely": int(robust["lobe"].surely.sum()),
           "cells_possibly": int(robust["lobe"].possibly.sum())}
    quantities = [("adm", est.adm, est.se_adm, False)]
    if conductor:
        mask_k = np.broadcast_to(mask[:, None], est.dm.shape)
        quantities.append(("mdm", est.dm.ravel(), est.se_dm.ravel(), True))
    for name, values, se, per_wl in quantities:
        m = mask_k.ravel() if per_wl else mask
        given = max_interval(values, se, m, confidence, dof)
        r = robust[name]
        entry = _interval_dict(given, grid, per_wl, k)
        entry.update({"low": r.low, "high": r.high, "low_given_mask": given.low, "high_given_mask": given.high,
                      "value_surely": r.value_surely, "value_possibly": r.value_possibly,
                      "threshold_matters": r.threshold_matters, "z_given_mask": given.z, "z": r.z})
        entry["status"] = classify(r.as_max_interval(), targets.rel_half_width, targets.decision_level)
        entry["status_given_mask"] = classify(given, targets.rel_half_width, targets.decision_level)
        entry["photons_needed"] = int(photons_to_answer_robust(
            est, fraction, name, photons, valid, targets.rel_half_width, targets.decision_level, targets.margin,
            confidence, targets.mask_share))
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
