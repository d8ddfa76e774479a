"""The simulation engine: a scene, a plan and run options -> a :class:`RunResult`.

:func:`simulate` is the one entry point: it builds the scene's layer stack (the heightfield
meshes, or for ``RunOptions.model = "smith"`` the mesh-free :class:`~simcore.smith.SmithStack`),
traces the photons (:func:`trace_photons`) and returns the summary, the BRDF images and the batch sums; it writes no
file (``simcore run`` is :func:`simcore.run.run_scene`: the pilot, :func:`simulate` and the
output files).  The ellipsometer runner (:mod:`simcore.ellipsometry.runner`) and the SCATMECH
comparison (:mod:`simcore.analysis.scatmech_compare`) use the same building blocks
(:func:`heightfield_specs`, :func:`trace_setup`, :func:`trace_photons`).

Photons are traced in fixed chunks of ``CHUNK_PHOTONS``; chunk ``c`` draws from
``SeedSequence(seed, spawn_key=(c,))`` and is summed into slot ``c mod B``, ``B`` =
``RunOptions.batches`` (default ``SUM_SLOTS``); slots are added in order at the end.  Results
therefore do not depend on the number of workers (up to ``B``), only on the seed, the chunk
size and the photon count; the slots are the run's independent batches.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import platform
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version

import numpy as np

from .errors import InputError
from .plan import Plan
from .scene import Scene
from .sensor import brdf_images
from .surfaces.heightfield import HeightfieldSpec
from . import smith
from . import tracer
from .surfaces.stack import LayerStack
from .tracer import TERMINAL, ChunkSums, SparseRows, TraceSetup

#: the transport models of ``--model``: the brute-force heightfield tracer (:mod:`simcore.tracer`)
#: and the position-free Smith walk (:mod:`simcore.smith`, docs/smith_model.md)
MODELS = ("heightfield", "smith")

CHUNK_PHOTONS = 1 << 16
SUM_SLOTS = 8
MAX_BATCHES = 1024
PARALLEL_MODES = ("threads", "processes")
#: the default of ``RunOptions.parallel``
PARALLEL = "processes"
MAX_PHOTONS = 10**10


@dataclass(frozen=True)
class RunOptions:
    """How one scene is traced (the options of ``simcore run``); checked by :meth:`validate`."""

    #: incidence angle from the mean-surface normal, degrees in [0, 90) (docs/conventions.md)
    theta_deg: float
    #: photons launched, 1..MAX_PHOTONS
    photons: int = 10**6
    #: seed of the run's random streams (chunk ``c`` draws from ``SeedSequence(seed, spawn_key=(c,))``)
    seed: int = 1
    #: accumulate the full Mueller matrix (4 input columns) instead of the Stokes vector of unpolarised light
    mueller: bool = False
    #: also record exits below a transmissive bottom interface; None: the scene's ``sensor.lower``
    lower_sensor: bool | None = None
    #: "polarised", "unpolarised" or "both" (the paired estimator); None: the scene's ``polarisation``
    polarisation: str | None = None
    #: workers, 1..256 (at most ``batches`` are used); None: one per CPU
    workers: int | None = None
    #: how several workers run: "threads" (sharing one Embree scene) or "processes" (forked,
    #: each inheriting the scene); None: :data:`PARALLEL`.  Results do not depend on it.
    parallel: str | None = None
    #: ask the fast model, then where needed the brute-force pilot (:mod:`simcore.pilot`), and skip polarisation when the bound on the
    #: largest difference magnitude is below this, in (0, 1); None: no pilot
    tolerance: float | None = None
    #: photons per seeded chunk (the random streams, hence the results, depend on it)
    chunk_photons: int = CHUNK_PHOTONS
    #: show a progress bar (tqdm) on stderr
    progress: bool = False
    #: bounce cap: a photon is counted ``bounce_capped`` after this many interactions, 1..100000
    max_interactions: int = 256
    #: also write batches.npz: the S0 images of the ``batches`` independent batches
    batch_images: bool = False
    #: independent batches (sum slots, 1..MAX_BATCHES): chunk ``c`` is summed into slot ``c mod batches``
    batches: int = SUM_SLOTS
    #: defensive mixture of the event choice, in [0, 1): reflect with ``(1 - beta) R + beta / 2``
    #: instead of ``R`` (:mod:`simcore.tracer`); 0 keeps ``p = R``
    event_mixture: float = 0.0
    #: the transport model, one of MODELS: "heightfield" (meshes traced with Embree) or "smith"
    #: (position-free walk through Smith microsurfaces, no mesh)
    model: str = "heightfield"

    def validate(self):
        if isinstance(self.theta_deg, bool) or not isinstance(self.theta_deg, (int, float)) or not np.isfinite(self.theta_deg) or not 0.0 <= self.theta_deg < 90.0:
            raise InputError("--theta", f"{self.theta_deg!r} degrees", "[0, 90)")
        if not isinstance(self.photons, (int, np.integer)) or not 1 <= self.photons <= MAX_PHOTONS:
            raise InputError("--photons", f"{self.photons!r}", f"1..{MAX_PHOTONS:g}")
        if not isinstance(self.seed, (int, np.integer)) or not 0 <= self.seed < 2**63:
            raise InputError("--seed", f"{self.seed!r}", "0..2^63-1")
        if self.polarisation not in (None, "polarised", "unpolarised", "both"):
            raise InputError("--polarisation", f"{self.polarisation!r}", "polarised, unpolarised, both")
        if self.workers is not None and not 1 <= self.workers <= 256:
            raise InputError("--workers", f"{self.workers!r}", "1..256")
        if self.parallel not in (None, *PARALLEL_MODES):
            raise InputError("--parallel", f"{self.parallel!r}", ", ".join(PARALLEL_MODES))
        if self.tolerance is not None and not (np.isfinite(self.tolerance) and 0.0 < self.tolerance < 1.0):
            raise InputError("--tolerance", f"{self.tolerance!r}", "(0, 1)")
        if not isinstance(self.chunk_photons, (int, np.integer)) or not 1 <= self.chunk_photons <= MAX_PHOTONS:
            raise InputError("--chunk-photons", f"{self.chunk_photons!r}", f"1..{MAX_PHOTONS:g}")
        if isinstance(self.batches, bool) or not isinstance(self.batches, (int, np.integer)) or not 1 <= self.batches <= MAX_BATCHES:
            raise InputError("--batches", f"{self.batches!r}", f"1..{MAX_BATCHES}")
        if isinstance(self.event_mixture, bool) or not isinstance(self.event_mixture, (int, float)) \
                or not 0.0 <= self.event_mixture < 1.0:
            raise InputError("--event-mixture", f"{self.event_mixture!r}", "[0, 1)")
        if not 1 <= self.max_interactions <= 100000:
            raise InputError("max_interactions", f"{self.max_interactions!r}", "1..100000")
        if self.model not in MODELS:
            raise InputError("--model", f"{self.model!r}", ", ".join(MODELS))


@dataclass(frozen=True)
class RunResult:
    """What :func:`simulate` returns."""

    #: the run record written as ``summary.json`` (JSON types only; ``timing.total_s`` covers
    #: :func:`simulate` alone until :func:`~simcore.run.run_scene` sets its own total)
    summary: dict
    #: the BRDF images of :func:`~simcore.sensor.brdf_images`: ``{side: {"pol"|"nonpol": array | None}}``
    #: in sr^-1 (the content of ``sensor.exr``)
    images: dict
    #: the summed tracer results; ``sums.batches`` holds :func:`batch_s0` of every non-empty sum
    #: slot when ``RunOptions.batch_images`` is set (the content of ``batches.npz``), else ``[]``
    sums: ChunkSums


def heightfield_specs(scene: Scene) -> list[HeightfieldSpec]:
    """One heightfield per layer: the scene's patch size and mesh resolutions, mesh seed
    ``scene.mesh.seed * 1000 + layer index``."""
    size = scene.patch_size()
    specs = []
    for i, (layer, res) in enumerate(zip(scene.layers, scene.mesh_resolutions())):
        specs.append(
            HeightfieldSpec(
                alpha_x=layer.alpha_x, alpha_y=layer.alpha_y, size=size, resolution=int(res),
                waves=scene.mesh.waves, seed=scene.mesh.seed * 1000 + i,
            )
        )
    return specs


def trace_setup(scene: Scene, plan: Plan, opts: RunOptions) -> TraceSetup:
    """The tracer's setup of a run: the traced channels (one when nothing depends on the
    wavelength), each medium's complex index (air above the first interface), the plan's outputs."""
    wl = plan.wavelengths_nm if plan.traced_channels > 1 else plan.wavelengths_nm[:1]
    media = [np.ones(len(wl), complex)] + [layer.material.index(wl) for layer in scene.layers]
    return TraceSetup(
        theta_deg=float(opts.theta_deg),
        n_channels=len(wl),
        media_index=np.array(media),
        opaque=np.array([not l.material.transmissive for l in scene.layers]),
        pol_columns=plan.pol_columns,
        nonpol=plan.nonpol,
        random_azimuth=plan.random_azimuth,
        lower_sensor=plan.lower_sensor,
        sensor_resolution=scene.sensor.resolution,
        max_interactions=opts.max_interactions,
        event_mixture=float(opts.event_mixture),
    )


def chunk_sizes(photons: int, chunk: int) -> list[int]:
    n_full, rest = divmod(int(photons), int(chunk))
    return [chunk] * n_full + ([rest] if rest else [])


# ------------------------------------------------------------------ worker processes
_WORKER = {}


def model_functions(stack):
    """``(warm_up, trace_chunk)`` of the model that traces ``stack``: a
    :class:`~simcore.smith.SmithStack` is walked by :mod:`simcore.smith`, a
    :class:`~simcore.surfaces.stack.LayerStack` traced by :mod:`simcore.tracer`."""
    if isinstance(stack, smith.SmithStack):
        return smith.warm_up, smith.trace_chunk
    return tracer.warm_up, tracer.trace_chunk


def _worker_init(stack, setup, progress_counter):
    _WORKER["stack"] = stack  # inherited (fork) with its Embree scene; rebuilt lazily after a pickle
    _WORKER["setup"] = setup
    _WORKER["counter"] = progress_counter


def _trace_slot(args, total: ChunkSums | None = None):
    """Trace one sum slot's chunks into ``total`` (by default the process's own accumulator,
    zeroed first: it is returned pickled, and its arrays stay allocated for the next slot)."""
    stack, setup, counter = _WORKER["stack"], _WORKER["setup"], _WORKER.get("counter")
    if total is None:
        total = _WORKER.setdefault("sums", ChunkSums())
        total.reset()
    return _trace_chunks(stack, setup, args, total, counter)


def chunk_rng(seed: int, chunk: int) -> np.random.Generator:
    """The random stream of chunk ``chunk`` of a run seeded ``seed`` (module docstring)."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(chunk,))))


def _trace_chunks(stack, setup, args, total: ChunkSums, counter=None):
    """Trace the chunks of ``args = (slot, chunks, seed)`` into ``total``; returns ``(slot, total)``."""
    slot, chunks, seed = args
    for c, n in chunks:
        rng = chunk_rng(seed, c)
        model_functions(stack)[1](setup, stack, n, rng, into=total)
        if counter is not None:
            with counter.get_lock():
                counter.value += n
    return slot, total


def trace_photons(specs, setup: TraceSetup, photons: int, seed: int, workers: int, chunk: int, progress: bool, stack=None,
                  keep_batches: bool = False, parallel: str | None = None, batches: int = SUM_SLOTS):
    """Trace ``photons`` photons and return their :class:`ChunkSums`.

    Several ``workers`` are threads sharing the stack's one Embree scene (the compiled loop
    runs without the GIL) or forked processes (``parallel``, default :data:`PARALLEL`); either
    way the slots are summed in slot order, so the sums do not depend on it.

    Chunk ``c`` is summed into slot ``c mod batches``.  With ``keep_batches`` the returned sums
    carry ``batches``: :func:`batch_s0` of every non-empty slot, in slot order.

    The stack (built from the heightfield ``specs`` unless given; a
    :class:`~simcore.smith.SmithStack` is walked by the Smith model) gets its Embree scene and
    the compiled kernels are loaded once here (:func:`~simcore.tracer.warm_up`, timed as
    ``setup_s``); forked workers inherit both (copy-on-write) instead of rebuilding them.
    """
    sizes = chunk_sizes(photons, chunk)
    slots = {s: [] for s in range(batches)}
    for c, n in enumerate(sizes):
        slots[c % batches].append((c, n))
    tasks = [(s, ch, seed) for s, ch in slots.items() if ch]
    workers = max(1, min(workers, len(tasks)))
    stack = stack if stack is not None else LayerStack(specs)
    t_setup = time.perf_counter()
    model_functions(stack)[0](setup, stack)
    setup_s = time.perf_counter() - t_setup
    bar = _progress_bar(photons, progress)
    results = {}
    batches = {}
    sums = ChunkSums()
    if workers == 1:
        # one accumulator serves every slot in turn; slots are added in order, as below
        _WORKER.update(stack=stack, setup=setup, counter=None)
        slot_sums = ChunkSums()
        for task in tasks:
            slot_sums.reset()
            _trace_slot(task, slot_sums)
            sums.add(slot_sums)
            if keep_batches:
                batches[task[0]] = batch_s0(slot_sums)
            if bar is not None:
                bar.update(sum(n for _, n in task[1]))
    elif (parallel or PARALLEL) == "threads":
        with ThreadPoolExecutor(workers) as pool:  # map yields in slot order: each slot is added, then dropped
            for slot, total in pool.map(lambda task: _trace_chunks(stack, setup, task, ChunkSums()), tasks):
                sums.add(total)
                if keep_batches:
                    batches[slot] = batch_s0(total)
                if bar is not None:
                    bar.update(sum(n for _, n in slots[slot]))
    else:
        ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else mp.get_context()
        counter = ctx.Value("q", 0)
        with ctx.Pool(workers, initializer=_worker_init, initargs=(stack, setup, counter)) as pool:
            # chunksize 1: each slot's sums are pickled back before the worker reuses its accumulator
            pending = pool.map_async(_trace_slot, tasks, chunksize=1)
            done = 0
            while not pending.ready():
                pending.wait(0.2)
                if bar is not None:
                    now = counter.value
                    bar.update(now - done)
                    done = now
            for slot, total in pending.get():
                results[slot] = total
            if bar is not None:
                bar.update(photons - done)
    if bar is not None:
        bar.close()
    _WORKER.clear()  # do not keep the stack (and its Embree scene) alive after the run
    for s in sorted(results):
        sums.add(results[s])
        if keep_batches:
            batches[s] = batch_s0(results[s])
    sums.setup_s = setup_s
    sums.batches = [batches[s] for s in sorted(batches)]
    return sums


def batch_s0(slot_sums: ChunkSums):
    """One slot's upper-sensor S0 sums, both bounce orders: ``(n_hit, pol (R, R, K) | None,
    nonpol (R, R, K) | None)`` (un-normalised weight sums; K = traced channels).

    A slot (the chunks ``c`` with ``c mod batches == slot``) draws its own random streams, so the
    slots of a run are independent batches: the input of the per-cell standard errors of
    :mod:`simcore.analysis.intervals` (docs/statistics.md)."""

    def dense(val):
        return val.to_dense() if isinstance(val, SparseRows) else val

    pol = slot_sums.pol.get("up")
    nonpol = slot_sums.nonpol.get("up")
    pol_s0 = None if pol is None else dense(pol)[..., 0, 0].sum(axis=0)
    nonpol_s0 = None if nonpol is None else dense(nonpol).sum(axis=0)
    return int(slot_sums.counters["hit"]), pol_s0, nonpol_s0


def _progress_bar(total, enabled):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="photon", unit_scale=True, desc="tracing", file=sys.stderr)


def energy_split(sums: ChunkSums, n_hit: int, k_out: int) -> dict:
    """``{"pol"|"nonpol": {R_single, R_multi, T_single, T_multi: [per wavelength]}}``."""
    out = {}
    for mode in ("pol", "nonpol"):
        if ("up", mode) not in sums.energy:
            continue
        up, down = sums.energy[("up", mode)], sums.energy[("down", mode)]
        vals = {"R_single": up[0], "R_multi": up[1], "T_single": down[0], "T_multi": down[1]}
        out[mode] = {key: np.broadcast_to(v / max(n_hit, 1), (k_out,)).tolist() for key, v in vals.items()}
    return out


def check_counters(counters: dict):
    """Every launched photon ends in exactly one terminal counter."""
    ended = sum(counters[k] for k in TERMINAL)
    if ended != counters["launched"]:
        raise RuntimeError(f"photon accounting broken: {ended} ended of {counters['launched']} launched ({counters})")


#: the packages whose versions a run records: each can change its numbers (numba and llvmlite
#: compile the tracer's kernel; embreex ships the Embree library)
RECORDED_PACKAGES = ("numpy", "numba", "llvmlite", "embreex", "trimesh", "openexr", "refractiveindex")


def package_versions(names=RECORDED_PACKAGES) -> dict:
    out = {"python": platform.python_version()}
    for name in names:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out


def simulate(scene: Scene, plan: Plan, options: RunOptions) -> RunResult:
    """Trace ``scene`` as ``plan`` says (after any pilot) with ``options``; write nothing.

    ``options.model`` selects the transport: the heightfield tracer builds the layers' meshes;
    the Smith walk builds none (``summary["mesh"]`` is then None, and the casts it reports are
    facet events)."""
    options.validate()
    t_total = time.perf_counter()
    if options.model == "smith":
        specs, stack = None, smith.SmithStack.from_scene(scene)
    else:
        specs = heightfield_specs(scene)
        stack = LayerStack(specs, thickness=scene.thickness)
    setup = trace_setup(scene, plan, options)
    workers = options.workers or os.cpu_count() or 1
    t_trace = time.perf_counter()
    sums = trace_photons(specs, setup, options.photons, options.seed, workers, options.chunk_photons, options.progress,
                         stack, keep_batches=options.batch_images, parallel=options.parallel, batches=options.batches)
    trace_s = time.perf_counter() - t_trace
    check_counters(sums.counters)
    n_hit = sums.counters["hit"]
    images = brdf_images(sums, n_hit, scene.sensor.resolution, plan.wavelengths_nm, plan.traced_channels)
    summary = {
        "scene": scene.name,
        "layers": [l.describe() for l in scene.layers],
        "datasets": [l.material.dataset() for l in scene.layers if l.material.dataset()],
        "theta_deg": float(options.theta_deg),
        "photons": int(options.photons),
        "seed": int(options.seed),
        "model": options.model,
        "wavelengths_nm": list(plan.wavelengths_nm),
        "plan": plan.to_dict(),
        "counters": dict(sums.counters),
        "energy": energy_split(sums, n_hit, len(plan.wavelengths_nm)),
        "mesh": None if specs is None else {
            "size": specs[0].size,
            "resolutions": [s.resolution for s in specs],
            "waves": specs[0].waves,
            "seeds": [s.seed for s in specs],
            "z_offsets": [itf.z_offset for itf in stack.interfaces],
            "thickness": scene.thickness,
        },
        "sensor": {"resolution": scene.sensor.resolution, "frame": "xy", "lower": plan.lower_sensor},
        "diagnostics": {"side_mismatch": sums.side_mismatch, "edge_wraps": sums.wraps, "periodic_patch": None if specs is None else stack.periodic, "max_interactions_seen": sums.max_interactions_seen,
                        "max_interactions": options.max_interactions},
        "estimator": {"event_mixture": float(options.event_mixture), "batches": int(options.batches),
                      "chunk_photons": int(options.chunk_photons)},
        "timing": {
            "total_s": None,
            "mesh_s": 0.0 if specs is None else stack.mesh_s,
            "trace_s": trace_s,
            "setup_s": sums.setup_s,
            "photon_trace_s": sums.trace_s,
            "cast_s": sums.cast_s,
            "phase_s": dict(sums.phase_s),  # photon_trace_s by phase (simcore.tracer.ChunkSums.phase_s)
            "casts": sums.casts,
            "workers": workers,
            "parallel": options.parallel or PARALLEL,
        },
        "versions": package_versions(),
    }
    summary["timing"]["total_s"] = time.perf_counter() - t_total
    return RunResult(summary=summary, images=images, sums=sums)
