"""Closing note and overview of the virtual-ellipsometer campaign (rule ellipsometry_summary).

* ``overview.png``: sandpaper vs Beckmann gold, DOLP (top) and AOP (bottom) vs exit angle at each
  incidence angle, for the inputs linear 0 deg (s), linear 45 deg and left circular.
* ``ellipsometry_note.md``: the instrument, the surfaces, photon-accounting and leak counters of
  every run, AOP/DOLP at the specular direction and +-10 deg from it, the sensitivity to the
  detector acceptance, a description of the curves computed from these numbers, and either the
  agreement with the user's measured data or the statement that no measured data ships.
* ``agreement.csv``: per (surface, incidence, input, acceptance) agreement metrics
  (simcore.ellipsometry.instrument.compare); only a header when no measured data was supplied.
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

from simcore.ellipsometry.instrument import INPUT_LABELS, aop_branch, compare, read_measured_csv  # noqa: E402

TITLES = {"sandpaper_p1200": "sandpaper (P1200, gold)", "gold_a0.3": "Beckmann gold, α = 0.3"}
AGREEMENT_COLUMNS = ["surface", "theta_in_deg", "input", "acceptance_deg", "n", "aop_rms_deg", "aop_mean_deg",
                     "aop_paper_rms_deg", "dolp_rms", "dolp_mean", "aop_chi2_per_point", "dolp_chi2_per_point"]


def sel(t, surface, theta, name, acc, order="all"):
    return t[(t.surface == surface) & np.isclose(t.theta_in_deg, theta) & (t.input == name) & (t.order == order)
             & np.isclose(t.acceptance_deg, acc)].sort_values("exit_deg")


def value_at(t, surface, theta, name, acc, exit_deg, key):
    """``(value, se)`` at one exit angle; AOP on the input's continuous branch (as in the figures)."""
    r = sel(t, surface, theta, name, acc)
    if r.empty:
        return np.nan, np.nan
    centre = branch_centre(r)
    r = r[np.isclose(r.exit_deg, exit_deg)]
    if r.empty:
        return np.nan, np.nan
    v = float(r[key].iloc[0])
    if key == "aop_deg":
        v = float(aop_branch(v, centre))
    return v, float(r[f"{key}_se"].iloc[0])


def branch_centre(r):
    """Circular mean of the AOP over exit angles, weighted by the polarised intensity."""
    z = np.sum(r.dolp * r.s0 * np.exp(2j * np.radians(r.aop_deg)))
    return 0.5 * np.degrees(np.angle(z))


def overview(t, surfaces, thetas, acc, out_path):
    fig, axes = plt.subplots(2, len(thetas), figsize=(5.2 * len(thetas), 7.5), constrained_layout=True, squeeze=False)
    styles = {surfaces[0]: "-", surfaces[-1]: "--"}
    colours = {"lin0": "tab:blue", "lin45": "tab:orange", "lcp": "tab:purple"}
    for c, theta in enumerate(thetas):
        for s in surfaces:
            for name, col in colours.items():
                r = sel(t, s, theta, name, acc)
                if r.empty:
                    continue
                lab = f"{TITLES.get(s, s)}: {INPUT_LABELS[name]}"
                axes[0, c].plot(r.exit_deg, r.dolp, styles.get(s, "-"), color=col, label=lab)
                centre = branch_centre(r)
                axes[1, c].plot(r.exit_deg, aop_branch(r.aop_deg.to_numpy(), centre), styles.get(s, "-"), color=col, label=lab)
        for ax in axes[:, c]:
            ax.axvline(theta, color="0.6", lw=0.8)
            ax.grid(alpha=0.3)
            ax.set_xlabel("exit angle θ_o (deg)")
        axes[0, c].set_title(f"incidence {theta:g}°")
        axes[0, c].set_ylim(0, 1.02)
        axes[1, c].set_ylim(-100, 100)
    axes[0, 0].set_ylabel("DOLP")
    axes[1, 0].set_ylabel("AOP (deg)")
    axes[0, 0].legend(fontsize=7, loc="lower left")
    fig.suptitle(f"virtual ellipsometer, 670 nm, detector acceptance {acc:g}° half-angle: solid = sandpaper, dashed = Beckmann gold", fontsize=10)
    wfcommon.save_figure(fig, out_path, dpi=100)


def fmt(v, se=None, nd=3):
    if not np.isfinite(v):
        return "-"
    return f"{v:.{nd}f}" if se is None or not np.isfinite(se) else f"{v:.{nd}f} ± {se:.{nd}f}"


def flat_gold(theta_deg, wavelength_nm=670.0):
    """AOP/DOLP of each input after specular reflection off flat gold (Fresnel, psps frame)."""
    from simcore.ellipsometry.instrument import INPUT_STATES, aop_deg, dolp
    from simcore.materials import metal_index
    from simcore.optics.mueller import fresnel_mueller_matrix, mueller_reflect

    m = fresnel_mueller_matrix(mueller_reflect(np.array([np.cos(np.radians(theta_deg))]), np.array([metal_index("gold", wavelength_nm)])))[0]
    out = {}
    for name, s_in in INPUT_STATES.items():
        s_out = m @ s_in
        out[name] = (float(aop_deg(s_out[1], s_out[2])), float(dolp(s_out[0], s_out[1], s_out[2])))
    return out


LINEAR = ("lin0", "lin45", "lin90", "lin135")


def principal_angle_deg(wavelength_nm=670.0):
    """Gold's principal angle (r_s, r_p 90 deg out of phase: C = 2 Re(r_s r_p*) = 0)."""
    from simcore.materials import metal_index
    from simcore.optics.mueller import mueller_reflect

    th = np.linspace(0.0, 89.9, 8991)
    c = mueller_reflect(np.cos(np.radians(th))[:, None], np.full((len(th), 1), metal_index("gold", wavelength_nm)))[2][:, 0]
    return float(th[np.argmin(np.abs(c))])


def mean_se(pairs):
    v = np.array([p[0] for p in pairs])
    e = np.array([p[1] for p in pairs])
    return float(np.nanmean(v)), float(np.sqrt(np.nansum(e ** 2)) / max(np.isfinite(v).sum(), 1))


def describe(t, summaries, surfaces, thetas, acc, wavelength_nm):
    """Sentences about the curves, computed from the numbers (no claims the numbers do not carry)."""
    lines = []
    for s in surfaces:
        lines.append(f"**{TITLES.get(s, s)}**")
        lines.append("")
        for theta in thetas:
            sm = summaries.get((s, theta), {})
            e = sm.get("energy", {}).get("pol", {})
            r = e.get("R_single", 0.0) + e.get("R_multi", 0.0)
            spec = mean_se([value_at(t, s, theta, n, acc, theta, "dolp") for n in LINEAR])
            off = mean_se([value_at(t, s, theta, n, acc, theta + dx, "dolp") for n in LINEAR for dx in (-10, 10)])
            circ = mean_se([value_at(t, s, theta, n, acc, theta, "dolp") for n in ("lcp", "rcp")])
            ref = flat_gold(theta, wavelength_nm)
            contrast = spec[0] - off[0]
            c_se = float(np.hypot(spec[1], off[1]))
            peak = ("a specular peak of polarisation" if contrast > 3 * c_se and contrast > 0.05
                    else "no significant peak at the specular direction")
            # AOP of the linear inputs where the light is clearly polarised: distance from the flat-gold value
            devs = []
            for n in LINEAR:
                rr = sel(t, s, theta, n, acc)
                ok = (rr.dolp > 0.2) & (rr.aop_deg_se < 5)
                if ok.any():
                    devs.append(np.nanmax(np.abs(aop_branch(rr.aop_deg[ok].to_numpy() - ref[n][0], 0.0))))
            dev = f"{max(devs):.1f}°" if devs else "-"
            lines.append(
                f"- θ_i = {theta:g}°: reflectance {r:.3f}, {e.get('R_multi', 0.0) / max(r, 1e-12):.0%} of it multiply scattered. "
                f"Linear inputs: DOLP {spec[0]:.2f} ± {spec[1]:.2f} at the specular direction, {off[0]:.2f} ± {off[1]:.2f} at ±10° "
                f"({peak}); flat gold would give {np.mean([ref[n][1] for n in LINEAR]):.2f}. Their AOP stays within {dev} of the "
                f"flat-gold values ({', '.join(f'{ref[n][0]:.1f}°' for n in LINEAR)} for 0°/45°/90°/135°) wherever DOLP > 0.2. "
                f"Circular inputs: DOLP {circ[0]:.2f} ± {circ[1]:.2f} at the specular direction (flat gold: {ref['lcp'][1]:.2f}), "
                f"AOP {value_at(t, s, theta, 'lcp', acc, theta, 'aop_deg')[0]:.1f}° (left) and "
                f"{value_at(t, s, theta, 'rcp', acc, theta, 'aop_deg')[0]:.1f}° (right).")
        lines.append("")
    # sandpaper vs gold, side by side
    if len(surfaces) >= 2:
        a, b = surfaces[0], surfaces[1]
        ratios = []
        for theta in thetas:
            da = mean_se([value_at(t, a, theta, n, acc, theta + dx, "dolp") for n in LINEAR for dx in (-10, 0, 10)])[0]
            db = mean_se([value_at(t, b, theta, n, acc, theta + dx, "dolp") for n in LINEAR for dx in (-10, 0, 10)])[0]
            ratios.append(f"{da:.2f} vs {db:.2f} at {theta:g}°")
        lines.append(f"Mean DOLP of the linear inputs over the specular direction and ±10°, {TITLES.get(a, a)} vs "
                     f"{TITLES.get(b, b)}: " + ", ".join(ratios) + ".")
        lines.append("")
    lines.append(
        "How to read them: one reflection off a smooth gold facet keeps a fully polarised beam fully polarised "
        "(the dotted single-scattering curves of linear inputs sit near DOLP 1), but it rotates and retards it according "
        "to the facet's tilt; a detector cone sums many facets and paths incoherently, and multiply scattered light has "
        "seen several such rotations, so DOLP falls where multiple scattering and widely spread facet tilts dominate. "
        "Gold's retardance (the phase between r_s and r_p) makes linear 45°/135° inputs elliptical (DOLP < 1, more so "
        "at oblique angles) and turns circular inputs partly linear (DOLP > 0, growing with the angle), with AOP near "
        "∓45° because this frame's p axis follows the beam (r_p ≈ −r_s near normal incidence mirrors 45° into −45°, "
        f"and this holds up to gold's principal angle, {principal_angle_deg(wavelength_nm):.1f}° at {wavelength_nm:g} nm, "
        "where r_s and r_p are 90° out of phase and 45° light leaves circular). "
        "s and p inputs keep AOP 0°/90°: the statistically isotropic surfaces are mirror-symmetric about the plane of "
        "incidence. Measured data would be needed to say whether the sandpaper model is right; none ships.")
    return lines


def acceptance_sensitivity(t, surfaces, thetas, accs):
    out = ["| surface | θ_i | " + " | ".join(f"DOLP linear, {a:g}°" for a in accs) + " | "
           + " | ".join(f"DOLP circular, {a:g}°" for a in accs) + " |",
           "|---|---|" + "---|" * (2 * len(accs))]
    for s in surfaces:
        for theta in thetas:
            lin = [mean_se([value_at(t, s, theta, n, a, theta, "dolp") for n in LINEAR]) for a in accs]
            circ = [mean_se([value_at(t, s, theta, n, a, theta, "dolp") for n in ("lcp", "rcp")]) for a in accs]
            out.append(f"| {s} | {theta:g} | " + " | ".join(fmt(v, e, 2) for v, e in lin) + " | "
                       + " | ".join(fmt(v, e, 2) for v, e in circ) + " |")
    return out


def note(t, summaries, mesh, surfaces, thetas, settings, preset, measured_path, agreement):
    acc = float(settings["acceptance_deg"][0])
    out = ["# Virtual ellipsometry: procedural sandpaper vs Beckmann gold", ""]
    out.append(f"Preset `{preset}`. Instrument (simcore/ellipsometry/instrument.py): {settings['wavelength_nm']:g} nm; six inputs "
               "(linear 0°, 45°, 90°, 135°, left circular s3 = +1, right circular s3 = −1, in the incident beam's psps frame, "
               "0° = s); analyser at 0°, 45°, 90°, 135° (from s towards p) in the exit beam's psps frame; exit angles in the "
               f"plane of incidence from θ_i − {settings['exit_half_range_deg']:g}° to θ_i + {settings['exit_half_range_deg']:g}° in "
               f"{settings['exit_step_deg']:g}° steps; detector cones of {', '.join(f'{a:g}°' for a in settings['acceptance_deg'])} "
               f"half-angle (figures: {acc:g}°). One Mueller simulation per surface and incidence angle serves all six inputs. "
               "AOP = ½·atan2(S2, S1), DOLP = √(S1² + S2²)/S0 from the four analyser readings (the paper's printed AOP, "
               "180·atan(|S2/S1|)/(2π), is the column `aop_paper_deg` of the tables).")
    out.append("")
    out.append("## Measured data")
    out.append("")
    if measured_path is None:
        out.append("**No measured ellipsometer data ships with this project.** The paper's measurements of its gold-coated "
                   "1200-grit sandpaper (Accurion Nanofilm EP3) are not public, so the figures show simulations only and no "
                   "agreement is claimed. To compare, write the measurements as a CSV in the format of "
                   "`reference_data/ellipsometer_format.md` and pass it as `ellipsometry.measured`, through "
                   "`$SIMCORE_ELLIPSOMETER_DATA`, or as `reference_data/ellipsometer_measured.csv`; the figures then overlay "
                   "it and this section gives the agreement.")
    elif agreement is None or agreement.empty:
        out.append(f"Measured data `{measured_path}` was supplied, but none of its rows matches a simulated surface, "
                   "incidence angle and exit-angle range (check the `surface` and `theta_in_deg` columns).")
    else:
        out.append(f"Measured data: `{measured_path}`. Agreement per input (simulation interpolated onto the measured exit "
                   "angles; AOP differences modulo 180°; χ²/point only where the file gives uncertainties):")
        out.append("")
        out.append("| surface | θ_i | input | acceptance | n | AOP RMS (°) | AOP mean (°) | paper-AOP RMS (°) | DOLP RMS | DOLP mean | χ²/pt AOP | χ²/pt DOLP |")
        out.append("|---|---|---|---|---|---|---|---|---|---|---|---|")
        for _, r in agreement.iterrows():
            out.append(f"| {r.surface} | {r.theta_in_deg:g} | {r.input} | {r.acceptance_deg:g} | {r.n} | {r.aop_rms_deg:.2f} | "
                       f"{r.aop_mean_deg:+.2f} | {r.aop_paper_rms_deg:.2f} | {r.dolp_rms:.3f} | {r.dolp_mean:+.3f} | "
                       f"{fmt(r.aop_chi2_per_point, nd=2)} | {fmt(r.dolp_chi2_per_point, nd=2)} |")
    out.append("")
    out.append("## Surfaces")
    out.append("")
    st = mesh["surface_stats"]
    sp = mesh["spec"]
    out.append(f"- **Sandpaper** (configs/sandpaper/p1200.yaml, simcore/surfaces/sandpaper.py): {sp['size_um']:g} µm patch, "
               f"{mesh['crystals']} crystals (realisation 0), grain size (volume-equivalent diameter) median "
               f"{mesh['grain_median_um']:.2f} µm (FEPA P1200 ds50 = 15.3 ± 1.0 µm), 5–95 % "
               f"{mesh['grain_p5_p95_um'][0]:.1f}–{mesh['grain_p5_p95_um'][1]:.1f} µm; covered fraction seen from above "
               f"{st['covered_fraction']:.2f} (closed coat: 90–95 %); height std {st['height_std_um']:.1f} µm; median facet tilt "
               f"{st['tilt_median_deg']:.0f}°; glossy resin backing α = {sp['backing_alpha']:g}; gold (McPeak) everywhere.")
    out.append("- **Beckmann gold** (configs/scenes/ellipsometry_gold_a0.3.yaml): one gold interface, α = 0.3.")
    out.append("")
    out.append("## Runs and photon accounting")
    out.append("")
    out.append("| surface | θ_i | photons | reflected (R) | of which multiple | leaked | side mismatch | lost sideways | absorbed (roulette) | bounce-capped | max bounces |")
    out.append("|---|---|---|---|---|---|---|---|---|---|---|")
    for (s, theta), sm in summaries.items():
        c, d, e = sm["counters"], sm["diagnostics"], sm["energy"].get("pol", {})
        r = e.get("R_single", 0) + e.get("R_multi", 0)
        out.append(f"| {s} | {theta:g} | {sm['photons']:.3g} | {r:.4f} | {e.get('R_multi', 0):.4f} | {c['leaked']} | "
                   f"{d['side_mismatch']} | {c['lost_sideways']} | {c['absorbed']} | {c['bounce_capped']} | {d['max_interactions_seen']} |")
    out.append("")
    out.append("## AOP and DOLP at the specular direction and ±10° from it")
    out.append("")
    out.append(f"Acceptance {acc:g}°; ± one standard error (batch scatter; for the sandpaper it includes the variation between "
               f"{settings['meshes']} surface realisations).")
    out.append("")
    out.append("| surface | θ_i | input | DOLP at θ_i − 10° | DOLP at θ_i | DOLP at θ_i + 10° | AOP at θ_i − 10° | AOP at θ_i | AOP at θ_i + 10° |")
    out.append("|---|---|---|---|---|---|---|---|---|")
    for s in surfaces:
        for theta in thetas:
            for name in INPUT_LABELS:
                vals = [value_at(t, s, theta, name, acc, theta + dx, "dolp") for dx in (-10, 0, 10)]
                aops = [value_at(t, s, theta, name, acc, theta + dx, "aop_deg") for dx in (-10, 0, 10)]
                out.append(f"| {s} | {theta:g} | {name} | " + " | ".join(fmt(v, e) for v, e in vals) + " | "
                           + " | ".join(fmt(v, e, 1) for v, e in aops) + " |")
    out.append("")
    accs = sorted(float(a) for a in settings["acceptance_deg"])
    if len(accs) > 1:
        out.append("## Sensitivity to the detector acceptance")
        out.append("")
        out.append("DOLP at the specular direction (mean over the linear and over the circular inputs) for each "
                   "acceptance half-angle; a narrow cone sees the specular spike of the glossy resin and of flat crystal "
                   "tops undiluted, a wide one averages it with the diffuse background.")
        out.append("")
        out.extend(acceptance_sensitivity(t, surfaces, thetas, accs))
        out.append("")
    out.append("## What the curves show")
    out.append("")
    out.extend(describe(t, summaries, surfaces, thetas, acc, float(settings["wavelength_nm"])))
    out.append("")
    return "\n".join(out) + "\n"


def main(sm, log):
    tables = pd.concat([pd.read_csv(p) for p in sm.input.tables], ignore_index=True)
    summaries = {}
    for p in sm.input.summaries:
        s = json.loads(Path(p).read_text())
        summaries[(s["surface_name"], float(s["theta_deg"]))] = s
    mesh = json.loads(Path(sm.input.mesh).read_text())
    thetas = [float(x) for x in sm.params.thetas]
    surfaces = list(sm.params.surfaces)
    settings = sm.params.settings
    acc = float(settings["acceptance_deg"][0])
    overview(tables, surfaces, thetas, acc, sm.output.overview)
    measured_path = list(sm.input.measured)[0] if len(sm.input.measured) else None
    agreement = None
    if measured_path:
        measured = read_measured_csv(measured_path)
        parts = []
        for s in surfaces:
            pts, summ = compare(tables[tables.surface == s], measured[measured.surface == s])
            if not summ.empty:
                summ.insert(0, "surface", s)
                parts.append(summ)
        agreement = pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(columns=AGREEMENT_COLUMNS)
    (agreement if agreement is not None else pd.DataFrame(columns=AGREEMENT_COLUMNS)).to_csv(sm.output.agreement, index=False)
    text = note(tables, summaries, mesh, surfaces, thetas, settings, sm.params.preset, measured_path, agreement)
    Path(sm.output.note).write_text(text)
    print(text, file=log)


if "snakemake" in globals():
    sm = snakemake  # noqa: F821
    with open(sm.log[0], "w") as log:
        main(sm, log)
