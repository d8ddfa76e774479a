"""AOP and DOLP versus exit angle for the six canonical inputs (paper Figs. 7-9 layout).

Top row (a): AOP = 1/2 atan2(S2, S1) in degrees, in the ellipsometer frame (psps in the plane of
incidence; 0 deg = s, positive towards p), drawn on a continuous branch per input.  Bottom row
(b): DOLP = sqrt(S1^2 + S2^2)/S0.  Columns: inputs linear 0/45/90/135 deg, left/right circular.
Solid: all scattering orders at the main detector acceptance, band +-1 standard error (batch
scatter: photons and, for the sandpaper, surface realisations); dashed: the other acceptances;
dotted: single scattering only.  Black points: measured data, when a file was supplied.
"""

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import wfcommon  # noqa: E402

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from simcore.ellipsometry.instrument import INPUT_LABELS, INPUT_STATES, aop_branch, read_measured_csv  # noqa: E402

SURFACE_TITLES = {
    "sandpaper_p1200": "procedural gold-coated P1200 sandpaper",
    "gold_a0.3": "Beckmann gold surface, alpha = 0.3",
}


def branch_centre(aop, weight):
    z = np.sum(weight * np.exp(2j * np.radians(aop)))
    return 0.5 * np.degrees(np.angle(z)) if abs(z) > 0 else 0.0


def make_figure(table: pd.DataFrame, summary: dict, surface: str, acceptance: float, out_path, measured=None):
    theta = float(summary["theta_deg"])
    accs = sorted(table["acceptance_deg"].unique())
    fig, axes = plt.subplots(2, 6, figsize=(19, 7.2), constrained_layout=True, sharex=True)
    colours = plt.get_cmap("tab10")
    for i, name in enumerate(INPUT_STATES):
        main = table[(table.input == name) & (table.order == "all") & np.isclose(table.acceptance_deg, acceptance)].sort_values("exit_deg")
        x = main.exit_deg.to_numpy()
        centre = branch_centre(main.aop_deg.to_numpy(), (main.dolp * main.s0).to_numpy())
        ax_a, ax_d = axes[0, i], axes[1, i]
        a = aop_branch(main.aop_deg.to_numpy(), centre)
        ax_a.plot(x, a, "-", color=colours(i), lw=1.8, label=f"all orders, {acceptance:g}°")
        ax_a.fill_between(x, a - main.aop_deg_se, a + main.aop_deg_se, color=colours(i), alpha=0.25, lw=0)
        d = main.dolp.to_numpy()
        ax_d.plot(x, d, "-", color=colours(i), lw=1.8, label=f"all orders, {acceptance:g}°")
        ax_d.fill_between(x, d - main.dolp_se, d + main.dolp_se, color=colours(i), alpha=0.25, lw=0)
        for acc in accs:
            if np.isclose(acc, acceptance):
                continue
            o = table[(table.input == name) & (table.order == "all") & np.isclose(table.acceptance_deg, acc)].sort_values("exit_deg")
            ax_a.plot(o.exit_deg, aop_branch(o.aop_deg.to_numpy(), centre), "--", color=colours(i), lw=0.8, label=f"acceptance {acc:g}°")
            ax_d.plot(o.exit_deg, o.dolp, "--", color=colours(i), lw=0.8, label=f"acceptance {acc:g}°")
        single = table[(table.input == name) & (table.order == "single") & np.isclose(table.acceptance_deg, acceptance)].sort_values("exit_deg")
        ax_a.plot(single.exit_deg, aop_branch(single.aop_deg.to_numpy(), centre), ":", color="0.35", lw=1.0, label="single scattering")
        ax_d.plot(single.exit_deg, single.dolp, ":", color="0.35", lw=1.0, label="single scattering")
        if measured is not None and len(measured):
            m = measured[(measured.input == name) & np.isclose(measured.theta_in_deg, theta)]
            if len(m):
                ax_a.errorbar(m.exit_deg, aop_branch(m.aop_deg.to_numpy(), centre), yerr=m.get("aop_deg_se"), fmt="o", color="k", ms=3.5, label="measured")
                ax_d.errorbar(m.exit_deg, m.dolp, yerr=m.get("dolp_se"), fmt="o", color="k", ms=3.5, label="measured")
        lo, hi = np.nanmin(a - main.aop_deg_se), np.nanmax(a + main.aop_deg_se)
        mid, half = 0.5 * (lo + hi), max(0.5 * (hi - lo) * 1.25, 5.0)
        ax_a.set_ylim(mid - half, mid + half)
        ax_d.set_ylim(0.0, 1.02)
        for ax in (ax_a, ax_d):
            ax.axvline(theta, color="0.6", lw=0.8)
            ax.grid(alpha=0.3)
        ax_a.set_title(INPUT_LABELS[name], fontsize=10)
        ax_d.set_xlabel("exit angle θ_o (deg)")
        if i == 0:
            ax_a.set_ylabel("(a) AOP (deg)")
            ax_d.set_ylabel("(b) DOLP")
            ax_d.legend(fontsize=7, loc="lower left")
    c = summary["counters"]
    leaks = c["leaked"] + summary["diagnostics"]["side_mismatch"]
    e = summary["energy"].get("pol", {})
    title = (f"{SURFACE_TITLES.get(surface, surface)}: incidence {theta:g}°, {summary['instrument']['wavelength_nm']:g} nm, "
             f"one Mueller simulation of {summary['photons']:.3g} photons for all six inputs; "
             f"reflectance R = {e.get('R_single', 0) + e.get('R_multi', 0):.3f} "
             f"(multiple scattering {e.get('R_multi', 0):.3f}); leaked {leaks}"
             + ("" if measured is not None and len(measured) else "; no measured data supplied"))
    fig.suptitle(title, fontsize=10)
    wfcommon.save_figure(fig, out_path, dpi=100)


def load_measured(paths, surface):
    if not paths:
        return None
    m = read_measured_csv(paths[0])
    return m[m.surface == surface]


if "snakemake" in globals():
    sm = snakemake  # noqa: F821
    with open(sm.log[0], "w") as log:
        table = pd.read_csv(sm.input.table)
        summary = json.loads(Path(sm.input.summary).read_text())
        measured = load_measured(list(sm.input.measured), sm.params.surface)
        make_figure(table, summary, sm.params.surface, float(sm.params.acceptance), sm.output[0], measured)
        print(f"wrote {sm.output[0]} (measured rows: {0 if measured is None else len(measured)})", file=log)
