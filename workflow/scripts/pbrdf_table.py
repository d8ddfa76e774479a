"""One simulation's measured_polarized table (rule pbrdf_table): :func:`simcore.export.pbrdf_export.export`
on the campaign scene, as ``simcore pbrdf SCENE --out FILE`` with the preset's ``pbrdf`` settings."""

from pathlib import Path

from simcore.export.pbrdf_export import PbrdfOptions, export
from simcore.scene import load_scene

sm = snakemake  # noqa: F821  (injected by Snakemake)
with open(sm.log[0], "w") as log:
    p = sm.params
    scene = load_scene(sm.input.scene)
    opts = PbrdfOptions(photons=int(p.photons), incidence_angles=int(p.incidence_angles),
                        grid=tuple(int(g) for g in p.grid), seed=int(p.seed), workers=int(sm.threads),
                        max_interactions=int(p.max_interactions))
    nonpol = next((f for f in sm.output.nonpol if f.endswith(".pbsdf")), None) if sm.output.nonpol else None
    record = export(scene, sm.output.table, opts, nonpol_out=nonpol, log=lambda line: print(line, file=log, flush=True))
    print(f"{scene.name}: {len(record['incidence_deg'])} incidence angles x {opts.photons} photons, "
          f"{record['size_bytes'] / 1e6:.1f} MB, {record['timing']['total_s']:.1f} s -> {Path(sm.output.table)}", file=log)
