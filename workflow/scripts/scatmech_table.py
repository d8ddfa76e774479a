"""The SCATMECH comparison table (CSV + Markdown note), the shadowing table and its figure.

Inputs: one ``comparison.json`` per case (simcore.analysis.scatmech_compare.compare_runs).
"""

import json
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import wfcommon  # noqa: E402

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

from simcore.analysis import scatmech_compare as scm  # noqa: E402



def f(x, d=4):
    return "" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{d}f}"


def shadowing_rows(results):
    rows = []
    for res in results:
        for row in res["shadowing"]:
            out = {"case": res["case"]["name"], "theta_i_deg": res["case"]["theta_deg"],
                   "reference": res.get("shadowing_reference", ""), **row}
            for model in ("scatmech_smith", "smith_height_correlated", "smith_separable"):
                if model in row:
                    out[f"{model}_minus_tracer"] = row[model] - row["tracer"]
            rows.append(out)
    return pd.DataFrame(rows)


def markdown(table, shadow, results, preset, settings):
    tol = scm.TOLERANCES
    lines = [
        f"# SCATMECH comparison (preset `{preset}`)",
        "",
        "Single-scattering channel of the simulator vs NIST SCATMECH (pySCATMECH "
        f"{results[0]['scatmech'].get('pyscatmech')}), `Shadowed_Facet_BRDF_Model` with Gaussian slopes "
        "(`sdf.s` = alpha) and `Smith_Shadow_Function` (`w` = alpha/sqrt 2), unpolarised input, Stokes "
        "vectors in SCATMECH's xyxy frame. Lobe = analysis cells where SCATMECH's m00 exceeds "
        f"{settings['lobe_fraction']:g} of its maximum. Simulated image = mean over {settings['meshes']} surface "
        f"realisations (mesh seeds) of {settings['photons']:g} photons each (+1 photon seed on the first mesh); "
        f"sensor {settings['sensor']}^2, metrics on {settings['sensor'] // settings['rebin']}^2 cells, "
        "references averaged over each cell like the tracer's estimate.",
        "",
        "`SE` = standard error of the metric from the scatter between realisations (photon noise and "
        "surface realisation); `floor` = the value the metric takes from that noise alone; `photon` = "
        "the floor from photon noise alone (two photon seeds on one mesh). Pass: "
        + ", ".join(f"{k} <= {v:g}" for k, v in tol.items()) + ".",
        "",
        "| case | material | theta_i | alpha | lambda nm | rel. L2 s0 | SE | floor | photon | RMS s1/s0 | SE | RMS s2/s0 | SE | RMS DOLP | SE | cells | pass |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for _, r in table.iterrows():
        fails = [k for k in tol if not r[f"pass_{k}"]]
        verdict = "pass" if r["pass"] else "FAIL (" + ", ".join(fails) + ")"
        lines.append(
            f"| {r.case} | {r.material} | {r.theta_i_deg:g} | {r.alpha:g} | {r.wavelength_nm:g} | "
            f"{f(r.rel_l2_s0)} | {f(r.rel_l2_s0_se)} | {f(r.rel_l2_s0_floor)} | {f(r.rel_l2_s0_photon_floor)} | "
            f"{f(r.rms_s1)} | {f(r.rms_s1_se)} | {f(r.rms_s2)} | {f(r.rms_s2_se)} | {f(r.rms_dolp)} | {f(r.rms_dolp_se)} | "
            f"{r.lobe_pixels} | {verdict} |")
    lines += [
        "",
        "## Where the s0 difference comes from (same lobe, same metric)",
        "",
        "SCATMECH's Smith shadow function is `S(t) = (1 - erfc(cot t/alpha)/2) / (1 + Lambda(t))` per "
        "direction, applied as `S(t_i) S(t_o)`: compared with the microfacet `G1 = 1/(1 + Lambda)` it carries "
        "the extra factor `1 - erfc(cot t/alpha)/2` (the probability that a facet faces the beam, already "
        "implied by a specular facet), which only matters near grazing. The columns separate it from the rest:",
        "",
        "All columns: relative L2 of s0 over the same lobe (+- SE [noise floor]). `SCATMECH facet x G2` = "
        "SCATMECH's own unshadowed facet Mueller matrices times the height-correlated Beckmann-Smith "
        "G2 = 1/(1 + Lambda(t_i) + Lambda(t_o)) instead of its shadow function; `SCATMECH vs analytic` "
        "compares the two references with each other (no Monte Carlo); the last column is the spread of "
        "single realisations: the unshadowed image of one mesh (its facet normals) vs the Beckmann D.",
        "",
        "| case | vs SCATMECH (Smith) | vs SCATMECH facet x G2 | verdict with G2 | vs analytic Beckmann-Smith (height-corr.) | vs SCATMECH unshadowed | SCATMECH vs analytic (no MC) | one mesh's D vs Beckmann (mean over meshes) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for res, (_, r) in zip(results, table.iterrows()):
        mesh = res.get("mesh_vs_beckmann_unshadowed", {}).get("rel_l2_s0")
        mesh_txt = f(sum(mesh) / len(mesh)) if mesh else ""
        ok = r.get("pass_vs_scatmech_facet_x_g2hc")
        verdict = "" if ok is None or (isinstance(ok, float) and math.isnan(ok)) else ("pass" if ok else "FAIL")
        lines.append(
            f"| {r.case} | {f(r.rel_l2_s0)} +- {f(r.rel_l2_s0_se)} [{f(r.rel_l2_s0_floor)}] | "
            f"{f(r.get('rel_l2_s0_vs_scatmech_facet_x_g2hc'))} +- {f(r.get('rel_l2_s0_vs_scatmech_facet_x_g2hc_se'))} "
            f"[{f(r.get('rel_l2_s0_vs_scatmech_facet_x_g2hc_floor'))}] | {verdict} | "
            f"{f(r.get('rel_l2_s0_vs_smith_hc'))} +- {f(r.get('rel_l2_s0_vs_smith_hc_se'))} | "
            f"{f(r.get('rel_l2_s0_vs_unshadowed'))} | {f(r.get('rel_l2_s0_scatmech_vs_smith_hc'))} | {mesh_txt} |")
    lines += [
        "",
        "## Circular polarisation (s3) from unpolarised light",
        "",
        "Single scattering cannot produce s3 (SCATMECH's m30 = 0; the simulator's single channel is 0 to "
        "rounding). `odd` = sum(sign(phi_o) s3)/sum(s0) over the lobe (s3 is odd under the mirror y -> -y); "
        "`max` = max |s3|/s0 over the lobe; +- = standard error over the realisations. A dielectric's "
        "reflection and refraction coefficients are real below the critical angle (no retardance), so "
        "its s3 can only come from paths with total internal reflection that leave upwards.",
        "",
        "| case | all orders: odd | all: max abs s3/s0 | multiple only: odd | multiple: max abs s3/s0 | single: max abs s3/s0 | multiple-scattering share of s0 in the lobe |",
        "|---|---|---|---|---|---|---|",
    ]
    for res in results:
        s3 = res["s3"]
        lines.append(
            f"| {res['case']['name']} | {s3['all']['odd_s3_over_s0']:.2e} +- {s3['all']['odd_s3_over_s0_se']:.1e} | "
            f"{s3['all']['max_abs_s3_over_s0']:.2e} +- {s3['all']['max_abs_s3_over_s0_se']:.1e} | "
            f"{s3['multi']['odd_s3_over_s0']:.2e} +- {s3['multi']['odd_s3_over_s0_se']:.1e} | "
            f"{s3['multi']['max_abs_s3_over_s0']:.2e} +- {s3['multi']['max_abs_s3_over_s0_se']:.1e} | "
            f"{s3['single']['max_abs_s3_over_s0']:.1e} | {s3['multi_energy_fraction_in_lobe']:.4f} |")
    lines += [
        "",
        "## Shadowing-masking near grazing",
        "",
        "Effective factor G = sum(s0)/sum(unshadowed s0) over exit-angle bands (cells above 1 % of the "
        "unshadowed maximum). Tracer: its single-scattering s0 divided by the unshadowed image of its own "
        "mesh (facet normals; so the realised facet distribution cancels), mean +- SE over realisations. "
        "Models: divided by SCATMECH's unshadowed `Facet_BRDF_Model`.",
        "",
        "| case | theta_o band | cells | tracer (true masking) | SCATMECH Smith | height-corr. Smith | separable Smith | SCATMECH - tracer |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for _, r in shadow.iterrows():
        lines.append(
            f"| {r.case} | {r.band} | {r.n_pixels} | {f(r.tracer, 3)} +- {f(r.tracer_se, 3)} | {f(r.get('scatmech_smith'), 3)} | "
            f"{f(r.get('smith_height_correlated'), 3)} | {f(r.get('smith_separable'), 3)} | {f(r.get('scatmech_smith_minus_tracer'), 3)} |")
    return "\n".join(lines) + "\n"


def shadowing_figure(shadow, out_path):
    cases = list(dict.fromkeys(shadow.case))
    fig, axes = plt.subplots(1, len(cases), figsize=(4.2 * len(cases), 3.8), squeeze=False, constrained_layout=True)
    for ax, case in zip(axes[0], cases):
        d = shadow[(shadow.case == case) & (shadow.band != "all")]
        x = 0.5 * (d.theta_lo + d.theta_hi)
        ax.errorbar(x, d.tracer, yerr=2 * d.tracer_se.fillna(0), fmt="ko", ms=4, label="tracer (own mesh), +-2 SE")
        for col, style, label in (("scatmech_smith", "r-s", "SCATMECH Smith"),
                                  ("smith_height_correlated", "b-^", "Smith height-correlated"),
                                  ("smith_separable", "c--", "Smith separable")):
            if col in d:
                ax.plot(x, d[col], style, ms=3, lw=1, label=label)
        ax.set_title(f"{case} (theta_i = {d.theta_i_deg.iloc[0]:g})", fontsize=9)
        ax.set_xlabel("exit angle theta_o (deg)")
        ax.set_ylabel("effective shadowing-masking G")
        ax.set_xlim(0, 90)
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7, loc="lower left")
    wfcommon.save_figure(fig, out_path, dpi=110)


if "snakemake" in globals():
    sm = snakemake  # noqa: F821
    with open(sm.log[0], "w") as log:
        results = [json.loads(Path(p).read_text()) for p in sm.input.jsons]
        table = pd.DataFrame([scm.table_row(r) for r in results])
        shadow = shadowing_rows(results)
        with wfcommon.atomic_output(sm.output.csv) as tmp:
            table.to_csv(tmp, index=False)
        with wfcommon.atomic_output(sm.output.shadowing_csv) as tmp:
            shadow.to_csv(tmp, index=False)
        wfcommon.write_text_atomic(sm.output.md, markdown(table, shadow, results, sm.params.preset, dict(sm.params.settings)))
        shadowing_figure(shadow, sm.output.shadowing_png)
        print(table.to_string(), file=log)
