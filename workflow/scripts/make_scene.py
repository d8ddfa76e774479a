"""Write the scene a simulate job runs: source scene + the preset's mesh/sensor overrides."""

import sys
from pathlib import Path


sys.path.insert(0, str(Path(__file__).resolve().parent))
import wfcommon  # noqa: E402

sm = snakemake  # noqa: F821  (injected by Snakemake)
with open(sm.log[0], "w") as log:
    raw = wfcommon.read_scene_yaml(sm.input[0])
    name = Path(sm.input[0]).stem
    derived = wfcommon.derive_scene(raw, sm.params.mesh, sm.params.sensor_resolution, name)
    if derived != sm.params.derived:  # the DAG was built from a different scene file
        raise RuntimeError(f"{sm.input[0]} changed while the workflow ran; rerun snakemake")
    out = Path(sm.output[0])
    wfcommon.write_generated_scene(out, derived, sm.input[0], f"mesh variant {sm.wildcards.mesh}: {sm.params.mesh}; "
                                   f"sensor override {sm.params.sensor_resolution}")
    print(f"{out}: mesh resolution {derived['mesh']['resolution']}, size {derived['mesh']['size']}", file=log)
