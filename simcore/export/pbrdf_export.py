"""``simcore pbrdf``: simulate a scene's Mueller-matrix BRDF at K incidence angles and write it
as a Mitsuba 3 ``measured_polarized`` table, with its errors beside it.

The resampling is :mod:`simcore.export.pbrdf` (pure functions); this module runs the
simulations (the engine's building blocks, as ``simcore run --mueller`` traces them) and writes
the files, each atomically (:mod:`simcore.io`):

* ``FILE.pbsdf`` - the table (Mitsuba's TensorFile, written by ``mitsuba.tensor_io.write``);
* ``FILE.errors.npz`` - per table entry the Monte Carlo standard error ``M_se`` and the measured
  interpolation error ``M_interp`` (float16, the shape of ``M``);
* ``FILE.json`` - the record: scene, options, incidence angles, energy split per angle, the
  errors' summaries, time and size.

With ``nonpol_out`` the non-polarised estimate of the same photon paths is written as a second
table (a depolariser, only ``M00``) with its own side files.  What the table holds and how it
was resampled: docs/pbrdf.md.
"""

from __future__ import annotations

import contextlib
import io as _io
import os
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .. import io
from ..engine import CHUNK_PHOTONS, MAX_PHOTONS, RunOptions, energy_split, heightfield_specs, package_versions, \
    trace_photons, trace_setup, check_counters
from ..errors import InputError
from ..plan import make_plan
from ..scene import Scene
from ..sensor import brdf_images
from ..surfaces.stack import LayerStack
from . import pbrdf

#: independent batches per incidence angle (the standard errors' degrees of freedom + 1)
BATCHES = 8
#: nodes resampled at a time (bounds the memory of the lookups)
BLOCK_NODES = 8192
MAX_INCIDENCE_ANGLES = 90


@dataclass(frozen=True)
class PbrdfOptions:
    """The options of ``simcore pbrdf`` (checked by :meth:`validate`)."""

    #: photons per incidence angle, split over :data:`BATCHES` batches
    photons: int = 10**6
    #: how many incidence angles, at :func:`~simcore.export.pbrdf.incidence_angles_deg`
    incidence_angles: int = 10
    #: table nodes ``(n_phi_d, n_theta_d, n_theta_h)``
    grid: tuple = pbrdf.DEFAULT_GRID
    seed: int = 1
    workers: int | None = None
    progress: bool = False
    chunk_photons: int = CHUNK_PHOTONS
    max_interactions: int = 256

    def validate(self):
        if isinstance(self.photons, bool) or not isinstance(self.photons, (int, np.integer)) \
                or not BATCHES <= self.photons <= MAX_PHOTONS:
            raise InputError("--photons", f"{self.photons!r}", f"{BATCHES}..{MAX_PHOTONS:g}")
        if not isinstance(self.incidence_angles, (int, np.integer)) or not 4 <= self.incidence_angles <= MAX_INCIDENCE_ANGLES:
            raise InputError("--incidence-angles", f"{self.incidence_angles!r}", f"4..{MAX_INCIDENCE_ANGLES}")
        grid = tuple(self.grid)
        if len(grid) != 3 or not all(isinstance(g, (int, np.integer)) and g >= 3 for g in grid):
            raise InputError("--grid", f"{self.grid!r}", "three whole numbers NPHI,NTHETA_D,NTHETA_H, each >= 3")
        if grid[0] % 2 == 0:
            raise InputError("--grid", f"NPHI = {grid[0]} is even", "an odd NPHI: phi_d = 0 and +-pi are nodes")
        if pbrdf.table_bytes(grid) > pbrdf.MAX_TABLE_BYTES:
            raise InputError("--grid", f"{grid} makes a table of {pbrdf.table_bytes(grid) / 1e6:.0f} MB",
                             f"at most {pbrdf.MAX_TABLE_BYTES / 1e6:.0f} MB: NPHI*NTHETA_D*NTHETA_H <= "
                             f"{pbrdf.MAX_TABLE_BYTES // (pbrdf.N_WAVELENGTHS * 64)}")
        if not isinstance(self.seed, (int, np.integer)) or not 0 <= self.seed < 2**63:
            raise InputError("--seed", f"{self.seed!r}", "0..2^63-1")
        if self.workers is not None and not 1 <= self.workers <= 256:
            raise InputError("--workers", f"{self.workers!r}", "1..256")
        RunOptions(theta_deg=0.0, chunk_photons=self.chunk_photons, max_interactions=self.max_interactions).validate()


def table_wavelengths(scene: Scene) -> tuple:
    """The scene's wavelengths the table holds: exactly :data:`~simcore.export.pbrdf.N_WAVELENGTHS`
    in :data:`~simcore.export.pbrdf.WAVELENGTH_RANGE_NM`, whole nanometres (the plugin reads
    them as uint16)."""
    lo, hi = pbrdf.WAVELENGTH_RANGE_NM
    inside = [w for w in scene.wavelengths_nm if lo <= w <= hi]
    allowed = f"exactly {pbrdf.N_WAVELENGTHS} wavelengths in [{lo:g}, {hi:g}] nm, whole nanometres"
    if len(inside) != pbrdf.N_WAVELENGTHS:
        raise InputError("wavelengths_nm", f"{len(inside)} of the scene's wavelengths lie in [{lo:g}, {hi:g}] nm", allowed)
    if any(not float(w).is_integer() for w in inside):
        raise InputError("wavelengths_nm", f"{[w for w in inside if not float(w).is_integer()][0]:g} nm is not a whole number", allowed)
    return tuple(sorted(inside))


def check_scene(scene: Scene) -> Scene:
    """Refuse, with one line, a scene the plugin cannot represent; return the scene restricted
    to the table's wavelengths."""
    for i, layer in enumerate(scene.layers):
        if not layer.isotropic:
            raise InputError(f"layers[{i}].roughness", f"anisotropic ({layer.alpha_x:g}, {layer.alpha_y:g})",
                             "isotropic roughness: measured_polarized tabulates isotropic BRDFs")
    index_above = 1.0
    reflects = False
    for layer in scene.layers:
        m = layer.material
        if m.kind != "dielectric" or m.ior != index_above:
            reflects = True
            break
        index_above = m.ior
    if not reflects:
        raise InputError("layers", "no interface has an index step: the lobe is transmitted only",
                         "a scene that reflects (measured_polarized is a reflection BRDF)")
    return scene.with_overrides(wavelengths_nm=table_wavelengths(scene))


def side_paths(out) -> dict:
    """The files of a table ``out``: ``{"table", "errors", "record"}``."""
    out = Path(out)
    stem = out.name[: -len(out.suffix)] if out.suffix else out.name
    return {"table": out, "errors": out.with_name(stem + ".errors.npz"), "record": out.with_name(stem + ".json")}


def batch_seed(seed: int, angle: int, batch: int) -> int:
    """A 63-bit seed for batch ``batch`` of incidence angle ``angle`` of a table seeded ``seed``."""
    state = np.random.SeedSequence([int(seed), int(angle), int(batch), 0x9B2DF]).generate_state(2, np.uint32)
    return (int(state[0]) << 31) ^ int(state[1])


def mueller_image(images, mode: str):
    """The upper sensor's image of a run as ``(R*R, K, 4, 4)`` float64 (both bounce orders):
    the Mueller-matrix BRDF for ``pol``, the non-polarised intensity as ``M00`` for ``nonpol``."""
    up = images["up"]
    if mode == "pol":
        img = up["pol"].sum(axis=0)
    else:
        nonpol = up["nonpol"].sum(axis=0)
        img = np.zeros(nonpol.shape + (4, 4))
        img[..., 0, 0] = nonpol
    r = img.shape[0]
    return np.ascontiguousarray(img.reshape((r * r,) + img.shape[2:]), dtype=np.float64)


class _Accumulator:
    """The table of one mode: per node the interpolated mean and its variance."""

    def __init__(self, n_nodes, n_wl):
        self.value = np.zeros((n_nodes, n_wl, 4, 4), np.float32)
        self.var = np.zeros((n_nodes, n_wl, 4, 4), np.float32)
        self.mean_images = []


def fill_tables(scene: Scene, opts: PbrdfOptions, modes=("pol",), log=None):
    """Simulate ``scene`` (already :func:`check_scene`-ed) and resample it: returns
    ``(tables, record)`` with per mode ``{"M", "M_se", "M_interp"}`` arrays of the table's shape
    and the run record."""
    opts.validate()
    t0 = time.perf_counter()
    grid_rad = pbrdf.table_grid(*opts.grid)
    geom = pbrdf.node_geometry(grid_rad)
    valid = np.flatnonzero(geom["valid"])
    n_wl = len(scene.wavelengths_nm)
    thetas = pbrdf.incidence_angles_deg(opts.incidence_angles)
    lo, hi, w_hi = pbrdf.incidence_weights(geom["theta_i_deg"][valid], thetas)
    h, w_out, e = geom["h"][valid], geom["w_out"][valid], geom["e"][valid]
    theta_i = geom["theta_i_deg"][valid]
    position = (theta_i - thetas[0]) / (thetas[1] - thetas[0])
    inner = np.clip(np.rint(position).astype(int), 1, len(thetas) - 2)
    other = np.clip(np.where(position >= inner, inner - 1, inner + 1), 1, len(thetas) - 2)
    other = np.where(other == inner, np.clip(2 * inner - other, 1, len(thetas) - 2), other)
    # a node's runs (the bracketing two, and the three of its error estimate) all follow its half
    # vector, or all look at its own exit direction
    aligned = _aligned_mask(thetas, h, w_out, (lo, hi, inner - 1, inner, inner + 1, other - 1, other + 1))
    factor = pbrdf.incidence_factor(theta_i, w_out, thetas, h, aligned)
    acc = {m: _Accumulator(len(valid), n_wl) for m in modes}
    plan = make_plan(scene, "both" if "nonpol" in modes else "polarised", mueller=True, lower_sensor=False)
    specs = heightfield_specs(scene)
    stack = LayerStack(specs, thickness=scene.thickness)
    workers = opts.workers or os.cpu_count() or 1
    resolution = scene.sensor.resolution
    sizes = [opts.photons // BATCHES + (1 if b < opts.photons % BATCHES else 0) for b in range(BATCHES)]
    bar = None
    if opts.progress:
        from tqdm import tqdm

        bar = tqdm(total=opts.photons * len(thetas), unit="photon", unit_scale=True, desc="pbrdf", file=sys.stderr)
    per_angle = []
    trace_s = 0.0
    for k, theta in enumerate(thetas):
        ro = RunOptions(theta_deg=float(theta), mueller=True, polarisation=plan_mode(modes), workers=workers,
                        chunk_photons=opts.chunk_photons, max_interactions=opts.max_interactions)
        setup = trace_setup(scene, plan, ro)
        use = np.flatnonzero((lo == k) | (hi == k))
        weight = np.where(lo[use] == k, 1.0 - w_hi[use], 0.0) + np.where(hi[use] == k, w_hi[use], 0.0)
        s1 = {m: np.zeros((len(use), n_wl, 4, 4)) for m in modes}
        s2 = {m: np.zeros((len(use), n_wl, 4, 4)) for m in modes}
        mean_img = {m: 0.0 for m in modes}
        counters, energy = {}, []
        t_angle = time.perf_counter()
        for b, n in enumerate(sizes):
            sums = trace_photons(specs, setup, n, batch_seed(opts.seed, k, b), workers, opts.chunk_photons, False,
                                 stack=stack)
            check_counters(sums.counters)
            n_hit = sums.counters["hit"]
            for key, val in sums.counters.items():
                counters[key] = counters.get(key, 0) + val
            energy.append(energy_split(sums, n_hit, n_wl))
            images = brdf_images(sums, n_hit, resolution, plan.wavelengths_nm, plan.traced_channels)
            for m in modes:
                img = mueller_image(images, m)
                mean_img[m] = mean_img[m] + img / BATCHES
                for start in range(0, len(use), BLOCK_NODES):
                    sl = slice(start, start + BLOCK_NODES)
                    nodes = use[sl]
                    f = pbrdf.run_value(img, resolution, theta, h[nodes], w_out[nodes], e[nodes], aligned[nodes])
                    s1[m][sl] += f
                    s2[m][sl] += f * f
            if bar is not None:
                bar.update(n)
        trace_s += time.perf_counter() - t_angle
        for m in modes:
            mean = s1[m] / BATCHES
            var_mean = np.maximum(s2[m] / BATCHES - mean * mean, 0.0) / (BATCHES - 1)
            wk = (weight / factor[use])[:, None, None, None]
            acc[m].value[use] += (wk * mean).astype(np.float32)
            acc[m].var[use] += (wk * wk * var_mean).astype(np.float32)
            acc[m].mean_images.append(mean_img[m].astype(np.float32))
        per_angle.append({"theta_deg": float(theta), "counters": counters, "energy": _mean_energy(energy)})
        if log is not None:
            log(f"theta={theta:g}: {counters.get('hit', 0)} hits")
    if bar is not None:
        bar.close()
    tables = {}
    shape = tuple(opts.grid) + (n_wl, 4, 4)
    for m in modes:
        resample_err = np.zeros((len(valid), n_wl, 4, 4), np.float32)
        for start in range(0, len(valid), BLOCK_NODES):
            sl = slice(start, start + BLOCK_NODES)
            resample_err[sl] = incidence_error(acc[m].mean_images, resolution, thetas, inner[sl], other[sl], factor[sl],
                                            h[sl], w_out[sl], e[sl], aligned[sl])
            resample_err[sl] += pixel_error(acc[m].mean_images, resolution, thetas, lo[sl], hi[sl], w_hi[sl], factor[sl],
                                         h[sl], w_out[sl], e[sl], aligned[sl])
        full = {name: np.full((int(np.prod(opts.grid)), n_wl, 4, 4), np.nan, np.float32) for name in ("M", "M_se", "resample_err")}
        full["M"][valid] = acc[m].value
        full["M_se"][valid] = np.sqrt(acc[m].var)
        full["resample_err"][valid] = resample_err
        table = full["M"].reshape(shape)
        grid_err = np.stack([pbrdf.second_difference_error(table[..., w, :, :]) for w in range(n_wl)], axis=3)
        interp = (grid_err + full["resample_err"].reshape(shape)).astype(np.float32)
        interp[np.isnan(table)] = np.nan
        tables[m] = {"M": table, "M_se": full["M_se"].reshape(shape), "M_interp": interp}
    record = {
        "scene": scene.name,
        "layers": [l.describe() for l in scene.layers],
        "datasets": [l.material.dataset() for l in scene.layers if l.material.dataset()],
        "wavelengths_nm": [int(w) for w in scene.wavelengths_nm],
        "options": {**asdict(opts), "grid": list(opts.grid), "batches": BATCHES, "workers": workers},
        "incidence_deg": [float(t) for t in thetas],
        "grid": {"phi_d_rad": "uniform on [-pi, pi]", "theta_d_rad": "uniform on [0, pi/2]",
                 "theta_h_rad": "(j/(n-1))^2 pi/2", "shape": list(opts.grid)},
        "mesh": {"size": specs[0].size, "resolutions": [s.resolution for s in specs], "seeds": [s.seed for s in specs]},
        "sensor_resolution": int(resolution),
        "per_angle": per_angle,
        "timing": {"trace_s": trace_s, "total_s": time.perf_counter() - t0},
        "versions": package_versions(),
    }
    return tables, record


def plan_mode(modes) -> str:
    return "both" if "nonpol" in modes else "polarised"


def _mean_energy(splits):
    out = {}
    for mode in splits[0]:
        out[mode] = {key: np.mean([s[mode][key] for s in splits], axis=0).tolist() for key in splits[0][mode]}
    return out


def _aligned_mask(thetas, h, w_out, run_indices):
    """Per node: whether every run it uses (``run_indices``: arrays of run numbers) can follow its
    half vector (:func:`~simcore.export.pbrdf.aligned_exit`)."""
    ok = np.ones(len(h), bool)
    for runs in run_indices:
        for j in np.unique(runs):
            sel = np.flatnonzero(runs == j)
            ok[sel] &= pbrdf.aligned_exit(thetas[j], h[sel], w_out[sel])[2]
    return ok


def incidence_error(mean_images, resolution, thetas, inner, other, factor, h, w_out, e, aligned):
    """The measured error of the linear interpolation in the incidence angle at each node, from
    the second differences ``d2(k) = F[k-1] - 2 F[k] + F[k+1]`` of the interpolated
    ``F = f cos theta_i cos theta_o`` (:func:`~simcore.export.pbrdf.run_value`) at the node's half
    vector (or exit direction, ``aligned``): ``(|d2(k)| + |d2(k) - d2(k')|) / 8`` with ``k`` the
    inner run nearest to the node and ``k'`` the adjacent inner run on the node's far side
    (``other``): the largest error of linear interpolation, ``h^2 |F''| / 8``, with the
    curvature allowed to change as much as it does over one run (which matters towards grazing
    incidence, beyond the last inner run); divided by the node's ``factor``."""
    out = np.zeros((len(inner),) + mean_images[0].shape[1:], np.float64)
    for kc, ko in {(int(a), int(b)) for a, b in zip(inner, other)}:
        sel = np.flatnonzero((inner == kc) & (other == ko))
        runs = sorted({kc - 1, kc, kc + 1, ko - 1, ko, ko + 1})
        vals = {j: pbrdf.run_value(mean_images[j], resolution, thetas[j], h[sel], w_out[sel], e[sel], aligned[sel])
                for j in runs}
        d2 = {k: vals[k - 1] - 2.0 * vals[k] + vals[k + 1] for k in {kc, ko}}
        out[sel] = (np.abs(d2[kc]) + np.abs(d2[kc] - d2[ko])) / 8.0
    out /= factor[:, None, None, None]
    return out.astype(np.float32)


def pixel_error(mean_images, resolution, thetas, lo, hi, w_hi, factor, h, w_out, e, aligned):
    """The measured error of reading a pixel average as the value at a direction: the
    incidence-interpolated half range of the four pixels each run's lookup uses
    (:func:`~simcore.export.pbrdf.run_pixel_spread`), divided by the node's ``factor``."""
    out = np.zeros((len(lo),) + mean_images[0].shape[1:], np.float64)
    for runs, weight in ((lo, 1.0 - w_hi), (hi, w_hi)):
        for k in np.unique(runs):
            sel = np.flatnonzero((runs == k) & (weight > 0))
            if len(sel):
                spread = pbrdf.run_pixel_spread(mean_images[k], resolution, thetas[k], h[sel], w_out[sel], e[sel],
                                                aligned[sel])
                out[sel] += weight[sel, None, None, None] * spread
    out /= factor[:, None, None, None]
    return out.astype(np.float32)


def tensor_fields(table: np.ndarray, grid, wavelengths_nm) -> dict:
    """The fields of a ``measured_polarized`` TensorFile (layout: docs/pbrdf.md)."""
    phi_d, theta_d, theta_h = pbrdf.table_grid(*grid)
    return {
        "phi_d": phi_d.astype(np.float32)[None, :],
        "theta_d": theta_d.astype(np.float32)[None, :],
        "theta_h": theta_h.astype(np.float32)[None, :],
        "wvls": np.asarray(wavelengths_nm, np.uint16),
        "M": np.ascontiguousarray(table, np.float32),
    }


def tensor_io():
    """Mitsuba's TensorFile writer and reader (``mitsuba.tensor_io``); one line if Mitsuba is missing."""
    try:
        from mitsuba.python import tensor_io as tio
    except ImportError:
        raise InputError("mitsuba", "not installed: the table is written with Mitsuba's TensorFile writer",
                         'pip install "simcore[mitsuba]"') from None
    return tio


def write_table(path, fields: dict):
    """Write a TensorFile atomically with ``mitsuba.tensor_io.write`` (its message goes nowhere)."""
    tio = tensor_io()
    with io.atomic_path(path) as tmp, contextlib.redirect_stdout(_io.StringIO()):
        tio.write(str(tmp), **fields)


def read_table(path) -> dict:
    tio = tensor_io()
    with contextlib.redirect_stdout(_io.StringIO()):
        return tio.read(str(path))


def export(scene: Scene, out, opts: PbrdfOptions, nonpol_out=None, log=None) -> dict:
    """Check, simulate, resample and write ``out`` (and with ``nonpol_out`` the non-polarised
    table); returns the record of ``out``."""
    opts.validate()
    scene = check_scene(scene)
    targets = {"pol": Path(out)}
    if nonpol_out is not None:
        targets["nonpol"] = Path(nonpol_out)
    for mode, path in targets.items():
        flag = "--out" if mode == "pol" else "--nonpol-out"
        if path.suffix != ".pbsdf":
            raise InputError(flag, f"{path.name} does not end in .pbsdf", "a FILE.pbsdf path")
        if not path.parent.is_dir():
            raise InputError(flag, f"folder {path.parent} does not exist", "a file in an existing folder")
        if not os.access(path.parent, os.W_OK):
            raise InputError(flag, f"cannot write to {path.parent}", "a writable folder")
    tensor_io()  # before any work: the writer must exist
    tables, record = fill_tables(scene, opts, modes=tuple(targets), log=log)
    records = {}
    for mode, path in targets.items():
        files = side_paths(path)
        t = tables[mode]
        fields = tensor_fields(t["M"], opts.grid, scene.wavelengths_nm)
        io.write_npz(files["errors"], M_se=t["M_se"].astype(np.float16), M_interp=t["M_interp"].astype(np.float16),
                     incidence_deg=np.asarray(record["incidence_deg"]))
        t_write = time.perf_counter()
        write_table(files["table"], fields)
        rec = dict(record, mode=mode, table=files["table"].name, errors=files["errors"].name,
                   size_bytes=files["table"].stat().st_size, summary=error_summary(t))
        rec["timing"] = dict(record["timing"], write_s=time.perf_counter() - t_write)
        io.write_json(files["record"], rec)
        records[mode] = rec
    return records["pol"]


def error_summary(t: dict) -> dict:
    """Per wavelength: the table's largest M00, and the median and largest standard error and
    interpolation error of M00 relative to it, over the nodes where M00 exceeds 5 % of its largest
    value (the lobe)."""
    m00 = t["M"][..., 0, 0]
    out = []
    for w in range(m00.shape[-1]):
        v = m00[..., w]
        peak = float(np.nanmax(v))
        lobe = np.nan_to_num(v) > 0.05 * peak
        se = t["M_se"][..., w, 0, 0][lobe] / peak
        ie = t["M_interp"][..., w, 0, 0][lobe] / peak
        out.append({"m00_max": peak, "lobe_nodes": int(lobe.sum()),
                    "se_rel_median": float(np.median(se)), "se_rel_max": float(se.max()),
                    "interp_rel_median": float(np.median(ie)), "interp_rel_max": float(ie.max())})
    return {"per_wavelength": out, "nan_fraction": float(np.isnan(m00[..., 0]).mean())}
