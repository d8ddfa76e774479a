"""Why does the Smith walk reflect less than the heightfield tracer on smooth coats over metal? (prints a table; not a test)

    nice -n 19 python studies/smith_energy_gap.py [--photons 1048576] [--scenes sim10:60,sim10:80,sim07:60,sim12:10]
        [--experiments gap,slopes,resolution,mesh_seed,nint] [--gaps 0.25,3,10,30,100] [--seed 1] [--csv OUT]

reports/smith_compare.csv finds the two models' energy within 0.01 on 59 of 64 entries; the
rest are ior-1.5 coats over metal (sim07 and sim10 with smooth, alpha = 0.1, layers; sim12),
where the Smith walk's R_multi is 0.011-0.025 lower.  Each experiment below tests one candidate cause (docs/smith_model.md, section 5):

* ``gap``: the heightfield with the coat and the metal farther apart or closer
  (the scene's ``thickness``, :class:`~simcore.surfaces.stack.LayerStack`'s clearance, default
  :data:`~simcore.scene.DEFAULT_THICKNESS` height units): a farther metal decorrelates the
  points where successive passages meet the two surfaces;
* ``slopes``: the realised mean-square slopes of the meshes (per layer and axis, against
  Beckmann's alpha^2 / 2), the Smith walk with those realised roughnesses, and the Smith walk's
  sensitivity dR_multi/dalpha (both layers' alpha moved by +-``--dalpha``);
* ``resolution``: the heightfield at half and twice the default ``mesh.resolution``;
* ``mesh_seed``: the heightfield on other surface realisations (``mesh.seed``), at the default
  clearance and at the largest of ``--gaps`` (the standard errors of one run are over photons on
  one realisation; this shows the spread between realisations);
* ``nint``: reflected energy by interaction count for both models (and the counters).

Every run traces one worker, ``--photons`` photons in chunks of ``--chunk-photons`` (chunk ``c``
draws from :func:`simcore.engine.chunk_rng`, as in the engine), polarised Stokes
vectors only, all the scene's wavelengths, a small sensor (the energy split does not depend on
it).  Energies are means over the wavelengths of the polarised S0; standard errors are over the
chunks (independent batches).  CPU s is the process time of the run.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from simcore import engine, smith, tracer
from simcore.plan import make_plan
from simcore.scene import Layer, SensorOptions, load_scene
from simcore.surfaces.heightfield import cached_heightfield, grid_slopes
from simcore.scene import DEFAULT_THICKNESS
from simcore.surfaces.stack import LayerStack

ROOT = Path(__file__).resolve().parents[1]
EXPERIMENTS = ("gap", "slopes", "resolution", "mesh_seed", "nint")
#: interaction counts of the ``nint`` histogram: 1, 2, ..., NINT_BINS - 1 and NINT_BINS or more
NINT_BINS = 64
SENSOR_RESOLUTION = 8


class NintHistogram:
    """Reflected polarised S0 by interaction count, recorded around the tracer's exit binning
    (:func:`simcore.tracer._bin_exits`, which both models call) while :meth:`recording` is active."""

    def __init__(self):
        self.sums = np.zeros(NINT_BINS + 1)

    def _wrap(self, original):
        def bin_exits(setup, exits, out, k, pol_rows, nonpol_rows):
            recs = exits.records["up"]
            if recs and pol_rows is not None:
                nint = np.concatenate([r.nint for r in recs])
                ids = np.concatenate([r.id for r in recs])
                weight = pol_rows[ids, :, 0, 0].mean(axis=1)
                self.sums += np.bincount(np.minimum(nint, NINT_BINS), weights=weight, minlength=NINT_BINS + 1)
            return original(setup, exits, out, k, pol_rows, nonpol_rows)

        return bin_exits

    @contextlib.contextmanager
    def recording(self):
        saved = tracer._bin_exits, smith._bin_exits
        tracer._bin_exits, smith._bin_exits = self._wrap(saved[0]), self._wrap(saved[1])
        try:
            yield self
        finally:
            tracer._bin_exits, smith._bin_exits = saved


def scene_of(name: str, resolutions=None, alphas=None, mesh_seed=None):
    """The scene ``configs/scenes/NAME.yaml`` with a small sensor, optionally other mesh
    resolutions (one per layer), another mesh seed or other Beckmann roughnesses
    ``[(alpha_x, alpha_y), ...]``."""
    scene = load_scene(ROOT / "configs" / "scenes" / f"{name}.yaml")
    scene = scene.with_overrides(sensor=SensorOptions(resolution=SENSOR_RESOLUTION))
    if resolutions is not None:
        scene = scene.with_overrides(mesh=replace(scene.mesh, resolution=tuple(resolutions)))
    if mesh_seed is not None:
        scene = scene.with_overrides(mesh=replace(scene.mesh, seed=mesh_seed))
    if alphas is not None:
        scene = scene.with_overrides(layers=tuple(Layer(l.material, ax, ay) for l, (ax, ay) in zip(scene.layers, alphas)))
    return scene


def trace(scene, model: str, theta_deg: float, photons: int, chunk: int, seed: int, gap: float = DEFAULT_THICKNESS,
          hist: NintHistogram | None = None) -> dict:
    """Trace ``photons`` photons chunk by chunk; energy split with standard errors over the chunks."""
    opts = engine.RunOptions(theta_deg=theta_deg, photons=photons, seed=seed, workers=1, polarisation="polarised",
                             model=model, chunk_photons=chunk)
    opts.validate()
    plan = make_plan(scene, "polarised")
    setup = engine.trace_setup(scene, plan, opts)
    stack = smith.SmithStack.from_scene(scene) if model == "smith" else LayerStack(engine.heightfield_specs(scene), thickness=gap)
    warm_up, trace_chunk = engine.model_functions(stack)
    warm_up(setup, stack)
    cpu0 = time.process_time()
    per_chunk, total = [], tracer.ChunkSums()
    with hist.recording() if hist is not None else contextlib.nullcontext():
        for c, n in enumerate(engine.chunk_sizes(photons, chunk)):
            sums = trace_chunk(setup, stack, n, engine.chunk_rng(seed, c), into=tracer.ChunkSums())
            up, down = sums.energy[("up", "pol")].mean(axis=1), sums.energy[("down", "pol")].mean(axis=1)
            per_chunk.append((sums.counters["hit"], up[0], up[1], down.sum()))
            total.add(sums)
    cpu_s = time.process_time() - cpu0
    engine.check_counters(total.counters)
    hit, r1, rm, t = (np.array(col, float) for col in zip(*per_chunk))
    out = {"photons": photons, "cpu_s": cpu_s, "counters": total.counters,
           # mean height of the top interface above each lower one (heights have zero mean)
           "separation": [] if model == "smith" else [-itf.z_offset for itf in stack.interfaces[1:]]}
    for key, x in (("R_single", r1), ("R_multi", rm), ("T", t), ("R", r1 + rm)):
        # ratio estimator over the chunks (sum of weights / sum of hits) and its standard error
        mean = x.sum() / hit.sum()
        resid = x - mean * hit
        out[key] = float(mean)
        out[key + "_se"] = float(math.sqrt(len(x) / (len(x) - 1) * (resid ** 2).sum()) / hit.sum()) if len(x) > 1 else math.nan
    return out


def realised_slopes(scene) -> list[dict]:
    """Per layer: the mesh's mean-square slopes along x and y against Beckmann's alpha^2 / 2, and
    the Beckmann roughness they amount to, ``sqrt(2 <s^2>)``."""
    rows = []
    for layer, spec in zip(scene.layers, engine.heightfield_specs(scene)):
        sx, sy = grid_slopes(cached_heightfield(spec), spec.size)
        msx, msy = float(np.mean(sx ** 2)), float(np.mean(sy ** 2))
        rows.append({"seed": spec.seed, "resolution": spec.resolution, "size": spec.size,
                     "mss_x": msx, "mss_y": msy, "beckmann_x": layer.alpha_x ** 2 / 2, "beckmann_y": layer.alpha_y ** 2 / 2,
                     "alpha_x": math.sqrt(2 * msx), "alpha_y": math.sqrt(2 * msy)})
    return rows


HEADER = ("scene", "theta_deg", "experiment", "model", "settings", "R_single", "R_single_se", "R_multi", "R_multi_se",
          "T", "T_se", "absorbed", "bounce_capped", "leaked", "photons", "cpu_s")


def row(scene_name, theta, experiment, model, settings, res) -> dict:
    c = res["counters"]
    return {"scene": scene_name, "theta_deg": theta, "experiment": experiment, "model": model, "settings": settings,
            **{k: res[k] for k in ("R_single", "R_single_se", "R_multi", "R_multi_se", "T", "T_se", "photons", "cpu_s")},
            "absorbed": c["absorbed"], "bounce_capped": c["bounce_capped"], "leaked": c["leaked"]}


def print_row(r: dict):
    print(f"{r['scene']:6s} {r['theta_deg']:5g} {r['experiment']:10s} {r['model']:11s} {r['settings']:50s} "
          f"{r['R_single']:.4f}±{r['R_single_se']:.4f} {r['R_multi']:.4f}±{r['R_multi_se']:.4f} "
          f"{r['T']:.4f}±{r['T_se']:.4f} {r['absorbed']:8d} {r['bounce_capped']:6d} {r['leaked']:6d} "
          f"{r['photons']:8d} {r['cpu_s']:7.1f}", flush=True)


#: interaction-count groups of the printed histogram (first, last; inclusive)
NINT_GROUPS = ((1, 1), (2, 2), (3, 3), (4, 4), (5, 5), (6, 6), (7, 7), (8, 8), (9, 9), (10, 15), (16, 31), (32, NINT_BINS - 1),
               (NINT_BINS, NINT_BINS))


def print_histograms(scene_name, theta, hists: dict, photons: int):
    """Reflected energy by interaction count (fraction of the incident) of every run in ``hists``;
    the last columns are the last run's minus the first's, and its running sum."""
    names = list(hists)
    print(f"\n{scene_name} at {theta:g} deg: reflected polarised S0 by interaction count (fraction of incident, "
          f"{photons} photons each)")
    print(f"{'nint':>7s} " + " ".join(f"{n:>16s}" for n in names) + f" {names[-1] + ' - ' + names[0]:>24s} {'running sum':>12s}")
    frac = [hists[n].sums / photons for n in names]
    cum = 0.0
    for lo, hi in NINT_GROUPS:
        vals = [f[lo:hi + 1].sum() for f in frac]
        cum += vals[-1] - vals[0]
        label = f"{lo}" if lo == hi else f"{lo}-{hi}" if hi < NINT_BINS else f">={lo}"
        print(f"{label:>7s} " + " ".join(f"{v:16.5f}" for v in vals) + f" {vals[-1] - vals[0]:24.5f} {cum:12.5f}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--photons", type=int, default=1 << 20)
    ap.add_argument("--chunk-photons", type=int, default=1 << 14)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--scenes", default="sim10:60,sim10:80,sim07:60,sim12:10", help="scene:theta_deg pairs, comma separated")
    ap.add_argument("--experiments", default=",".join(EXPERIMENTS), help=f"a subset of {','.join(EXPERIMENTS)}")
    ap.add_argument("--gaps", default="0.25,3,10,30,100", help="clearances (height units) of the gap experiment")
    ap.add_argument("--mesh-seeds", default="8,9", help="mesh seeds of the mesh_seed experiment")
    ap.add_argument("--dalpha", type=float, default=0.01, help="step of the Smith walk's dR/dalpha")
    ap.add_argument("--csv", help="also write the table here")
    args = ap.parse_args()
    experiments = args.experiments.split(",")
    unknown = sorted(set(experiments) - set(EXPERIMENTS))
    if unknown:
        ap.error(f"unknown experiment {unknown[0]!r} (one of {', '.join(EXPERIMENTS)})")
    if args.photons < 2 * args.chunk_photons:
        ap.error("--photons must give at least two chunks of --chunk-photons for the standard errors")
    runs = dict(photons=args.photons, chunk=args.chunk_photons, seed=args.seed)
    rows = []
    print(f"{'scene':6s} {'theta':>5s} {'experiment':10s} {'model':11s} {'settings':50s} {'R_single ± se':>15s} "
          f"{'R_multi ± se':>15s} {'T ± se':>15s} {'absorbed':>8s} {'capped':>6s} {'leaked':>6s} {'photons':>8s} {'cpu s':>7s}")

    def emit(*fields):
        rows.append(row(*fields))
        print_row(rows[-1])

    for item in args.scenes.split(","):
        name, theta_text = item.split(":")
        theta = float(theta_text)
        scene = scene_of(name)
        gaps = [float(g) for g in args.gaps.split(",")]
        hists = {}
        if "nint" in experiments:  # the default heightfield, the one farthest apart (with the gap experiment), Smith
            hists = {"heightfield": NintHistogram()} | ({f"hf gap {max(gaps):g}": NintHistogram()} if "gap" in experiments else {})
            hists["smith"] = NintHistogram()
        base = "default (gap %g, resolution %s)" % (DEFAULT_THICKNESS, "/".join(map(str, scene.mesh_resolutions())))
        res = trace(scene, "heightfield", theta, hist=hists.get("heightfield"), **runs)
        emit(name, theta, "baseline", "heightfield", base + f", mean separation {res['separation'][0]:.1f}", res)
        emit(name, theta, "baseline", "smith", "alpha " + "/".join(f"{l.alpha_x:g}" for l in scene.layers),
             trace(scene, "smith", theta, hist=hists.get("smith"), **runs))
        if "gap" in experiments:
            for gap in gaps:
                res = trace(scene, "heightfield", theta, gap=gap, hist=hists.get(f"hf gap {gap:g}") if gap == max(gaps) else None, **runs)
                emit(name, theta, "gap", "heightfield", f"gap {gap:g} (mean separation {res['separation'][0]:.1f})", res)
        if "slopes" in experiments:
            slopes = realised_slopes(scene)
            for i, s in enumerate(slopes):
                print(f"  layer {i} (seed {s['seed']}, {s['resolution']}^2 over {s['size']:g}): mean-square slope "
                      f"x {s['mss_x']:.5f}, y {s['mss_y']:.5f} against Beckmann {s['beckmann_x']:.5f}, {s['beckmann_y']:.5f}"
                      f" -> alpha_x {s['alpha_x']:.4f}, alpha_y {s['alpha_y']:.4f}")
            realised = [(s["alpha_x"], s["alpha_y"]) for s in slopes]
            emit(name, theta, "slopes", "smith", "realised " + "/".join(f"{ax:.4f}x{ay:.4f}" for ax, ay in realised),
                 trace(scene_of(name, alphas=realised), "smith", theta, **runs))
            for sign in (-1, 1):
                alphas = [(l.alpha_x + sign * args.dalpha, l.alpha_y + sign * args.dalpha) for l in scene.layers]
                emit(name, theta, "slopes", "smith", "alpha " + "/".join(f"{ax:g}" for ax, _ in alphas),
                     trace(scene_of(name, alphas=alphas), "smith", theta, **runs))
            lo, hi = rows[-2], rows[-1]
            slope = (hi["R_multi"] - lo["R_multi"]) / (2 * args.dalpha)
            slope_se = math.hypot(hi["R_multi_se"], lo["R_multi_se"]) / (2 * args.dalpha)
            print(f"  Smith dR_multi/dalpha (both layers) = {slope:.3f} ± {slope_se:.3f}")
        if "resolution" in experiments:
            for factor in (0.5, 2.0):
                res = [int(r * factor) for r in scene.mesh_resolutions()]
                emit(name, theta, "resolution", "heightfield", "resolution " + "/".join(map(str, res)),
                     trace(scene_of(name, resolutions=res), "heightfield", theta, **runs))
        if "mesh_seed" in experiments:
            for mesh_seed in (int(m) for m in args.mesh_seeds.split(",")):
                for gap in sorted({DEFAULT_THICKNESS, max(gaps)}):
                    res = trace(scene_of(name, mesh_seed=mesh_seed), "heightfield", theta, gap=gap, **runs)
                    emit(name, theta, "mesh_seed", "heightfield", f"mesh seed {mesh_seed}, gap {gap:g} "
                         f"(mean separation {res['separation'][0]:.1f})", res)
        if hists:
            print_histograms(name, theta, hists, args.photons)
    if args.csv:
        with open(args.csv, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=HEADER)
            w.writeheader()
            w.writerows(rows)


if __name__ == "__main__":
    main()
