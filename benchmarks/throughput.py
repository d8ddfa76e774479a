"""Throughput of the photon tracer against the ray-casting limit (prints; not a test).

For each case (sim 7 at 60 deg: gold under a 1.5 coat, 9 wavelengths, paired; sim 16 at 60 deg:
three dielectric layers) at a given mesh resolution it reports, measured in one run:
photons/s, casts/s, the raw embreex cast rate on the same meshes with the same rays (every ray
of a paired run recorded and re-cast alone, in the same batches), the fraction of trace time inside Embree, mesh build
time, and the ratios of the issue's targets.  Times are medians over --repeat runs.

    python benchmarks/throughput.py [--resolution 768] [--photons 200000] [--repeat 3]
        [--mitsuba [--mitsuba-resolution 512] [--mitsuba-photons 10000000]]

Trace times are photon-tracing times of one worker (``timing.photon_trace_s``: the Embree build
and kernel loading, once per run, are printed separately); the worker scaling compares whole
runs (``--scaling-photons``).

``--mitsuba`` adds the comparison with a Mitsuba 3 tracer of the same job (sim01 at 65 deg, same
meshes, its own resolution and photon count; see benchmarks/mitsuba_tracer.py); it prints
"skipped: ..." when Mitsuba cannot run.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import time
from dataclasses import replace

import numpy as np

from simcore.run import RunOptions, run_scene
from simcore.scene import load_scene
from simcore.surfaces.heightfield import HeightfieldSpec, beckmann_heightfield, beckmann_heightfield_direct, grid_coordinates
from simcore.surfaces.stack import LayerStack

HERE = os.path.dirname(os.path.abspath(__file__))
#: the targets: photons/s against the baseline, share of trace time in ray casts, 2 / 1 workers
BASELINE_TARGET_SPEEDUP = 2.0
TARGET_CAST_FRACTION = 0.80
TARGET_TWO_WORKERS = 1.85
#: Snakemake's own CPU time, as a fraction of the campaign's
TARGET_SNAKEMAKE_OVERHEAD = 0.03
SCENES = os.path.join(HERE, "..", "configs", "scenes")


def median_time(fn, repeat):
    times, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


class _RecordingScene:
    """Stands in for the stack's Embree scene: forwards every cast and keeps its rays."""

    def __init__(self, scene):
        self.scene, self.rays = scene, []

    def run(self, origins, directions, output=1):
        self.rays.append((origins.copy(), directions.copy()))
        return self.scene.run(origins, directions, output=output)


def replayed_cast_rate(scene, theta, photons, stack: LayerStack, repeat) -> float:
    """Casts/s of bare embreex re-casting exactly the rays of a paired tracer run (same batches)."""
    from simcore.plan import make_plan
    from simcore.engine import trace_photons, trace_setup

    from simcore import tracer

    setup = trace_setup(scene, make_plan(scene), RunOptions(theta_deg=theta, photons=photons))
    scenes, ids = stack.medium_scenes
    recorder = _RecordingScene(scenes[0])
    stack._scenes = ([recorder] * len(scenes), ids)
    backend, tracer.CAST_BACKEND = tracer.CAST_BACKEND, "embreex"  # the path that casts through the stack's scene
    try:
        trace_photons(None, setup, photons, 1, 1, 1 << 16, False, stack)
    finally:
        stack._scenes = (scenes, ids)
        tracer.CAST_BACKEND = backend
    n = sum(len(o) for o, _ in recorder.rays)
    from simcore import embree_c

    c_scene = embree_c.stack_scene(stack)
    rayhit, valid = embree_c.packet_buffer()
    batches = []
    for o, d in recorder.rays:
        o64, d64, m = o.astype(np.float64), d.astype(np.float64), len(o)
        morton = np.empty(m, np.int64)
        embree_c.coherent_order(o64, d64, 0.5 * stack.size, morton, np.empty(m, np.int64))
        batches.append((o64, d64, np.arange(m), morton, (np.empty(m, np.int64), np.empty(m, np.int64), np.empty((m, 2)), np.empty(m))))

    def embreex_run():
        for o, d in recorder.rays:
            scenes[0].run(o, d, output=1)

    def c_api(packets, coherent):
        def replay():
            for o, d, launch, morton, out in batches:
                order = morton if coherent else launch
                if packets:
                    embree_c.intersect_packets(c_scene.intersect16, c_scene.handle, o, d, order, *out, rayhit, valid)
                else:
                    embree_c.intersect_rays(c_scene.intersect1, c_scene.handle, o, d, order, *out, rayhit)
        return replay

    o, d, launch, morton, out = batches[0]
    embree_c.intersect_rays(c_scene.intersect1, c_scene.handle, o, d, launch[:1], *out, rayhit)  # load the kernels
    embree_c.intersect_packets(c_scene.intersect16, c_scene.handle, o, d, launch[:1], *out, rayhit, valid)
    rates = {"embreex run": embreex_run}
    for packets in (False, True):
        for coherent in (False, True):
            rates[f"C API {'rtcIntersect16' if packets else 'rtcIntersect1 '}, {'Morton' if coherent else 'launch'} order"] = c_api(packets, coherent)
    return {label: n / median_time(fn, repeat)[0] for label, fn in rates.items()}


def bench_scene(name, theta, resolution, photons, repeat, scaling_photons):
    # the engine's names are imported here, not at module level: --measure imports this file
    # against older revisions too (measure uses only RunOptions and run_scene)
    from simcore.engine import heightfield_specs

    scene = load_scene(os.path.join(SCENES, f"{name}.yaml"))
    scene = replace(scene, mesh=replace(scene.mesh, resolution=(resolution,) * len(scene.layers)))
    stack = LayerStack(heightfield_specs(scene), thickness=scene.thickness)
    raw = replayed_cast_rate(scene, theta, photons, stack, repeat)
    wl = scene.wavelengths_nm
    # a 1-wavelength non-polarised run at the first listed wavelength and at the one whose
    # paths are longest (highest bottom reflectance): the paired run keeps a path alive while
    # any of its channels carries weight, so the latter traces the same paths
    n_bottom = scene.layers[-1].material.index(np.asarray(wl, float))
    n_above = scene.layers[-2].material.index(np.asarray(wl, float)) if len(scene.layers) > 1 else 1.0
    longest = wl[int(np.argmax(np.abs((n_bottom - n_above) / (n_bottom + n_above)) ** 2))]
    rows = {}
    variants = {
        "paired_stokes": (scene, dict()),
        "mueller": (scene, dict(mueller=True)),
        "nonpol_1wl_first": (replace(scene, wavelengths_nm=(wl[0],)), dict(polarisation="unpolarised")),
        "nonpol_1wl_longest": (replace(scene, wavelengths_nm=(longest,)), dict(polarisation="unpolarised")),
    }
    for label, (sc, kw) in variants.items():
        opts = RunOptions(theta_deg=theta, photons=photons, seed=1, workers=1, **kw)
        t, s = median_time(lambda: run_scene(sc, opts), repeat)
        tm = s["timing"]
        rows[label] = dict(wall=t, trace=tm["photon_trace_s"], setup=tm["setup_s"], cast=tm["cast_s"], casts=tm["casts"],
                           mesh=tm["mesh_s"])
    scaling = {}
    for workers in (1, 2):
        opts = RunOptions(theta_deg=theta, photons=scaling_photons, seed=1, workers=workers)
        scaling[workers] = median_time(lambda: run_scene(scene, opts), repeat)
    same = all(np.array_equal(scaling[1][1]["_images"]["up"][m], scaling[2][1]["_images"]["up"][m]) for m in scaling[1][1]["_images"]["up"])
    p = rows["paired_stokes"]
    first, long_ = rows["nonpol_1wl_first"], rows["nonpol_1wl_longest"]
    print(f"\n== {name} theta={theta} mesh {resolution}^2 x {len(scene.layers)} layers, {len(wl)} wavelengths, {photons} photons (median of {repeat})")
    print(f"  photons/s (1 worker, paired)      {photons / p['trace']:12.0f}")
    print(f"  casts/s in the tracer             {p['casts'] / p['cast']:12.0f}   ({p['casts'] / photons:.2f} casts/photon)")
    print("  raw casts/s of the paired run's own rays re-cast in the same batches:")
    for label, rate in raw.items():
        print(f"    {label:38s} {rate:12.0f}")
    print(f"  fraction of trace time in Embree  {p['cast'] / p['trace']:12.2f}   target >= {TARGET_CAST_FRACTION:g}")
    print(f"  paired {len(wl)}-wl / nonpol 1-wl time    {p['trace'] / long_['trace']:12.2f}   target <= 1.5   "
          f"(1 wl = {longest:g} nm, {long_['casts'] / photons:.2f} casts/photon)")
    print(f"    same, 1 wl = {wl[0]:g} nm            {p['trace'] / first['trace']:12.2f}   "
          f"({first['casts'] / photons:.2f} casts/photon); per cast: {(p['trace'] / p['casts']) / (first['trace'] / first['casts']):.2f}")
    print(f"  mueller / stokes time             {rows['mueller']['trace'] / p['trace']:12.2f}   target <= 1.3")
    phase = {w: scaling[w][1]["timing"]["trace_s"] - scaling[w][1]["timing"]["setup_s"] for w in (1, 2)}
    print(f"  1 worker / 2 workers wall         {scaling[1][0] / scaling[2][0]:12.2f}   target >= {TARGET_TWO_WORKERS:g} (on 2 cores; "
          f"{scaling_photons} photons, whole run; identical images: {same})")
    print(f"    tracing phase only              {phase[1] / phase[2]:12.2f}   (without the serial mesh, Embree build, outputs)")
    print(f"  mesh build (heightfield + trimesh) {p['mesh']:11.2f} s;  Embree build + kernel loading {p['setup']:.2f} s (once per run)")


# ------------------------------------------------------------------ --baseline REV


def measure(job: dict) -> dict:
    """One run of ``job`` with whatever ``simcore`` is importable (the ``--measure`` mode: a
    baseline's package is put first on PYTHONPATH).  Only APIs present in both revisions."""
    import hashlib

    import simcore

    scene = load_scene(os.path.join(SCENES, f"{job['scene']}.yaml"))
    scene = replace(scene, mesh=replace(scene.mesh, resolution=(job["resolution"],) * len(scene.layers)))
    extra = {"parallel": job["parallel"]} if "parallel" in job else {}  # a field the baseline may lack
    opts = RunOptions(theta_deg=job["theta_deg"], photons=job["photons"], seed=1, workers=job["workers"], **extra)
    t = time.perf_counter()
    s = run_scene(scene, opts)
    wall = time.perf_counter() - t
    digest = hashlib.sha256()
    for side in sorted(s["_images"]):
        for mode in sorted(s["_images"][side]):
            digest.update(np.ascontiguousarray(s["_images"][side][mode]).tobytes())
    tm = s["timing"]
    return dict(package=os.path.dirname(simcore.__file__), wall_s=wall, photon_trace_s=tm["photon_trace_s"],
                cast_s=tm["cast_s"], casts=tm["casts"], setup_s=tm["setup_s"], trace_s=tm["trace_s"],
                phase_s=tm.get("phase_s", {}), images_sha256=digest.hexdigest(),
                counters=s["counters"])


def _run_measure(tree: str, job: dict) -> dict:
    """:func:`measure` in a subprocess importing ``simcore`` from ``tree``."""
    import json
    import subprocess
    import sys

    env = dict(os.environ, PYTHONPATH=tree)
    done = subprocess.run([sys.executable, os.path.abspath(__file__), "--measure", json.dumps(job)], env=env,
                          capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"measurement in {tree} failed:\n{done.stderr}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def compare_with_baseline(rev: str, cases, resolution: int, photons: int, scaling_photons: int, repeat: int,
                          mitsuba: dict | None = None):
    """The issue's figures on this tree and on ``rev`` (checked out beside it in a temporary
    git worktree), runs interleaved (baseline, current, baseline, ...); ratios are medians of
    the per-repeat ratios, so slow drifts of a shared machine cancel.  Jobs with a
    ``parallel`` key (threads) run on the current tree only.  ``mitsuba``: the Mitsuba tracer's
    photons/s on sim01 (:func:`mitsuba_tracer.mitsuba_comparison`'s ``mitsuba_photons_per_s``,
    ``resolution``, ``photons``, ``theta_deg``, ``workers``): both trees then trace that job too."""
    import subprocess
    import tempfile

    here = os.path.abspath(os.path.join(HERE, ".."))
    head = subprocess.run(["git", "-C", here, "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    with tempfile.TemporaryDirectory(prefix="simcore-baseline-") as tmp:
        tree = os.path.join(tmp, "tree")
        subprocess.run(["git", "-C", here, "worktree", "add", "--detach", "--quiet", tree, rev], check=True)
        try:
            jobs = {}
            for name, theta in cases:
                jobs[(name, 1)] = dict(scene=name, theta_deg=theta, resolution=resolution, photons=photons, workers=1)
                if scaling_photons:
                    for w in (1, 2):
                        jobs[(name, "whole", w)] = dict(scene=name, theta_deg=theta, resolution=resolution,
                                                        photons=scaling_photons, workers=w)
                    jobs[(name, "whole", "threads")] = dict(jobs[(name, "whole", 2)], parallel="threads")
            if mitsuba:
                jobs[("sim01", "mitsuba")] = dict(scene="sim01", theta_deg=mitsuba["theta_deg"], resolution=mitsuba["resolution"],
                                                  photons=mitsuba["photons"], workers=mitsuba["workers"])
            # a first, untimed pass compiles (and caches) both trees' kernels
            for t in (tree, here):
                _run_measure(t, dict(next(iter(jobs.values())), photons=2000))
            runs = {side: {key: [] for key in jobs} for side in ("baseline", "current")}
            for _ in range(repeat):
                for key, job in jobs.items():
                    if "parallel" not in job:
                        runs["baseline"][key].append(_run_measure(tree, job))
                    runs["current"][key].append(_run_measure(here, job))
        finally:
            subprocess.run(["git", "-C", here, "worktree", "remove", "--force", tree], check=False)
    med = statistics.median
    print(f"\n== figures: current ({head}, {here}) against baseline {rev}; mesh {resolution}^2, "
          f"{photons} photons per 1-worker run, medians of {repeat} interleaved repeats")
    print(f"  packages: current {runs['current'][next(iter(jobs))][0]['package']}, baseline {runs['baseline'][next(iter(jobs))][0]['package']}")
    print(f"  {'figure':46s} {'current':>10s} {'baseline':>10s} {'ratio':>7s}  target")
    for name, _ in cases:
        cur, base = runs["current"][(name, 1)], runs["baseline"][(name, 1)]
        rate = lambda r: photons / r["photon_trace_s"]
        ratio = med([rate(c) / rate(b) for c, b in zip(cur, base)])
        print(f"  {name + ' photons/s (1 worker, paired)':46s} {med(map(rate, cur)):10.0f} {med(map(rate, base)):10.0f} "
              f"{ratio:7.2f}  ratio >= {BASELINE_TARGET_SPEEDUP:g}")
        frac = lambda r: r["cast_s"] / r["photon_trace_s"]
        print(f"  {name + ' fraction of trace time in ray casts':46s} {med(map(frac, cur)):10.2f} {med(map(frac, base)):10.2f} "
              f"{'':7s}  current >= {TARGET_CAST_FRACTION:g}")
        phases = {key: med([r["phase_s"].get(key, 0.0) / r["photon_trace_s"] for r in cur]) for key in cur[0]["phase_s"]}
        print(f"  {name + ' trace time by phase (current)':46s} " + ", ".join(f"{k} {v:.3f}" for k, v in phases.items()))
        same = all(c["images_sha256"] == b["images_sha256"] and c["counters"] == b["counters"] for c, b in zip(cur, base))
        print(f"  {name + ' images and counters identical':46s} {str(same):>10s}")
        if scaling_photons:
            speedup = {side: [one["wall_s"] / two["wall_s"] for one, two in zip(runs[side][(name, "whole", 1)], runs[side][(name, "whole", 2)])]
                       for side in runs}
            threads = [one["wall_s"] / two["wall_s"] for one, two in zip(runs["current"][(name, "whole", 1)], runs["current"][(name, "whole", "threads")])]
            print(f"  {name + f' 2 / 1 workers, whole run of {scaling_photons:.0e}':46s} {med(speedup['current']):10.2f} "
                  f"{med(speedup['baseline']):10.2f} {'':7s}  current >= {TARGET_TWO_WORKERS:g} (processes)")
            print(f"  {name + ' same, 2 threads sharing one scene':46s} {med(threads):10.2f} {'':10s} {'':7s}  current >= {TARGET_TWO_WORKERS:g}")
            setup = {side: med([r["setup_s"] / r["wall_s"] for r in runs[side][(name, "whole", 1)]]) for side in runs}
            print(f"  {name + ' serial Embree build + kernel loading':46s} {setup['current']:10.2f} {setup['baseline']:10.2f} {'':7s}  "
                  f"(fraction of the 1-worker whole run; caps the speed-up at 2 / (1 + fraction))")
    if mitsuba:
        key, rate = ("sim01", "mitsuba"), mitsuba["mitsuba_photons_per_s"]
        sc = {side: [mitsuba["photons"] / (r["trace_s"] - r["setup_s"]) for r in runs[side][key]] for side in runs}
        print(f"  {'sim01 simcore / Mitsuba photons/s':46s} {med(sc['current']) / rate:10.2f} {med(sc['baseline']) / rate:10.2f} "
              f"{med(sc['current']) / med(sc['baseline']):7.2f}  current >= {mitsuba['target']:g} (moonshot >= 1); "
              f"Mitsuba {rate:.0f} photons/s, {mitsuba['workers']} workers, {mitsuba['photons']:.0e} photons, "
              f"mesh {mitsuba['resolution']}^2, {mitsuba['theta_deg']:g} deg")
    snakemake_overhead()


def snakemake_overhead(record: str = os.path.join(HERE, "..", "reports", "snakemake_cpu.json")):
    """Snakemake's own share of the default campaign's CPU time, from the record that
    ``scripts/campaign.sh`` writes (``scripts/snakemake_cpu.py``: scheduler process plus the
    script preambles, against everything).  A campaign takes about an hour, so it is not rerun
    here; the baseline is the issue's own figure for acc8cd2 (about 12 of 80 CPU-min)."""
    name = "Snakemake's overhead, default campaign"
    if not os.path.exists(record):
        print(f"  {name:46s} {'no record':>10s}  (run: bash scripts/campaign.sh; target <= {100 * TARGET_SNAKEMAKE_OVERHEAD:g} %)")
        return
    import json

    r = json.load(open(record))
    print(f"  {name:46s} {100 * r['overhead_fraction']:9.1f}% {'~15 %':>10s} {'':7s}  current <= {100 * TARGET_SNAKEMAKE_OVERHEAD:g} %; "
          f"scheduler {r['scheduler_cpu_s']:.0f} s + preambles {r['preamble_cpu_s']:.0f} s of {r['cpu_s']:.0f} CPU-s, "
          f"{r['jobs_finished']} jobs ({os.path.relpath(record)}; baseline: the issue's ~12 of ~80 CPU-min)")


def bench_mesh():
    spec = HeightfieldSpec(alpha_x=0.4, alpha_y=0.4, size=400.0, resolution=768, waves=1000, seed=1)
    t_fast, _ = median_time(lambda: beckmann_heightfield(spec), 3)
    x = grid_coordinates(spec.size, spec.resolution)
    rows = slice(0, 16)  # time the direct sum on 16 rows and scale
    gx, gy = np.meshgrid(x[rows], x, indexing="ij")
    t0 = time.perf_counter()
    beckmann_heightfield_direct(spec, gx, gy)
    t_direct = (time.perf_counter() - t0) * spec.resolution / 16
    print(f"\n== 768^2 Beckmann heightfield, 1000 waves: matrix product {t_fast:.3f} s (target <= 1 s), direct sum ~{t_direct:.1f} s")


def bench_memory(photons: int, resolution: int, workers: int, parallel: str = "processes"):
    """Peak memory (PSS summed over the process tree, sampled) of a 3-layer run streamed in chunks;
    ``parallel``: the run's ``--parallel``."""
    import subprocess
    import tempfile

    import psutil
    import yaml

    raw = yaml.safe_load(open(os.path.join(SCENES, "sim16.yaml")))
    raw["mesh"] = {"resolution": resolution}
    with tempfile.TemporaryDirectory() as tmp:
        scene = os.path.join(tmp, "sim16_mem.yaml")
        with open(scene, "w") as f:
            yaml.safe_dump(raw, f)
        cmd = ["simcore", "run", scene, "--theta", "60", "--photons", str(photons), "--workers", str(workers),
               "--parallel", parallel, "--out", os.path.join(tmp, "out")]
        t = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        root, peak = psutil.Process(proc.pid), 0
        while proc.poll() is None:
            try:
                # PSS: shared (copy-on-write) pages of forked workers are counted once
                rss = sum(p.memory_full_info().pss for p in [root] + root.children(recursive=True))
                peak = max(peak, rss)
            except psutil.Error:
                pass
            time.sleep(0.2)
        wall = time.perf_counter() - t
    print(f"\n== memory: sim16 (3 layers) {resolution}^2 meshes, {photons:.0e} photons, {workers} workers ({parallel}): "
          f"peak memory {peak / 2**30:.2f} GiB (PSS summed over processes; target <= 2 GB), {wall:.0f} s, exit {proc.returncode}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--resolution", type=int, default=768)
    ap.add_argument("--photons", type=int, default=200000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--scaling-photons", type=int, default=1000000, help="photons of the 1- vs 2-worker runs")
    ap.add_argument("--cases", default="sim07:60,sim16:60")
    ap.add_argument("--memory-photons", type=int, default=10**7, help="photons of the memory run (0: skip)")
    ap.add_argument("--mitsuba", action="store_true",
                    help="also compare with the Mitsuba 3 tracer (benchmarks/mitsuba_tracer.py)")
    ap.add_argument("--mitsuba-resolution", type=int, default=512)
    ap.add_argument("--mitsuba-photons", type=int, default=10**7)
    ap.add_argument("--baseline", metavar="REV",
                    help="print the issue-13 figures of this tree beside those of commit REV (git worktree), then stop")
    ap.add_argument("--measure", metavar="JSON", help=argparse.SUPPRESS)  # one run, for --baseline
    args = ap.parse_args()
    if args.measure:
        import json

        print(json.dumps(measure(json.loads(args.measure))))
        return
    if args.baseline:
        cases = [(c.split(":")[0], float(c.split(":")[1])) for c in filter(None, args.cases.split(","))]
        mitsuba = None
        if args.mitsuba:  # first Mitsuba's own section; its raw rate then goes beside both trees' simcore
            from mitsuba_tracer import TARGET_MITSUBA_RATIO, mitsuba_comparison

            found = mitsuba_comparison(args.mitsuba_resolution, args.mitsuba_photons)
            if "skipped" not in found:
                mitsuba = dict(mitsuba_photons_per_s=found["mitsuba_photons_per_s"], resolution=found["resolution"],
                               photons=found["photons"], theta_deg=found["theta_deg"], workers=found["workers"],
                               target=TARGET_MITSUBA_RATIO)
        compare_with_baseline(args.baseline, cases, args.resolution, args.photons, args.scaling_photons, args.repeat, mitsuba)
        if args.memory_photons:
            for parallel in ("processes", "threads"):
                bench_memory(args.memory_photons, 1024, 2, parallel)
        return
    bench_mesh()
    for case in filter(None, args.cases.split(",")):
        name, theta = case.split(":")
        bench_scene(name, float(theta), args.resolution, args.photons, args.repeat, args.scaling_photons)
    if args.mitsuba:
        from mitsuba_tracer import mitsuba_comparison  # this folder is on sys.path when run as a script

        mitsuba_comparison(args.mitsuba_resolution, args.mitsuba_photons)
    if args.memory_photons:
        for parallel in ("processes", "threads"):
            bench_memory(args.memory_photons, 1024, 2, parallel)
    print(f"\npeak RSS of this process: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")


if __name__ == "__main__":
    main()
