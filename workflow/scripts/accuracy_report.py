"""Figures and tables of the accuracy-time study (all scenes), and the planner's decisions."""

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from simcore.analysis import accuracy as acc  # noqa: E402

sm = snakemake  # noqa: F821  (injected by Snakemake)
studies = [json.loads(Path(p).read_text()) for p in sm.input.studies]
budget_photons = float(sm.params.campaign_photons)  # photons per simulation and angle in the default preset
target = 0.01

summary = []
fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
for st in studies:
    df = pd.DataFrame(st["rows"])
    label = f"{st['scene']} {st['theta_deg']:g}°"
    ph = df[df.experiment == "photons"].sort_values("parameter")
    c_lobe = acc.fit_inverse_sqrt(ph.time_s, ph.lobe_error)
    c_floor = acc.fit_inverse_sqrt(ph.time_s, ph.adm_floor_paired)
    sec_per_photon = float(np.median(ph.time_s / ph.parameter))
    t_budget = budget_photons * sec_per_photon
    ind = df[df.experiment == "independent"].iloc[0]
    skips = df[df.experiment == "skips"].iloc[0]
    modes = df[df.experiment == "modes"].set_index("parameter").time_s
    wl = df[df.experiment == "wavelengths"].set_index("parameter")
    line = axes[0].loglog(ph.time_s, ph.lobe_error, "o-", label=f"{label}: lobe error")[0]
    axes[0].loglog(ph.time_s, ph.adm_floor_paired, "s--", color=line.get_color(), label=f"{label}: ADM noise floor")
    mesh = df[df.experiment == "mesh"].sort_values("parameter")
    axes[1].semilogx(mesh.time_s, mesh.lobe_error, "o-", label=label)
    for _, r in mesh.iterrows():
        axes[1].annotate(f"{int(r.parameter)}²", (r.time_s, r.lobe_error), fontsize=7)
    axes[1].axhline(mesh.photon_noise_floor.iloc[0], color=line.get_color(), ls=":", lw=0.8)
    summary.append({
        "scene": st["scene"], "theta_deg": st["theta_deg"],
        "time_to_1pct_lobe_error_s": acc.time_to_reach(c_lobe, target),
        "adm_floor_at_default_budget": c_floor / np.sqrt(t_budget),
        "default_budget_photons": budget_photons, "default_budget_s": t_budget,
        "adm_floor_paired_equal_time": ind.adm_floor_paired, "adm_floor_independent_equal_time": ind.adm_floor_independent,
        "paired_speedup_same_floor": ind.speedup_paired,
        "polarised_over_scalar": modes["stokes"] / modes["nonpol"],
        "paired_over_scalar_1wl": modes["paired"] / modes["scalar_1wl"],
        "mueller_over_stokes_paired": modes["paired_mueller"] / modes["paired"],
        "time_1wl_3wl_all": "/".join(f"{t:.1f}" for t in wl.time_s),
        "max_adm_1wl_3wl_all": "/".join(f"{a:.3f}" for a in wl.max_adm),
        "exact_skips_saving": skips.saving, "skipped": ", ".join(skips.skipped),
    })
axes[0].set(xlabel="tracing time (s, 1 core)", ylabel="relative error", title="photons: lobe error and ADM noise floor")
axes[0].axhline(target, color="k", lw=0.6, ls=":")
axes[0].legend(fontsize=6)
axes[1].set(xlabel="mesh build + tracing time (s, 1 core)", ylabel="lobe error vs finest mesh", title="mesh resolution (dotted: photon noise)")
axes[1].legend(fontsize=7)
tab = pd.DataFrame(summary)
x = np.arange(len(tab))
for i, col in enumerate(["polarised_over_scalar", "paired_over_scalar_1wl", "mueller_over_stokes_paired"]):
    axes[2].bar(x + 0.27 * (i - 1), tab[col], width=0.27, label=col.replace("_", " "))
axes[2].set_xticks(x, [f"{s}" for s in tab.scene])
axes[2].set(ylabel="time ratio", title="cost of polarisation, spectra, Mueller")
axes[2].legend(fontsize=7)
fig.tight_layout()
fig.savefig(sm.output.figure, dpi=130)
tab.to_csv(sm.output.csv, index=False)
Path(sm.output.md).write_text(tab.to_markdown(index=False, floatfmt=".4g") + "\n")
