"""The ellipsometer runner: virtual-ellipsometer runs (paper §4.3-4.4): one Mueller simulation per incidence angle.

Two surfaces are supported:

* the procedural sandpaper (:mod:`simcore.surfaces.sandpaper`), an arbitrary mesh traced through
  ``LayerStack.from_meshes`` (:func:`run_sandpaper`);
* any scene file (e.g. ``configs/scenes/ellipsometry_gold_a0.3.yaml``), traced with the
  scene's own heightfield stack and the :class:`~simcore.tracer.TraceSetup` that
  ``simcore run --mueller`` would use (:func:`run_scene_ellipsometer`).

Detector binning.  The detector cones of :class:`~simcore.ellipsometry.instrument.Instrument` are
a few degrees wide, finer than a hemisphere sensor can resolve at a sane memory cost, so exit
photons are binned into them directly: :class:`EllipsometerDetector` is added to the run's
``TraceSetup.exit_detectors``; the tracer calls it with every chunk's upward exits (sensor
images, energies and counters are unchanged) and stores the cone sums in ``ChunkSums.pol``
under :data:`DETECTOR_KEY`, which ``ChunkSums.add`` sums like any other entry and
:func:`trace_batches` removes again.  The setup travels to worker processes with the rest of
the setup.  The photons' paths and random numbers do not depend on the detector.

Photons are traced in ``batches`` independent seeded batches (results depend only on the seed,
the photon count and the batch count, not on the number of workers); the scatter between
batches gives the standard errors of AOP and DOLP (jackknife).
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, replace

import numpy as np

from ..engine import CHUNK_PHOTONS, RunOptions, check_counters, heightfield_specs, trace_photons, trace_setup
from ..materials import metal_index
from ..plan import make_plan
from ..surfaces.sandpaper import sandpaper_mesh, surface_stats
from ..surfaces.stack import LayerStack
from ..tracer import COUNTERS, TraceSetup
from .instrument import Instrument, Measurement, bin_photons, measurement_from_sums

DETECTOR_KEY = "ellipsometer"
COUNT_KEY = "ellipsometer_count"


@dataclass(frozen=True)
class EllipsometerDetector:
    """Exit detector of the tracer (``TraceSetup.exit_detectors``): bins upward exits into the
    instrument's cones, sums keyed ``DETECTOR_KEY`` and photon counts ``COUNT_KEY``."""

    instrument: Instrument
    n_channels: int
    pol_columns: int

    def bin(self, w, ex, pol, order):
        if w is None:
            n_acc, n_det = len(self.instrument.acceptance_deg), len(self.instrument.exit_deg)
            return {DETECTOR_KEY: np.zeros((n_acc, n_det, 2, self.n_channels, 4, self.pol_columns)),
                    COUNT_KEY: np.zeros((n_acc, n_det, 2))}
        sums, counts = bin_photons(self.instrument, w, ex, pol, order)
        return {DETECTOR_KEY: sums, COUNT_KEY: counts}


def with_detector(setup: TraceSetup, instrument: Instrument) -> TraceSetup:
    """``setup`` with the instrument's detector added to its exit detectors."""
    det = EllipsometerDetector(instrument, setup.n_channels, setup.pol_columns)
    return replace(setup, exit_detectors=tuple(setup.exit_detectors) + (det,))


def batch_seed(seed: int, batch: int) -> int:
    """A 63-bit seed for batch ``batch`` of a run with ``seed``."""
    state = np.random.SeedSequence([int(seed), int(batch), 0xE11]).generate_state(2, np.uint32)
    return (int(state[0]) << 31) ^ int(state[1])


def trace_batches(setup: TraceSetup, instrument: Instrument, photons: int, seed: int, *, stack=None, specs=None,
                  workers: int = 1, batches: int = 8, chunk: int = CHUNK_PHOTONS, progress: bool = False):
    """Trace ``photons`` in ``batches`` seeded batches with detector binning.

    Returns ``(measurement, info)``: the :class:`Measurement` and a dict with the summed
    counters, diagnostics (``side_mismatch``, ``edge_wraps``, ``max_interactions_seen``), the
    energy split of the polarised and non-polarised estimates, and timings.
    """
    raw = _trace_raw(setup, instrument, photons, seed, stack=stack, specs=specs, workers=workers, batches=batches,
                     chunk=chunk, progress=progress)
    return _combine(instrument, [raw])


def _trace_raw(setup, instrument, photons, seed, *, stack=None, specs=None, workers=1, batches=8, chunk=CHUNK_PHOTONS,
               progress=False):
    if setup.pol_columns != 4:
        raise ValueError("an ellipsometer run needs Mueller accumulation (pol_columns = 4)")
    batches = max(1, min(int(batches), int(photons)))
    sizes = [photons // batches + (1 if b < photons % batches else 0) for b in range(batches)]
    t0 = time.perf_counter()
    raw = {"det": [], "cnt": [], "hits": [], "counters": {k: 0 for k in COUNTERS}, "energy": {},
           "diagnostics": {"side_mismatch": 0, "edge_wraps": 0, "max_interactions_seen": 0, "casts": 0},
           "photons": int(photons), "batches": batches, "workers": int(workers)}
    setup = with_detector(setup, instrument)
    for b, n in enumerate(sizes):
        sums = trace_photons(specs, setup, n, batch_seed(seed, b), workers, chunk, progress, stack=stack)
        check_counters(sums.counters)
        raw["det"].append(sums.pol.pop(DETECTOR_KEY))
        raw["cnt"].append(sums.pol.pop(COUNT_KEY))
        raw["hits"].append(sums.counters["hit"])
        for k in COUNTERS:
            raw["counters"][k] += sums.counters[k]
        diag = raw["diagnostics"]
        diag["side_mismatch"] += sums.side_mismatch
        diag["edge_wraps"] += sums.wraps
        diag["casts"] += sums.casts
        diag["max_interactions_seen"] = max(diag["max_interactions_seen"], sums.max_interactions_seen)
        for key, val in sums.energy.items():
            raw["energy"][key] = raw["energy"].get(key, 0.0) + val
    raw["trace_s"] = time.perf_counter() - t0
    return raw


def _combine(instrument, raws, extra=None):
    """One :class:`Measurement` from the batches of one or more raw traces (e.g. several meshes)."""
    counters = {k: sum(r["counters"][k] for r in raws) for k in COUNTERS}
    diag = {k: sum(r["diagnostics"][k] for r in raws) for k in ("side_mismatch", "edge_wraps", "casts")}
    diag["max_interactions_seen"] = max(r["diagnostics"]["max_interactions_seen"] for r in raws)
    energy = {}
    for r in raws:
        for key, val in r["energy"].items():
            energy[key] = energy.get(key, 0.0) + val
    n_hit = max(counters["hit"], 1)
    split = {}
    for (side, mode), val in energy.items():
        v = np.asarray(val)[:, 0] / n_hit  # channel 0 (one wavelength)
        split.setdefault(mode, {})[f"{'R' if side == 'up' else 'T'}_single"] = float(v[0])
        split[mode][f"{'R' if side == 'up' else 'T'}_multi"] = float(v[1])
    info = {"photons": sum(r["photons"] for r in raws), "batches": sum(r["batches"] for r in raws),
            "counters": counters, "diagnostics": diag, "energy": split,
            "trace_s": sum(r["trace_s"] for r in raws), "workers": raws[0]["workers"]}
    info.update(extra or {})
    det = [d for r in raws for d in r["det"]]
    cnt = [c for r in raws for c in r["cnt"]]
    hits = [h for r in raws for h in r["hits"]]
    return measurement_from_sums(instrument, det, cnt, hits, info), info


# ------------------------------------------------------------------ the two surfaces
def gold_setup(theta_deg: float, wavelength_nm: float = 670.0, metal: str = "gold", max_interactions: int = 256,
               sensor_resolution: int = 32, random_azimuth: bool = True, nonpol: bool = True) -> TraceSetup:
    """A Mueller :class:`TraceSetup` for one opaque metal interface (air above)."""
    n = metal_index(metal, float(wavelength_nm))
    return TraceSetup(theta_deg=float(theta_deg), n_channels=1, media_index=np.array([[1.0 + 0j], [n]]),
                      opaque=np.array([True]), pol_columns=4, nonpol=nonpol, random_azimuth=random_azimuth,
                      lower_sensor=False, sensor_resolution=int(sensor_resolution), max_interactions=int(max_interactions))


def mesh_stack(mesh, size: float, periodic: bool):
    return LayerStack.from_meshes([mesh], float(size), periodic=bool(periodic))


def run_sandpaper(spec, instrument: Instrument, photons: int, seed: int, *, meshes: int = 1, metal: str = "gold",
                  workers: int = 1, batches_per_mesh: int = 1, max_interactions: int = 256, progress: bool = False):
    """Ellipsometer run on the procedural sandpaper (a gold coating by default).

    ``meshes`` surface realisations (sandpaper seeds ``spec.seed + i``) share the photons; each
    is traced in ``batches_per_mesh`` batches, and the standard errors come from the scatter
    over all batches, so they include the surface-to-surface variation of a finite patch.
    """
    meshes = max(1, int(meshes))
    share = [photons // meshes + (1 if i < photons % meshes else 0) for i in range(meshes)]
    setup = gold_setup(instrument.theta_deg, instrument.wavelength_nm, metal, max_interactions)
    raws, per_mesh = [], []
    mesh_s = 0.0
    for i in range(meshes):
        spec_i = replace(spec, seed=int(spec.seed) + i)
        t0 = time.perf_counter()
        mesh = sandpaper_mesh(spec_i)
        mesh_s += time.perf_counter() - t0
        stack = mesh_stack(mesh, spec_i.size_um, spec_i.periodic)
        raw = _trace_raw(setup, instrument, share[i], batch_seed(seed, 1000 + i), stack=stack, workers=workers,
                         batches=batches_per_mesh, progress=progress)
        raws.append(raw)
        md = mesh.metadata.get("sandpaper", {})
        per_mesh.append({"seed": spec_i.seed, "faces": int(len(mesh.faces)), "crystals": md.get("crystals"),
                         "grain_median_um": md.get("grain_median_um"), "photons": share[i],
                         "leaked": raw["counters"]["leaked"], "side_mismatch": raw["diagnostics"]["side_mismatch"],
                         "lost_sideways": raw["counters"]["lost_sideways"], "stats": surface_stats(mesh, 300)})
    meas, info = _combine(instrument, raws, {"surface": "sandpaper", "metal": metal, "mesh_s": mesh_s, "seed": int(seed),
                                             "sandpaper": spec.to_dict(), "meshes": per_mesh})
    return meas, info


def run_scene_ellipsometer(scene, instrument: Instrument, photons: int, seed: int, *, workers: int = 1, batches: int = 8,
                           max_interactions: int = 256, progress: bool = False):
    """Ellipsometer run on a scene (its heightfield stack and materials), Mueller accumulation.

    The scene must list the instrument's wavelength; only that channel is traced.
    """
    if instrument.wavelength_nm not in scene.wavelengths_nm:
        raise ValueError(f"scene {scene.name}: wavelengths_nm {list(scene.wavelengths_nm)} lack the instrument's {instrument.wavelength_nm:g} nm")
    scene = scene.with_overrides(wavelengths_nm=(float(instrument.wavelength_nm),))
    opts = RunOptions(theta_deg=instrument.theta_deg, photons=int(photons), seed=int(seed), mueller=True,
                      polarisation="both", workers=workers, max_interactions=max_interactions)
    opts.validate()
    plan = make_plan(scene, opts.polarisation, opts.mueller, False)
    specs = heightfield_specs(scene)
    t0 = time.perf_counter()
    stack = LayerStack(specs, thickness=scene.thickness)
    mesh_s = time.perf_counter() - t0
    setup = replace(trace_setup(scene, plan, opts), sensor_resolution=32)
    meas, info = trace_batches(setup, instrument, photons, seed, stack=stack, specs=specs if workers > 1 else None,
                               workers=workers, batches=batches, progress=progress)
    info.update(seed=int(seed))
    info.update(surface="scene", scene=scene.name, layers=[l.describe() for l in scene.layers], mesh_s=mesh_s,
                mesh={"size": specs[0].size, "resolutions": [s.resolution for s in specs], "seeds": [s.seed for s in specs]},
                plan=plan.to_dict())
    return meas, info


def default_workers() -> int:
    return max(1, min(os.cpu_count() or 1, 2))


def save_measurement(meas: Measurement, path):
    """Detector sums as ``.npz`` (flux, batch_flux, counts, n_hit, instrument JSON)."""
    np.savez_compressed(path, flux=meas.flux, batch_flux=meas.batch_flux, counts=meas.counts, n_hit=meas.n_hit,
                        instrument=json.dumps(meas.instrument.to_dict()))


def load_measurement(path) -> Measurement:
    z = np.load(path, allow_pickle=False)
    d = json.loads(str(z["instrument"]))
    ins = Instrument(theta_deg=d["theta_deg"], exit_deg=tuple(d["exit_deg"]), acceptance_deg=tuple(d["acceptance_deg"]),
                     wavelength_nm=d["wavelength_nm"], inputs=tuple(d["inputs"]), analyser_deg=tuple(d["analyser_deg"]))
    return Measurement(instrument=ins, flux=z["flux"], counts=z["counts"], n_hit=int(z["n_hit"]), batch_flux=z["batch_flux"])
