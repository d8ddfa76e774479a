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
with open(sm.log[0], "w") as log:
    wfcommon.write_text_atomic(sm.output.csv, pd.DataFrame(rows).to_csv(index=False))
    print(f"{len(rows)} tables -> {sm.output.csv}", file=log)
