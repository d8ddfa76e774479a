"""How much work per error does the defensive mixture of the event choice save? (prints a table; not a test)

    nice -n 5 python studies/event_mixture_gain.py [--entries sim03:50,sim04:50,sim15:10,sim01:50,sim07:60]
        [--betas 0,0.5] [--photons 1048576] [--batches 32] [--out /tmp/mixture]

Errors per CPU-second with and without the mixture.  The tracer reflects with probability ``p = (1 - beta) R + beta / 2`` (:mod:`simcore.tracer`;
``beta = 0`` is ``p = R``).  For each entry and each ``beta`` this traces ``--photons`` photons as a
campaign chunk does (the scene's meshes and sensor, both modes, ``--batches`` batches) and computes
the headline statistic with its interval (:func:`simcore.analysis.answer.entry_answer`: max ADM over
the 5 % lobe of 5-degree polar cells, simultaneous 95 % interval).  It prints per entry and beta:

* ``max ADM [low, high]`` and the interval's larger half-width ``h``;
* ``se2 x cpu``: the median over lobe cells of ``se(ADM)^2 x CPU-s``, the work one cell's error
  costs (lower is better; the interval's half-widths scale with ``se``);
* ``gain``: that median at beta = 0 over its value at this beta (> 1: the mixture saves work),
  and the same for the ``h^2 x CPU-s`` of the interval.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from simcore.analysis.answer import CellSpec, Targets, binned_batches, entry_answer
from simcore.analysis.difference import significant_mask
from simcore.analysis.intervals import dm_estimate
from simcore.engine import RunOptions
from simcore.run import run_scene
from simcore.scene import load_scene

ROOT = Path(__file__).resolve().parents[1]


def run_entry(name: str, theta: float, beta: float, photons: int, batches: int, chunk_photons: int, out: Path):
    scene = load_scene(ROOT / "configs" / "scenes" / f"{name}.yaml")
    opts = RunOptions(theta_deg=theta, photons=photons, seed=1, workers=1, batch_images=True, batches=batches,
                      chunk_photons=chunk_photons, event_mixture=beta)
    cpu0 = time.process_time()
    summary = run_scene(scene, opts, out)
    return summary, time.process_time() - cpu0


def _ratio(a: float, b: float) -> float:
    """``a / b``; NaN when both are 0 (an entry without any difference), inf when only ``b`` is."""
    if b > 0:
        return a / b
    return float("nan") if a == 0 else float("inf")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--entries", default="sim03:50,sim04:50,sim15:10,sim01:50,sim07:60")
    ap.add_argument("--betas", default="0,0.5")
    ap.add_argument("--photons", type=int, default=1 << 20)
    ap.add_argument("--batches", type=int, default=32)
    ap.add_argument("--chunk-photons", type=int, default=1 << 15)
    ap.add_argument("--out", default=None, help="keep the runs here (default: a temporary directory)")
    args = ap.parse_args(argv)
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="mixture-"))
    spec = CellSpec()
    targets = Targets()
    print("entry  beta  max ADM [low, high] (%)  h (%)  CPU-s  se2 x cpu  gain(se2 x cpu)  gain(h2 x cpu)  casts/photon")
    for entry in args.entries.split(","):
        name, theta = entry.split(":")
        base = None
        for beta in (float(b) for b in args.betas.split(",")):
            d = out / f"{name}_{theta}_b{beta:g}"
            summary, cpu_s = run_entry(name, float(theta), beta, args.photons, args.batches, args.chunk_photons, d)
            ans = entry_answer([d], summary, targets, [0.05], [spec], 0.05)
            adm = ans["grids"]["polar"]["lobes"]["0.05"]["adm"]
            grids, binned, n_hit = binned_batches([d], [spec])
            est = dm_estimate(*binned["polar"], n_hit)
            lobe = significant_mask(est.f_pol, 0.05, grids["polar"].valid & np.all(np.isfinite(est.f_pol), axis=-1))
            se = est.se_adm[lobe]
            cell_work = float(np.median(se[np.isfinite(se)] ** 2)) * cpu_s
            h = max(adm["high"] - adm["value"], adm["value"] - adm["low"])
            if base is None:
                base = (cell_work, h * h * cpu_s)
            casts = summary["timing"].get("casts", summary.get("casts")) if isinstance(summary.get("timing"), dict) else None
            print(f"{entry}  {beta:g}  {100 * adm['value']:.2f} [{100 * adm['low']:.2f}, {100 * adm['high']:.2f}]  "
                  f"{100 * h:.2f}  {cpu_s:.0f}  {cell_work:.3g}  {_ratio(base[0], cell_work):.2f}  "
                  f"{_ratio(base[1], h * h * cpu_s):.2f}  "
                  f"{casts / args.photons if casts else float('nan'):.2f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
