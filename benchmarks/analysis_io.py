"""What a chunk's batches cost the campaign: the chunk job that keeps them, and the interval jobs
(rules estimate and difference) that read them.

Every interval of the campaign comes from the per-batch images of an entry's chunks, binned to the
analysis cells (:meth:`simcore.analysis.intervals.CellGrid.bin`).  On a synthetic chunk of the
default preset's shape (32 batches of 256 x 256 pixels x 9 wavelengths, float32, the inside of
the disk filled like a lobe), this script times the median of ``--repeats`` runs of:

* **chunk side**: binning the batches to the four default cell geometries (5- and 10-degree polar
  cells, the 32^2 and 64^2 Cartesian grids) in memory and writing ``cells.npz`` and ``halves.npz``
  (what a campaign chunk does, :func:`simcore.analysis.answer.write_batch_cells`), against the
  baseline of writing the pixels as ``batches.npz`` (:func:`simcore.io.write_npz`, zlib level 1);
* **analysis side, per chunk read**: reading ``cells.npz``, against the baseline of reading
  ``batches.npz`` and binning it (every estimate and difference job did so for every chunk);
* the ``batches.npz`` of ``simcore run --batch-images`` written at zlib level 1 against
  ``np.savez_compressed`` (level 6).

Usage: ``python benchmarks/analysis_io.py [--repeats 5] [--chunk RUN/batches.npz]``; ``--chunk``
times the batches of a run made with ``--batch-images`` instead of the synthetic ones (which are
sparser).  It prints one line per step with the baseline beside and their ratio.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from simcore import io
from simcore.analysis.answer import CellSpec, bin_batches, write_batch_cells
from simcore.analysis.merge import batch_halves, write_halves
from simcore.sensor import pixel_directions


def _median_s(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def synthetic_chunk(resolution: int = 256, batches: int = 32, wavelengths: int = 9, seed: int = 1) -> dict:
    """Batch images shaped and filled like a campaign chunk: a Gaussian lobe of exits on the disk,
    zero outside it and in the pixels no photon reached."""
    rng = np.random.default_rng(seed)
    x, y, inside, _ = pixel_directions(resolution)
    lobe = np.exp(-((x - 0.6) ** 2 + y ** 2) / 0.1) * inside
    hits = rng.random((batches, resolution, resolution)) < 0.4 * lobe
    images = (hits[..., None] * rng.gamma(2.0, lobe[None, ..., None], (batches, resolution, resolution, wavelengths)))
    pol = images.astype(np.float32)
    return {"n_hit": np.full(batches, 32768), "pol": pol, "nonpol": (pol * 0.98).astype(np.float32)}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--chunk", help="a campaign chunk's batches.npz (default: a synthetic chunk)")
    args = ap.parse_args(argv)
    if args.chunk:
        with np.load(args.chunk) as archive:
            chunk = {k: archive[k] for k in ("n_hit", "pol", "nonpol")}
    else:
        chunk = synthetic_chunk()
    specs = [CellSpec(), CellSpec(dtheta_deg=10.0, grid=10), CellSpec(kind="cartesian", grid=32),
             CellSpec(kind="cartesian", grid=64)]
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        pixels, cells, halves, level6 = d / "batches.npz", d / "cells.npz", d / "halves.npz", d / "level6.npz"

        def keep_cells():
            write_batch_cells(cells, chunk, specs)
            write_halves(halves, batch_halves(chunk))

        grids = {}  # an interval job builds its grids once for all the chunks it reads

        def read_and_bin():
            with np.load(pixels) as b:
                bin_batches({k: b[k] for k in b}, specs, grids)

        def read_cells():
            with np.load(cells) as b:
                {k: b[k] for k in b}

        w_pix = _median_s(lambda: io.write_npz(pixels, **chunk), args.repeats)
        w_cells = _median_s(keep_cells, args.repeats)
        r_pix = _median_s(read_and_bin, args.repeats)
        r_cells = _median_s(read_cells, args.repeats)
        w6 = _median_s(lambda: np.savez_compressed(level6, **chunk), args.repeats)
        mb = {p.name: p.stat().st_size / 1e6 for p in (pixels, cells, halves, level6)}
    print(f"one chunk: {chunk['pol'].shape} float32 x 2 images; median of {args.repeats} runs")
    print(f"chunk job: bin + write cells.npz ({mb['cells.npz']:.1f} MB) and halves.npz ({mb['halves.npz']:.1f} MB) "
          f"{w_cells:6.2f} s   baseline write batches.npz ({mb['batches.npz']:.1f} MB) {w_pix:6.2f} s   ratio {w_pix / w_cells:.2f}")
    print(f"per chunk read: cells.npz {r_cells:6.2f} s   baseline read + bin batches.npz {r_pix:6.2f} s   "
          f"ratio {r_pix / r_cells:.1f}")
    print(f"batches.npz write: zlib 1 {w_pix:6.2f} s ({mb['batches.npz']:.1f} MB)   baseline zlib 6 {w6:6.2f} s "
          f"({mb['level6.npz']:.1f} MB)   ratio {w6 / w_pix:.2f}")


if __name__ == "__main__":
    main()
