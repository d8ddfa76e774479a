"""The realisation study as one Markdown table (rule realisation_table)."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import wfcommon  # noqa: E402

sm = snakemake  # noqa: F821  (injected by Snakemake)
studies = [wfcommon.read_json(p) for p in sm.input]
lines = ["# Does the surface realisation matter for ADM?", "",
         "The same entry on independent heightfield realisations (mesh seeds), same photons and photon seeds; "
         "max over the 5 % lobe with its 95 % interval, in %.", "",
         "| scene | θ | mesh seed | photons | max ADM [95 %] | max MDM [95 %] |", "|---|---|---|---|---|---|"]


def iv(e):
    return f"{100 * e['value']:.2f} [{100 * e['low']:.2f}, {100 * e['high']:.2f}]" if e else ""


for s in studies:
    for r in s["realisations"]:
        lines.append(f"| {s['scene']} | {s['theta_deg']:g} | {r['mesh_seed']} | {r['photons']:.3g} | {iv(r.get('adm'))} "
                     f"| {iv(r.get('mdm'))} |")
lines += [""] + [f"- {s['scene']}: the realisations' intervals overlap pairwise: "
                 + ", ".join(f"{q.upper()} {'yes' if v else '**no**'}" for q, v in s["intervals_overlap"].items())
                 for s in studies]
wfcommon.write_text_atomic(sm.output.md, "\n".join(lines) + "\n")
with open(sm.log[0], "w") as log:
    print("\n".join(lines), file=log)
