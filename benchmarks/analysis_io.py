"""What reading one chunk's batches costs the analysis jobs (rules estimate and difference).

Every estimate and every difference job reads the ``batches.npz`` of an entry's chunks and bins
each batch image into the analysis cells (:meth:`simcore.analysis.intervals.CellGrid.bin`).  This
script times, on a synthetic chunk of the default preset's shape (32 batches of 256 x 256 pixels
x 9 wavelengths, float32, the inside of the disk filled like a lobe), the median of ``--repeats``
runs of:

* writing the archive (:func:`simcore.io.write_npz`, zlib level 1) against ``np.savez_compressed``
  (level 6), the baseline;
* reading it back with ``np.load``;
* binning both images to the four default cell geometries (5- and 10-degree polar cells, the
  32^2 and 64^2 Cartesian grids) in the images' own precision, summed in float64, against the
  baseline of casting the images to float64 first.

Usage: ``python benchmarks/analysis_io.py [--repeats 5] [--chunk RUN/batches.npz]``; ``--chunk``
times a campaign chunk's own archive instead of the synthetic one (which is sparser).  It prints
one line per step with the baseline beside and their ratio.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from simcore import io
from simcore.analysis.intervals import cartesian_cells, polar_cells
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
    grids = [polar_cells(256, 5.0), polar_cells(256, 10.0), cartesian_cells(256, 32), cartesian_cells(256, 64)]
    with tempfile.TemporaryDirectory() as tmp:
        ours, base = Path(tmp) / "level1.npz", Path(tmp) / "level6.npz"
        w1 = _median_s(lambda: io.write_npz(ours, **chunk), args.repeats)
        w6 = _median_s(lambda: np.savez_compressed(base, **chunk), args.repeats)
        r1 = _median_s(lambda: dict(np.load(ours)), args.repeats)
        r6 = _median_s(lambda: dict(np.load(base)), args.repeats)
        size1, size6 = ours.stat().st_size / 1e6, base.stat().st_size / 1e6
    images = (chunk["pol"], chunk["nonpol"])
    b32 = _median_s(lambda: [g.bin(im) for g in grids for im in images], args.repeats)
    b64 = _median_s(lambda: [g.bin(im.astype(np.float64)) for g in grids for im in images], args.repeats)
    print(f"one chunk: {chunk['pol'].shape} float32 x 2 images; median of {args.repeats} runs")
    print(f"write   {w1:6.2f} s ({size1:.1f} MB, zlib 1)   baseline {w6:6.2f} s ({size6:.1f} MB, zlib 6)   ratio {w6 / w1:.2f}")
    print(f"read    {r1:6.2f} s                   baseline {r6:6.2f} s                   ratio {r6 / r1:.2f}")
    print(f"bin x8  {b32:6.2f} s (float32 gather)  baseline {b64:6.2f} s (float64 copy)   ratio {b64 / b32:.2f}")


if __name__ == "__main__":
    main()
