"""Does the Smith walk give the heightfield campaign's max ADM / MDM, entry by entry? (prints a table; not a test)

    python studies/smith_vs_heightfield.py [--photons 1048576] [--table reports/summary_by_angle.csv]
        [--sims sim01,sim07] [--heightfield-photons 0] [--csv OUT]

For every entry of a campaign table (default: reports/summary_by_angle.csv, the heightfield
model's answers), runs ``--model smith`` with the campaign's chunking (one worker, paired,
``--batch-images``) and answers the same question with the same machinery
(:func:`simcore.analysis.answer.entry_answer`: headline polar cells, the 5 % lobe, 95 %
simultaneous intervals); prints both with their intervals, the energy split (R, T) of the
Smith run and, with ``--heightfield-photons N``, of a heightfield run of N photons, the
photon-tracing wall time of each (the heightfield's over its campaign photons), and Spearman's
rank correlation of the max ADM over the entries.  ``--photons`` must give at least 8 chunks
(8 x 65536) for the batch intervals.
"""

from __future__ import annotations

import argparse
import csv
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from simcore.analysis.answer import CellSpec, Targets, entry_answer
from simcore.run import RunOptions, run_scene
from simcore.scene import load_scene

ROOT = Path(__file__).resolve().parents[1]


def spearman(a, b) -> float:
    ra, rb = (np.argsort(np.argsort(x)).astype(float) for x in (a, b))
    return float(np.corrcoef(ra, rb)[0, 1])


def smith_entry(scene_name: str, theta_deg: float, photons: int, seed: int) -> dict:
    scene = load_scene(ROOT / "configs" / "scenes" / f"{scene_name}.yaml")
    with tempfile.TemporaryDirectory() as tmp:
        s = run_scene(scene, RunOptions(theta_deg=theta_deg, photons=photons, seed=seed, workers=1, model="smith",
                                        batch_images=True, polarisation="both"), tmp)
        ans = entry_answer([tmp], s, Targets(), [0.05], [CellSpec()], 0.05)
    lobe = ans["grids"]["polar"]["lobes"]["0.05"]
    return {"adm": lobe["adm"], "mdm": lobe.get("mdm"), "cpu_s": s["timing"]["photon_trace_s"]} | energy_split(s)


def energy_split(summary: dict) -> dict:
    """Total reflected and transmitted energy of a run (polarised, mean over wavelengths)."""
    e = summary["energy"]["pol"]
    return {"R": float(np.mean(np.add(e["R_single"], e["R_multi"]))), "T": float(np.mean(np.add(e["T_single"], e["T_multi"])))}


def heightfield_energy(scene_name: str, theta_deg: float, photons: int, seed: int) -> dict:
    scene = load_scene(ROOT / "configs" / "scenes" / f"{scene_name}.yaml")
    return energy_split(run_scene(scene, RunOptions(theta_deg=theta_deg, photons=photons, seed=seed, workers=1)))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--photons", type=int, default=1 << 20)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--table", default=str(ROOT / "reports" / "summary_by_angle.csv"))
    ap.add_argument("--sims", default="", help="only these scenes (comma separated)")
    ap.add_argument("--csv", help="also write the table here")
    ap.add_argument("--heightfield-photons", type=int, default=0,
                    help="also run the heightfield tracer with this many photons per entry for its energy split (0: no)")
    args = ap.parse_args()
    with open(args.table) as f:
        rows = [r for r in csv.DictReader(f) if not args.sims or r["scene"] in args.sims.split(",")]
    header = ("scene", "theta_deg", "hf_adm", "hf_low", "hf_high", "hf_cpu_s", "smith_adm", "smith_low", "smith_high",
              "smith_mdm", "smith_mdm_low", "smith_mdm_high", "hf_mdm", "smith_cpu_s", "smith_R", "smith_T", "hf_photons", "hf_R", "hf_T")
    out = []
    print(f"{'scene':6s} {'theta':>5s} {'heightfield max ADM [95 %]':>30s} {'smith max ADM [95 %]':>30s} "
          f"{'hf cpu s':>8s} {'hf photons':>10s} {'smith cpu s':>11s} {'smith R':>8s} {'smith T':>8s} {'hf R':>8s} {'hf T':>8s}")
    for r in rows:
        sm = smith_entry(r["scene"], float(r["theta_deg"]), args.photons, args.seed)
        hf = (heightfield_energy(r["scene"], float(r["theta_deg"]), args.heightfield_photons, args.seed)
              if args.heightfield_photons else {"R": np.nan, "T": np.nan})
        a, m = sm["adm"], sm["mdm"] or {}
        row = (r["scene"], float(r["theta_deg"]), float(r["max_adm"]), float(r["adm_low"]), float(r["adm_high"]),
               float(r["cpu_s"]), a["value"], a["low"], a["high"], m.get("value"), m.get("low"), m.get("high"),
               float(r["max_mdm"]) if r["max_mdm"] else None, sm["cpu_s"], sm["R"], sm["T"], int(r["photons"]), hf["R"], hf["T"])
        out.append(row)
        print(f"{row[0]:6s} {row[1]:5.0f} {row[2]:10.4f} [{row[3]:.4f}, {row[4]:.4f}] {row[6]:10.4f} [{row[7]:.4f}, "
              f"{row[8]:.4f}] {row[5]:8.1f} {row[16]:10d} {row[13]:11.1f} {row[14]:8.4f} {row[15]:8.4f} {row[17]:8.4f} {row[18]:8.4f}", flush=True)
    if args.csv:
        pd.DataFrame(out, columns=header).to_csv(args.csv, index=False)
    if len(out) > 2:
        rho = spearman([r[2] for r in out], [r[6] for r in out])
        print(f"Spearman rank correlation of max ADM over {len(out)} entries: {rho:.3f}")


if __name__ == "__main__":
    main()
