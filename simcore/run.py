"""``simcore run``: the pilot, the engine (:func:`simcore.engine.simulate`) and the run's files
(``sensor.exr``, ``summary.json``, ``batches.npz``).

``RunOptions`` and ``package_versions`` are the engine's (:mod:`simcore.engine`), importable
from here for the workflow scripts that record runs.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from . import io
from .engine import RunOptions, package_versions, simulate
from .errors import InputError
from .pilot import apply_pilot
from .plan import Plan, make_plan
from .scene import Scene
from .sensor import exr_channels, write_exr

__all__ = ["RunOptions", "package_versions", "prepare_output_dir", "run_scene", "write_batches", "write_json"]


def prepare_output_dir(out_dir) -> Path:
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".write-test-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise InputError("--out", f"cannot write to {out}: {exc.strerror or exc}", "a writable directory") from None
    return out


def run_scene(scene: Scene, opts: RunOptions, out_dir=None, plan: Plan | None = None) -> dict:
    """Run one simulation (the pilot when ``opts.tolerance`` is set, then :func:`~simcore.engine.simulate`);
    write ``sensor.exr``, ``summary.json`` and, with ``opts.batch_images``, ``batches.npz`` to
    ``out_dir`` (if given); return the summary, with the images of :class:`~simcore.engine.RunResult`
    under ``"_images"`` (not written to ``summary.json``)."""
    opts.validate()
    t_total = time.perf_counter()
    out = prepare_output_dir(out_dir) if out_dir is not None else None
    plan = plan or make_plan(scene, opts.polarisation, opts.mueller, opts.lower_sensor)
    if opts.tolerance is not None:
        plan = apply_pilot(scene, plan, opts)
    result = simulate(scene, plan, opts)
    summary = result.summary
    if out is not None:
        # summary.json marks a finished run: remove an older one first, write it last
        (out / "summary.json").unlink(missing_ok=True)
        write_exr(out / "sensor.exr", exr_channels(result.images, plan.wavelengths_nm))
        if opts.batch_images:
            write_batches(out / "batches.npz", result.sums.batches, scene.sensor.resolution, len(plan.wavelengths_nm))
    summary["timing"]["total_s"] = time.perf_counter() - t_total
    if out is not None:
        write_json(out / "summary.json", summary)
    summary["_images"] = result.images
    return summary


def write_batches(path, batches, resolution: int, n_wavelengths: int):
    """``batches.npz``: per batch the S0 BRDF images (upper sensor, all orders) and N_hit.

    Arrays ``pol``, ``nonpol``: ``(B, R, R, K)`` float32, each batch normalised like
    ``sensor.exr`` (weight sum / (N_hit,b * pixel area)), a collapsed traced channel broadcast
    to the K wavelengths; ``n_hit``: ``(B,)``.  The N_hit-weighted mean of the batches is the
    run's own image (to float32 rounding).
    """
    n_hit = np.array([b[0] for b in batches], np.int64)
    arrays = {"n_hit": n_hit}
    area = (2.0 / resolution) ** 2
    for i, mode in ((1, "pol"), (2, "nonpol")):
        if batches and batches[0][i] is not None:
            imgs = np.stack([b[i] / (max(n, 1) * area) for n, b in zip(n_hit, batches)])
            arrays[mode] = np.broadcast_to(imgs, imgs.shape[:3] + (n_wavelengths,)).astype(np.float32)
    io.write_npz(path, **arrays)


def write_json(path, data):
    """``summary.json`` and other run records (atomic, :mod:`simcore.io`)."""
    io.write_json(path, data)
