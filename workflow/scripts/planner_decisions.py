"""The planner's decisions for every campaign scene at every campaign angle and tolerance
(rule planner_decisions): exact skips, which runs may skip polarisation, which model decided,
and on what bound; beside each, the campaign's brute-force interval of the same quantity (max ADM,
MDM for conductors) and whether a skip is contradicted by it (``wrong_skip``: the campaign's lower
end lies above the tolerance)."""

import sys
from pathlib import Path

import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
import wfcommon  # noqa: E402

sm = snakemake  # noqa: F821  (injected by Snakemake)
campaign = pd.read_csv(sm.input.campaign)
campaign = {(f"sim{int(r.sim):02d}", float(r.theta_deg)): r for r in campaign.itertuples()}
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
            "discrepancy": p.get("discrepancy"),
        })
        row, c = rows[-1], campaign.get((record["scene"], float(d["theta_deg"])))
        q = row["fast_quantity"] or ("mdm" if c is not None and isinstance(c.mdm_status, str) else "adm")
        if c is not None:
            name = "max_mdm" if q == "mdm" else "max_adm"
            row.update(campaign_quantity=q, campaign_value=getattr(c, name), campaign_low=getattr(c, f"{q}_low"),
                       campaign_high=getattr(c, f"{q}_high"), campaign_status=getattr(c, f"{q}_status"))
        row["wrong_skip"] = bool(row["decision"] == "skip polarisation" and c is not None
                                 and row["campaign_low"] > row["tolerance"])
df = pd.DataFrame(rows)
df.to_csv(sm.output.csv, index=False)
counts = (df.groupby(["tolerance", "decided_by", "decision"], dropna=False).size().rename("runs").reset_index()
          if len(df) else df)
wrong = df[df["wrong_skip"]] if len(df) else df
verdict = (f"Skips contradicted by the campaign's brute force (its 95 % lower end above the tolerance): "
           f"**{len(wrong)}** of {int((df['decision'] == 'skip polarisation').sum()) if len(df) else 0} skips"
           + ("" if not len(wrong) else ": " + ", ".join(f"{r.scene} at {r.theta_deg:g} deg, tolerance {r.tolerance:g}"
                                                        for r in wrong.itertuples())) + ".\n\n")
text = (verdict + "Decisions per tolerance, deciding model and outcome:\n\n" + counts.to_markdown(index=False) + "\n\n"
        + df.drop(columns=["layers", "exact_skips"]).to_markdown(index=False, floatfmt=".4g") + "\n")
wfcommon.write_text_atomic(sm.output.md, text)
