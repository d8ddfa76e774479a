"""The tables of rule pbrdf_table in one CSV (rule pbrdf_summary): per table its size, time,
photons, incidence angles, grid, and its lobe's median and largest standard and interpolation
errors of M00 relative to its largest M00 (at 540 nm, the middle wavelength)."""

import json
import sys
from pathlib import Path

import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
import wfcommon  # noqa: E402

sm = snakemake  # noqa: F821  (injected by Snakemake)
rows = []
for path in sm.input.records:
    rec = json.loads(Path(path).read_text())
    mid = rec["summary"]["per_wavelength"][len(rec["wavelengths_nm"]) // 2]
    rows.append({
        "scene": rec["scene"], "table": rec["table"], "size_mb": rec["size_bytes"] / 1e6,
        "total_s": rec["timing"]["total_s"], "trace_s": rec["timing"]["trace_s"],
        "photons_per_angle": rec["options"]["photons"], "incidence_angles": len(rec["incidence_deg"]),
        "grid": "x".join(str(g) for g in rec["options"]["grid"]), "sensor_resolution": rec["sensor_resolution"],
        "wavelength_nm": rec["wavelengths_nm"][len(rec["wavelengths_nm"]) // 2],
        "m00_max": mid["m00_max"], "se_rel_median": mid["se_rel_median"], "se_rel_max": mid["se_rel_max"],
        "interp_rel_median": mid["interp_rel_median"], "interp_rel_max": mid["interp_rel_max"],
        "undefined_fraction": rec["summary"]["nan_fraction"],
    })


def markdown(df: pd.DataFrame, preset: str, settings: dict, commit: str) -> str:
    """The record: what wrote it, then one row per table and their totals."""
    pct = lambda x: f"{100 * x:.3g}%"  # noqa: E731
    lines = ["# The campaign's measured_polarized tables: time and size", "",
             f"Written by the target `pbrdf` of preset `{preset}` on commit {commit} "
             f"(`pbrdf`: {settings['photons']:,} photons per incidence angle, {settings['incidence_angles']} angles, grid "
             f"{'x'.join(str(g) for g in settings['grid'])}); `{{outdir}}/pbrdf/tables.csv` is the same as CSV. Errors: over "
             f"the lobe (M00 above 5 % of the table's largest) at {df.wavelength_nm.iloc[0]:g} nm, relative to that largest "
             "M00 (docs/pbrdf.md, section 5). The tables themselves are not committed.", "",
             "| scene | size (MB) | total (s) | tracing (s) | largest M00 (sr⁻¹) | SE / max: median, largest "
             "| interp / max: median, largest | undefined nodes |", "|---|---|---|---|---|---|---|---|"]
    for r in df.itertuples():
        lines.append(f"| {r.scene} | {r.size_mb:.1f} | {r.total_s:.0f} | {r.trace_s:.0f} | {r.m00_max:.3g} | "
                     f"{pct(r.se_rel_median)}, {pct(r.se_rel_max)} | {pct(r.interp_rel_median)}, {pct(r.interp_rel_max)} | "
                     f"{pct(r.undefined_fraction)} |")
    lines.append(f"| all | {df.size_mb.sum():.0f} | {df.total_s.sum():.0f} | {df.trace_s.sum():.0f} | | | | |")
    return "\n".join(lines) + "\n"


with open(sm.log[0], "w") as log:
    df = pd.DataFrame(rows)
    wfcommon.write_text_atomic(sm.output.csv, df.to_csv(index=False))
    wfcommon.write_text_atomic(sm.output.md, markdown(df, sm.params.preset, dict(sm.params.pbrdf), wfcommon.git_head()))
    print(f"{len(rows)} tables -> {sm.output.csv}, {sm.output.md}", file=log)
