"""The planner's decisions for every campaign scene at every campaign angle and tolerance
(rule planner_decisions): exact skips, which runs may skip polarisation, which model decided,
and on what bound."""

import sys
from pathlib import Path

import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
import wfcommon  # noqa: E402

sm = snakemake  # noqa: F821  (injected by Snakemake)
rows = []
for path in sm.input.decisions:
    record = wfcommon.read_json(path)
    for d in record["decisions"]:
        plan, p = d["plan"], d["plan"].get("pilot") or {}
        fast, brute, bound = p.get("fast") or {}, p.get("brute_force") or {}, p.get("bound") or {}
        rows.append({
            "scene": record["scene"], "theta_deg": d["theta_deg"], "tolerance": d["tolerance"],
            "layers": "; ".join(plan["simulated"][0].split(": ", 1)[1:]),
            "traced_channels": plan["traced_channels"], "wavelengths": len(plan["wavelengths_nm"]),
            "exact_skips": ", ".join(s["effect"] for s in plan["skipped"] if s["exact"]),
            "decision": p.get("decision"), "decided_by": p.get("decided_by"),
            "bound_on": bound.get("quantity"), "bound_end": bound.get("end"), "bound": bound.get("value"),
            "fast_quantity": fast.get("quantity"), "fast_value": fast.get("value"), "fast_low": fast.get("low"),
            "fast_high": fast.get("high"), "fast_photons": fast.get("photons"), "fast_cpu_s": fast.get("cpu_s"), "fast_wall_s": fast.get("wall_s"),
            "fast_error": fast.get("error"),
            "brute_max_dm": brute.get("max_dm"), "brute_noise_floor": brute.get("noise_floor"),
            "brute_photons": brute.get("photons"), "brute_wall_s": brute.get("wall_s"), "wall_s": d["wall_s"],
        })
df = pd.DataFrame(rows)
df.to_csv(sm.output.csv, index=False)
counts = (df.groupby(["tolerance", "decided_by", "decision"], dropna=False).size().rename("runs").reset_index()
          if len(df) else df)
text = ("Decisions per tolerance, deciding model and outcome:\n\n" + counts.to_markdown(index=False) + "\n\n"
        + df.drop(columns=["layers", "exact_skips"]).to_markdown(index=False, floatfmt=".4g") + "\n")
wfcommon.write_text_atomic(sm.output.md, text)
