"""One campaign chunk (rule simulate_campaign): :func:`simcore.run.run_scene` with the chunk's seed,
writing ``sensor.exr`` and ``summary.json`` like ``simcore run``.  Its independent batches are not
written as pixels: they are binned to the campaign's analysis cells in memory (``cells.npz``,
:func:`simcore.analysis.answer.write_batch_cells`, the input of every interval) and halved
(``halves.npz``, :func:`simcore.analysis.merge.batch_halves`, the noise floor of an entry of one chunk)."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import wfcommon  # noqa: E402

from simcore.analysis.answer import write_batch_cells  # noqa: E402
from simcore.analysis.merge import batch_halves, write_halves  # noqa: E402
from simcore.engine import RunOptions  # noqa: E402
from simcore.run import run_scene  # noqa: E402
from simcore.scene import load_scene  # noqa: E402

sm = snakemake  # noqa: F821  (injected by Snakemake)
with open(sm.log[0], "w") as log:
    p = sm.params
    scene = load_scene(sm.input.scene)
    opts = RunOptions(theta_deg=float(p.theta_deg), photons=int(p.photons), chunk_photons=int(p.chunk_photons),
                      batches=int(p.batches), event_mixture=float(p.event_mixture), seed=int(p.seed),
                      max_interactions=int(p.max_interactions), workers=1, batch_images=True)
    specs = wfcommon.campaign_cell_specs(dict(p.cells), p.extra_dtheta_deg, p.extra_grids)

    def keep_cells(arrays):
        write_batch_cells(sm.output.cells, arrays, specs)
        write_halves(sm.output.halves, batch_halves(arrays))

    summary = run_scene(scene, opts, Path(sm.output.summary).parent, batch_sink=keep_cells)
    c, tm = summary["counters"], summary["timing"]
    print(f"{scene.name} theta={opts.theta_deg:g}: {c['hit']} hits, {c['sensor_up']} up, "
          f"{tm['trace_s']:.2f} s tracing, {tm['total_s']:.2f} s in all -> {Path(sm.output.summary).parent}", file=log)
