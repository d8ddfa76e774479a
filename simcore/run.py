"""``simcore run``: the pilot, the engine (:func:`simcore.engine.simulate`) and the run's files
(``sensor.exr``, ``summary.json``, ``batches.npz``).

``RunOptions`` and ``package_versions`` are the engine's (:mod:`simcore.engine`), importable
from here for the workflow scripts that record runs.
"""

from __future__ import annotations

import os
import time
from pathlib import Path


from . import io
from .engine import RunOptions, package_versions, simulate
from .errors import InputError
from .plan import Plan, make_plan
from .scene import Scene
from .sensor import batch_images, exr_channels, write_exr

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


def run_scene(scene: Scene, opts: RunOptions, out_dir=None, plan: Plan | None = None, batch_sink=None) -> dict:
    """Run one simulation (the pilot when ``opts.tolerance`` is set, then :func:`~simcore.engine.simulate`);
    write ``sensor.exr``, ``summary.json`` and, with ``opts.batch_images``, ``batches.npz`` to
    ``out_dir`` (if given); return the summary, with the images of :class:`~simcore.engine.RunResult`
    under ``"_images"`` (not written to ``summary.json``).

    ``batch_sink``: called as ``batch_sink(arrays)`` with the arrays of
    :func:`~simcore.sensor.batch_images` instead of writing them as ``batches.npz`` (the campaign's
    chunks keep only their cell sums, :func:`simcore.analysis.answer.write_batch_cells`); before
    ``summary.json``, which marks a finished run."""
    opts.validate()
    t_total = time.perf_counter()
    out = prepare_output_dir(out_dir) if out_dir is not None else None
    plan = plan or make_plan(scene, opts.polarisation, opts.mueller, opts.lower_sensor)
    if opts.tolerance is not None:
        from .pilot import apply_pilot  # the fast model and the pilot: only when asked for

        plan = apply_pilot(scene, plan, opts)
    result = simulate(scene, plan, opts)
    summary = result.summary
    if out is not None:
        # summary.json marks a finished run: remove an older one first, write it last
        (out / "summary.json").unlink(missing_ok=True)
        write_exr(out / "sensor.exr", exr_channels(result.images, plan.wavelengths_nm))
        if opts.batch_images and batch_sink is not None:
            batch_sink(batch_images(result.sums.batches, scene.sensor.resolution, len(plan.wavelengths_nm)))
        elif opts.batch_images:
            write_batches(out / "batches.npz", result.sums.batches, scene.sensor.resolution, len(plan.wavelengths_nm))
    summary["timing"]["total_s"] = time.perf_counter() - t_total
    if out is not None:
        write_json(out / "summary.json", summary)
    summary["_images"] = result.images
    return summary


def write_batches(path, batches, resolution: int, n_wavelengths: int):
    """``batches.npz``: the arrays of :func:`simcore.sensor.batch_images` (per batch the S0 BRDF
    images of the upper sensor, all orders, normalised like ``sensor.exr``, and N_hit)."""
    io.write_npz(path, **batch_images(batches, resolution, n_wavelengths))


def write_json(path, data):
    """``summary.json`` and other run records (atomic, :mod:`simcore.io`)."""
    io.write_json(path, data)
