"""The accuracy-time study of one scene (issue: what accuracy costs in time).

All runs are in-process, one worker, seeded.  ``time_s`` is the tracing time of a run
(``timing.trace_s``, what grows with the photon count); ``wall_s`` adds the fixed costs
(mesh from the cache, Embree build, outputs) and ``mesh_s`` the mesh build.  Experiments:

* ``photons``: paired runs of N photons (two halves of N/2 each); lobe error of f_pol
  against a reference run of ``reference_photons``; paired ADM noise floor;
* ``independent``: pol-only and nonpol-only runs (two halves each) with the photon count
  that costs the same time as the paired run of ``equal_time_photons``: their ADM noise
  floor beside the paired one;
* ``mesh``: mesh resolution sweep at ``mesh_photons``; lobe error against the finest mesh,
  with the photon-noise floor (a second seed at the finest mesh) to compare with;
* ``wavelengths``: 1, 3, 9 wavelengths: time, and the max-ADM change against 9;
* ``modes``: time of scalar (nonpol, 1 wavelength), nonpol, Stokes, paired and Mueller runs;
* ``skips``: time with the planner's exact skips against the same run with them off
  (every wavelength traced, Mueller accumulation, lower sensor).
"""

import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from simcore.analysis import accuracy as acc
from simcore.analysis.difference import HEADLINE, rebin, significant_mask
from simcore.plan import make_plan
from simcore.run import RunOptions, run_scene
from simcore.scene import load_scene

sm = snakemake  # noqa: F821  (injected by Snakemake)
P = dict(sm.params.settings)
theta = float(sm.params.theta_deg)
grid = int(P["grid"])
scene0 = load_scene(sm.input.scene)
scene0 = replace(scene0, sensor=replace(scene0.sensor, resolution=int(P["sensor"])))
rows = []
log = open(sm.log[0], "w")


def run(scene, photons, seed, plan=None, **kw):
    t = time.perf_counter()
    s = run_scene(scene, RunOptions(theta_deg=theta, photons=int(photons), seed=int(seed), workers=1, **kw), plan=plan)
    s["wall_s"] = time.perf_counter() - t
    s["time_s"] = s["timing"]["trace_s"]
    return s


def halves(scene, photons, seed, **kw):
    a, b = run(scene, photons // 2, seed, **kw), run(scene, photons - photons // 2, seed + 7919, **kw)
    return a, b, a["time_s"] + b["time_s"]


def record(**row):
    rows.append(row)
    print(json.dumps(row), file=log, flush=True)


# ---- reference and photon sweep (paired)
ref = run(scene0, P["reference_photons"], 999)
ref_pol = acc.s0_images(ref)[0]
for n in P["photons"]:
    a, b, t = halves(scene0, n, 11)
    h = acc.merged_halves(a, b, grid)
    err = acc.lobe_error(np.tensordot(h["n_hit"] / h["n_hit"].sum(), np.stack([acc.s0_images(x)[0] for x in (a, b)]), axes=1),
                         ref_pol, grid)
    adm, floor_p, floor_u = acc.adm_noise_floor(h)
    record(experiment="photons", parameter=int(n), time_s=t, lobe_error=err, max_adm=adm, adm_floor_paired=floor_p,
           adm_floor_unpaired=floor_u)

# ---- paired against independent runs at equal time
n_eq = int(P["equal_time_photons"])
pa, pb, t_pair = halves(scene0, n_eq, 21)
t_pol = run(scene0, n_eq // 4, 31, polarisation="polarised")["time_s"] * 4
t_nonpol = run(scene0, n_eq // 4, 41, polarisation="unpolarised")["time_s"] * 4
n_ind = int(n_eq * t_pair / (t_pol + t_nonpol))  # photons per mode that cost the paired run's time
pol_a, pol_b, tp = halves(scene0, n_ind, 51, polarisation="polarised")
nonpol_a, nonpol_b, tn = halves(scene0, n_ind, 61, polarisation="unpolarised")
hp = acc.merged_halves(pa, pb, grid)
_, floor_pair, _ = acc.adm_noise_floor(hp)
reb = {k: rebin(acc.s0_images(x)[0 if "pol" == k[:3] else 1], grid)[0] for k, x in
       (("pol_a", pol_a), ("pol_b", pol_b), ("nonpol_a", nonpol_a), ("nonpol_b", nonpol_b))}
f_pol = 0.5 * (reb["pol_a"] + reb["pol_b"])
mask = significant_mask(f_pol, HEADLINE, np.all(np.isfinite(f_pol), axis=-1))
floor_ind = acc.independent_noise_floor(reb["pol_a"], reb["pol_b"], reb["nonpol_a"], reb["nonpol_b"], f_pol, mask)
record(experiment="independent", parameter=n_eq, time_s=t_pair, adm_floor_paired=floor_pair,
       adm_floor_independent=floor_ind, independent_photons_per_mode=n_ind, independent_time_s=tp + tn,
       speedup_paired=(floor_ind / floor_pair) ** 2 if floor_pair > 0 else float("nan"))

# ---- mesh resolution
res_list = [int(r) for r in P["mesh_resolutions"]]
finest = replace(scene0, mesh=replace(scene0.mesh, resolution=(res_list[-1],) * len(scene0.layers)))
fine = run(finest, P["mesh_photons"], 71)
fine2 = run(finest, P["mesh_photons"], 72)
noise = acc.lobe_error(acc.s0_images(fine2)[0], acc.s0_images(fine)[0], grid)
for r in res_list:
    sc = replace(scene0, mesh=replace(scene0.mesh, resolution=(r,) * len(scene0.layers)))
    s = fine if r == res_list[-1] else run(sc, P["mesh_photons"], 72)
    err = acc.lobe_error(acc.s0_images(s)[0], acc.s0_images(fine)[0], grid) if r != res_list[-1] else noise
    record(experiment="mesh", parameter=r, time_s=s["time_s"] + s["timing"]["mesh_s"], mesh_s=s["timing"]["mesh_s"], lobe_error=err,
           photon_noise_floor=noise)

# ---- wavelengths
wl_all = scene0.wavelengths_nm
mid = len(wl_all) // 2
subsets = {1: wl_all[mid:mid + 1], 3: (wl_all[0], wl_all[mid], wl_all[-1]), len(wl_all): wl_all}
adm_by_k = {}
for k, wl in subsets.items():
    sc = replace(scene0, wavelengths_nm=tuple(wl))
    a, b, t = halves(sc, P["wavelength_photons"], 81)
    adm_by_k[k] = acc.adm_noise_floor(acc.merged_halves(a, b, grid))[0]
    record(experiment="wavelengths", parameter=k, time_s=t, max_adm=adm_by_k[k], traced_channels=a["plan"]["traced_channels"])

# ---- cost of polarisation and Mueller accumulation
n_m = int(P["mode_photons"])
single_wl = replace(scene0, wavelengths_nm=scene0.wavelengths_nm[:1])
for label, sc, kw in (("scalar_1wl", single_wl, {"polarisation": "unpolarised"}),
                      ("nonpol", scene0, {"polarisation": "unpolarised"}),
                      ("stokes", scene0, {"polarisation": "polarised"}),
                      ("paired", scene0, {}),
                      ("paired_mueller", scene0, {"mueller": True})):
    s = run(sc, n_m, 91, **kw)
    record(experiment="modes", parameter=label, time_s=s["time_s"], wall_s=s["wall_s"], casts=s["timing"]["casts"])

# ---- what the exact skips save
plan = make_plan(scene0)
full = replace(plan, traced_channels=len(scene0.wavelengths_nm), mueller=True,
               lower_sensor=scene0.transmissive_bottom)
t_plan = run(scene0, n_m, 101, plan=plan)["time_s"]
t_full = run(scene0, n_m, 101, plan=full)["time_s"]
record(experiment="skips", parameter=n_m, time_s=t_plan, time_without_skips_s=t_full, saving=1.0 - t_plan / t_full,
       skipped=[s.effect for s in plan.skipped])

pd.DataFrame(rows).to_csv(sm.output.csv, index=False)
Path(sm.output.json).write_text(json.dumps({"scene": scene0.name, "theta_deg": theta, "settings": P, "rows": rows},
                                           indent=1, default=float))
log.close()
