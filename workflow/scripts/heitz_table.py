"""Heitz 2016 comparison table, convergence table and figure.

Ours = the non-polarised energy split (``summary["energy"]["nonpol"]``, fractions of the
photons that hit the surface): Rs = R_single, Rm = R_multi, Ts = T_single, Tm = T_multi.
Standard error ``se`` = binomial ``sqrt(p (1 - p) / N_hit)``: every photon of these scenes
carries weight 1 into exactly one category (the mirror reflects with p = 1; the dielectric's
reflect/refract probability is its own Fresnel reflectance, clamped to [0.02, 0.98]), so the
category fractions are multinomial; ``se_chunks`` (chunk-to-chunk scatter) is the check.
Photons lost sideways off the finite patch count in N_hit but in no category, so they lower
``total``; their fraction is the ``lost`` column.
"""

import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from simcore.analysis.merge import energy_standard_errors, merge_summaries  # noqa: E402

QUANT = {"Rs": "R_single", "Rm": "R_multi", "Ts": "T_single", "Tm": "T_multi"}
ROUNDING_SD = 0.001 / np.sqrt(12.0)  # the tables print 3 decimals


def ours_rows(chunk_paths, variants, entries, n_chunks, reference):
    """``chunk_paths``: the chunk summaries in the order (variant, entry, chunk) of the rule's input."""
    rows = []
    paths = iter(chunk_paths)
    for variant in variants:
        for e in entries:
            chunk_dirs = [Path(next(paths)).parent for _ in range(n_chunks)]
            for d in chunk_dirs:
                if d.parts[-4:-1] != (variant, e["scene"], f"theta{e['theta']}"):
                    raise RuntimeError(f"unexpected input order: {d} for {variant} {e}")
            s = merge_summaries([json.loads((d / "summary.json").read_text()) for d in chunk_dirs], chunk_dirs)
            se = energy_standard_errors(s, "nonpol")
            c = s["counters"]
            n_hit = c["hit"]
            total = sum(se[k]["value"] for k in QUANT.values())
            ref = reference[(reference.surface == e["surface"]) & (reference.alpha == e["alpha"]) & (reference.theta_rad == e["theta_rad"])]
            for _, r in ref.iterrows():
                q = se[QUANT[r.quantity]]
                rows.append({
                    "surface": e["surface"], "alpha": e["alpha"], "theta_rad": float(e["theta_rad"]), "quantity": r.quantity,
                    "ours": q["value"], "se": q["se_binomial"], "se_chunks": q["se_chunks"],
                    "heitz": float(r.heitz), "paper": float(r.paper),
                    "mesh_variant": variant, "mesh_factor": float(variant[1:]),
                    "mesh_resolution": "x".join(str(v) for v in s["mesh"]["resolutions"]), "mesh_size": s["mesh"]["size"],
                    "photons": s["photons"], "n_hit": n_hit, "chunks": len(s.get("chunks") or []),
                    "total": total, "lost": c["lost_sideways"] / max(n_hit, 1),
                    "bounce_capped": c["bounce_capped"], "absorbed": c["absorbed"],
                })
    df = pd.DataFrame(rows)
    df["diff_heitz"] = df.ours - df.heitz
    df["diff_paper"] = df.ours - df.paper
    df["z_heitz"] = df.diff_heitz / np.sqrt(df.se ** 2 + ROUNDING_SD ** 2)
    return df


def convergence(df, variants):
    key = ["surface", "alpha", "theta_rad", "quantity"]
    wide = None
    for v in variants:
        part = df[df.mesh_variant == v][key + ["ours", "se", "mesh_resolution", "heitz"]].rename(
            columns={"ours": f"ours_{v}", "se": f"se_{v}", "mesh_resolution": f"mesh_{v}"})
        wide = part if wide is None else wide.merge(part.drop(columns="heitz"), on=key)
    if len(variants) >= 2:
        a, b = variants[0], variants[-1]
        wide["delta"] = wide[f"ours_{b}"] - wide[f"ours_{a}"]
        wide["se_delta"] = np.sqrt(wide[f"se_{a}"] ** 2 + wide[f"se_{b}"] ** 2)
        wide["z_delta"] = wide["delta"] / wide["se_delta"]
        wide["converged"] = wide["z_delta"].abs() < 3.0
    return wide


def fmt(x, digits=4):
    return "" if pd.isna(x) else f"{x:.{digits}f}"


def markdown(main, conv, variants, main_variant, max_se):
    lines = [f"# Heitz 2016 energy split: ours vs Heitz vs the paper (mesh variant {main_variant})", ""]
    lines.append("Ours: non-polarised energy split; `se` binomial, `se_chunks` from chunk-to-chunk scatter; "
                 "diff = ours - reference; `total` = Rm + Rs + Tm + Ts of our run; `lost` = fraction lost sideways.")
    lines.append("")
    lines.append("| surface | alpha | theta | q | ours | se | se_chunks | Heitz | paper | ours-Heitz | ours-paper | total | lost | mesh |")
    lines.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for _, r in main.iterrows():
        lines.append(f"| {r.surface} | {r.alpha} | {r.theta_rad:g} | {r.quantity} | {fmt(r.ours)} | {fmt(r.se)} | {fmt(r.se_chunks)} "
                     f"| {r.heitz:.3f} | {r.paper:.3f} | {r.diff_heitz:+.4f} | {r.diff_paper:+.4f} | {fmt(r.total)} | {fmt(r.lost)} | {r.mesh_resolution} |")
    lines.append("")
    worst = main.se.max()
    lines.append(f"Largest standard error: {worst:.5f} (binomial), {main.se_chunks.max():.5f} (chunk scatter); "
                 f"limit {max_se}: {'all below' if worst < max_se else 'EXCEEDED'}.")
    lines.append(f"Mean |ours - Heitz| = {main.diff_heitz.abs().mean():.4f}, max = {main.diff_heitz.abs().max():.4f}; "
                 f"mean |ours - paper| = {main.diff_paper.abs().mean():.4f}, max = {main.diff_paper.abs().max():.4f}.")
    if conv is not None and "delta" in conv:
        a, b = variants[0], variants[-1]
        lines += ["", f"## Mesh convergence ({a} -> {b})", "",
                  f"| surface | alpha | theta | q | ours {a} | ours {b} | delta | se(delta) | z | mesh {a} | mesh {b} |",
                  "|---|---|---|---|---|---|---|---|---|---|---|"]
        for _, r in conv.iterrows():
            lines.append(f"| {r.surface} | {r.alpha} | {r.theta_rad:g} | {r.quantity} | {fmt(r[f'ours_{a}'])} | {fmt(r[f'ours_{b}'])} "
                         f"| {r.delta:+.4f} | {r.se_delta:.4f} | {r.z_delta:+.1f} | {r[f'mesh_{a}']} | {r[f'mesh_{b}']} |")
        n_bad = int((~conv.converged).sum())
        lines.append("")
        lines.append(f"{len(conv) - n_bad} of {len(conv)} values agree between the two meshes within 3 standard errors "
                     f"(max |delta| = {conv.delta.abs().max():.4f}).")
    return "\n".join(lines) + "\n"


def figure(df, main_variant, variants, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = {"Rs": "tab:blue", "Rm": "tab:orange", "Ts": "tab:green", "Tm": "tab:red"}
    fig, axes = plt.subplots(2, 1, figsize=(12, 8))
    for ax, surface in zip(axes, ("dielectric", "mirror")):
        sub = df[(df.surface == surface)]
        entries = sub[["alpha", "theta_rad"]].drop_duplicates().reset_index(drop=True)
        xpos = {(r.alpha, r.theta_rad): i for i, r in entries.iterrows()}
        quants = [q for q in ("Rs", "Rm", "Ts", "Tm") if q in set(sub.quantity)]
        width = 0.8 / max(len(quants), 1)
        for qi, q in enumerate(quants):
            for v in variants:
                part = sub[(sub.quantity == q) & (sub.mesh_variant == v)]
                x = np.array([xpos[(a, t)] for a, t in zip(part.alpha, part.theta_rad)]) + (qi - (len(quants) - 1) / 2) * width
                main = v == main_variant
                ax.errorbar(x + (0 if main else 0.08), part.diff_heitz, yerr=2 * part.se, fmt="o" if main else ".",
                            color=colours[q], alpha=1.0 if main else 0.45, ms=5 if main else 4,
                            label=f"{q} ours-Heitz" + ("" if main else f" ({v})"))
                if main:
                    ax.plot(x, part.diff_paper, "x", color=colours[q], ms=6, label=f"{q} ours-paper")
        ax.axhline(0, color="k", lw=0.8)
        ax.set_xticks(range(len(entries)))
        ax.set_xticklabels([f"a={r.alpha}\nt={r.theta_rad:g}" for _, r in entries.iterrows()], fontsize=8)
        ax.set_ylabel("difference")
        ax.set_title(f"{surface}: ours - Heitz (dots, +-2 SE; faint: other mesh) and ours - paper (x)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=4)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(sm):
    reference = pd.read_csv(sm.input.reference, dtype={"alpha": str, "theta_rad": str})
    entries = sm.params.entries
    variants = list(sm.params.variants)
    df = ours_rows(list(sm.input.chunks), variants, entries, int(sm.params.chunks), reference)
    main_df = df[df.mesh_variant == sm.params.main_variant].reset_index(drop=True)
    main_df["se_ok"] = main_df.se < sm.params.max_se
    cols = ["surface", "alpha", "theta_rad", "quantity", "ours", "se", "se_chunks", "heitz", "paper",
            "diff_heitz", "diff_paper", "z_heitz", "se_ok", "total", "lost", "mesh_factor", "mesh_resolution",
            "mesh_size", "photons", "n_hit", "chunks", "bounce_capped", "absorbed"]
    main_df[cols].to_csv(sm.output.csv, index=False, float_format="%.6g")
    conv = convergence(df, variants)
    conv.to_csv(sm.output.convergence, index=False, float_format="%.6g")
    Path(sm.output.md).write_text(markdown(main_df, conv, variants, sm.params.main_variant, sm.params.max_se))
    figure(df, sm.params.main_variant, variants, sm.output.figure)
    return main_df


if "snakemake" in globals():
    sm = snakemake  # noqa: F821
    with open(sm.log[0], "w") as log:
        sys.stdout = log
        out = main(sm)
        print(out.to_string())
