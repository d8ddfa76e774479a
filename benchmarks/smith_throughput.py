"""Photons/s of the Smith walk (``--model smith``) beside the heightfield tracer (prints; not a test).

For each case (default: sim07 and sim16 at 60 deg, paired runs, the scene's wavelengths) both
models trace the same photons with one worker; runs alternate heightfield, smith, heightfield,
... so a shared machine's drifts largely cancel.  Printed per model: photons/s of photon tracing
(``timing.photon_trace_s``: kernel loading and, for the heightfield, the mesh and Embree build
excluded) and of the whole run (``timing.total_s``: everything, mesh build included), medians over
``--repeat`` runs, the ratios smith / heightfield (> 1: the Smith walk is faster per photon), and
per photon the heightfield's ray casts (``timing.casts``: one per facet event plus the exit cast)
and the Smith walk's facet events.

    python benchmarks/smith_throughput.py [--cases sim07:60,sim16:60] [--photons 200000] [--repeat 3]
        [--resolution N]

``--resolution`` overrides every layer's mesh resolution (default: the scene's own, as a run gets it).
"""

from __future__ import annotations

import argparse
import os
import statistics
from dataclasses import replace

from simcore.run import RunOptions, run_scene
from simcore.scene import load_scene

HERE = os.path.dirname(os.path.abspath(__file__))
SCENES = os.path.join(HERE, "..", "configs", "scenes")
MODELS = ("heightfield", "smith")


def bench_case(name: str, theta_deg: float, photons: int, repeat: int, resolution: int | None) -> dict:
    scene = load_scene(os.path.join(SCENES, f"{name}.yaml"))
    if resolution is not None:
        scene = replace(scene, mesh=replace(scene.mesh, resolution=(resolution,) * len(scene.layers)))
    rates = {m: {"trace": [], "total": []} for m in MODELS}
    events = {}
    for _ in range(repeat):
        for model in MODELS:
            s = run_scene(scene, RunOptions(theta_deg=theta_deg, photons=photons, workers=1, model=model))
            rates[model]["trace"].append(photons / s["timing"]["photon_trace_s"])
            rates[model]["total"].append(photons / s["timing"]["total_s"])
            events[model] = s["timing"]["casts"] / photons
            mesh = s["mesh"]
            if mesh is not None:
                events["resolutions"] = mesh["resolutions"]
    return {m: {k: statistics.median(v) for k, v in r.items()} for m, r in rates.items()} | {"events": events}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default="sim07:60,sim16:60", help="scene:theta_deg, comma separated")
    ap.add_argument("--photons", type=int, default=200000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--resolution", type=int, default=None, help="mesh resolution of every layer (default: the scene's)")
    args = ap.parse_args()
    print(f"{args.photons} photons per run, one worker, median of {args.repeat} runs")
    print(f"{'case':12s} {'model':12s} {'photons/s (trace)':>18s} {'photons/s (run)':>16s} {'casts|events/photon':>20s}")
    for case in args.cases.split(","):
        name, theta = case.split(":")
        r = bench_case(name, float(theta), args.photons, args.repeat, args.resolution)
        for model in MODELS:
            print(f"{case:12s} {model:12s} {r[model]['trace']:18.0f} {r[model]['total']:16.0f} {r['events'][model]:20.2f}")
        print(f"{case:12s} {'ratio':12s} {r['smith']['trace'] / r['heightfield']['trace']:18.2f} "
              f"{r['smith']['total'] / r['heightfield']['total']:16.2f}   (smith / heightfield; mesh "
              f"{'x'.join(str(v) for v in r['events'].get('resolutions', []))})")


if __name__ == "__main__":
    main()
