"""How does the layer separation move the headline max ADM? (writes a table; not a test)

    nice -n 19 python studies/layer_thickness.py [--entries sim01:60,sim07:60] [--thickness 0.25,1,4,16]
        [--chunks 2] [--out reports/layer_thickness.md]

The paper does not state how far apart its layers are. simcore stacks interfaces with a clearance
``thickness`` (a scene field, height units, default 1: the lowest point of a layer lies that far
above the highest point of the next; README "Scene format"). Each entry is traced as the default
campaign traces it (its scene with the preset's overrides, chunks of 2^20 photons in 32 batches, the
campaign's event mixture and seeds, one surface realisation: the scene's ``mesh.seed``) at every
thickness, and answered as the campaign answers it (simcore/analysis/answer.py: the 95 % interval
over the true 5 % lobe). The same photon seeds at every thickness make the rows paired, but their
paths part at the first crossing, so each row's interval is its own.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "workflow" / "scripts"))
sys.path.insert(0, str(ROOT / "studies"))
import wfcommon  # noqa: E402
from record import command_line, git_commit  # noqa: E402

from simcore.analysis.answer import entry_answer  # noqa: E402
from simcore.run import RunOptions, run_scene  # noqa: E402
from simcore.scene import scene_from_dict  # noqa: E402


def campaign_scene(name: str, cfg: dict):
    """The scene as the default campaign runs it (rule scene: the preset's mesh and sensor overrides)."""
    raw = wfcommon.read_scene_yaml(wfcommon.SCENE_DIR / f"{name}.yaml")
    mesh = wfcommon.mesh_variant_settings("campaign", cfg["mesh"])
    return scene_from_dict(wfcommon.derive_scene(raw, mesh, int(cfg["sensor"]["resolution"]), name), default_name=name)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--entries", default="sim01:60,sim07:60", help="scene:theta_deg pairs")
    ap.add_argument("--thickness", default="0.25,1,4,16", help="layer clearances, height units")
    ap.add_argument("--chunks", type=int, default=2, help="campaign chunks per row")
    ap.add_argument("--out", default=str(ROOT / "reports" / "layer_thickness.md"))
    args = ap.parse_args(argv)
    cfg = yaml.safe_load((ROOT / "configs" / "campaign" / "default.yaml").read_text())
    sim, an = cfg["simulate"], cfg["analysis"]
    targets, cells = wfcommon.campaign_answer_settings(cfg["targets"], an["cells"], adaptive=False)
    headline = float(an["headline"])
    rows = []
    t_all = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for entry in args.entries.split(","):
            name, theta = entry.split(":")
            base = campaign_scene(name, cfg)
            mixture = sim["event_mixture"]["transmissive_base" if base.transmissive_bottom else "opaque_base"]
            for thickness in (float(t) for t in args.thickness.split(",")):
                scene = replace(base, thickness=thickness)
                dirs, t0 = [], time.perf_counter()
                for c in range(args.chunks):
                    d = Path(tmp) / f"{name}_{theta}_{thickness:g}_{c}"
                    opts = RunOptions(theta_deg=float(theta), photons=int(sim["photons_per_chunk"]),
                                      seed=wfcommon.chunk_seed(name, wfcommon.theta_label(theta), c), workers=1,
                                      batch_images=True, chunk_photons=int(sim["chunk_photons"]),
                                      batches=int(sim["batches_per_chunk"]), event_mixture=float(mixture),
                                      max_interactions=int(sim["max_interactions"]))
                    run_scene(scene, opts, d)
                    dirs.append(d)
                first = wfcommon.read_json(dirs[0] / "summary.json")
                answer = entry_answer(dirs, first, targets, [headline], [cells], headline)
                lobe = answer["grids"]["polar"]["lobes"][f"{headline:g}"]
                z = first["mesh"]["z_offsets"]
                rows.append({"entry": f"{name} at {theta}°", "thickness": thickness, "photons": answer["photons"],
                             "offset": z[1] - z[0] if len(z) > 1 else 0.0,
                             "R_multi": sum(sum(r) / len(r) for r in (wfcommon.read_json(d / "summary.json")["energy"]["pol"]["R_multi"]
                                                                       for d in dirs)) / len(dirs),
                             "lobe": lobe, "seconds": time.perf_counter() - t0})
                print(rows[-1]["entry"], thickness, lobe["adm"]["value"], lobe["adm"]["low"], lobe["adm"]["high"],
                      lobe["adm"]["status"], f"{rows[-1]['seconds']:.0f} s", flush=True)

    def iv(q):
        return f"{100 * q['value']:.2f} [{100 * q['low']:.2f}, {100 * q['high']:.2f}] {q['status']}"

    lines = ["# Layer separation: the headline max ADM against the scene's `thickness`", "",
             f"Commit {git_commit(__file__, 'configs/campaign/default.yaml', 'workflow/scripts/wfcommon.py')}; "
             f"`{command_line(sys.argv if argv is None else [__file__, *argv])}`; {time.perf_counter() - t_all:.0f} s.", "",
             "Each row: the default campaign's chunks of the entry (same photon seeds in every row, one surface "
             "realisation), answered as the campaign answers it: max ADM (MDM) over the true 5 % lobe, % [95 % interval] "
             "and status. `thickness` is the clearance in height units between a layer's lowest point and the next "
             "one's highest; the mean-plane offset between the first two interfaces is beside it, and the multiply "
             "reflected energy R_multi (polarised, mean over the wavelengths and chunks).", "",
             "| entry | thickness | mean-plane offset | R_multi | photons | max ADM | max MDM | s |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        mdm = iv(r["lobe"]["mdm"]) if "mdm" in r["lobe"] else ""
        lines.append(f"| {r['entry']} | {r['thickness']:g} | {abs(r['offset']):.1f} | {r['R_multi']:.4f} | {r['photons']:.3g} | "
                     f"{iv(r['lobe']['adm'])} | {mdm} | {r['seconds']:.0f} |")
    out = Path(args.out)
    out.write_text("\n".join(lines) + "\n")
    print(out)


if __name__ == "__main__":
    main()
