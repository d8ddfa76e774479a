"""Write one surface realisation of a SCATMECH-comparison scene: mesh.seed and sensor resolution set."""

import copy
import sys
from pathlib import Path


sys.path.insert(0, str(Path(__file__).resolve().parent))
import wfcommon  # noqa: E402

from simcore.scene import scene_from_dict  # noqa: E402

sm = snakemake  # noqa: F821  (injected by Snakemake)
with open(sm.log[0], "w") as log:
    raw = wfcommon.read_scene_yaml(sm.input[0])
    name = Path(sm.input[0]).stem
    scene = scene_from_dict(raw, default_name=name)
    out_raw = copy.deepcopy(raw)
    out_raw.setdefault("name", scene.name)
    mesh = dict(out_raw.get("mesh") or {})
    mesh["seed"] = int(sm.params.mesh_seed)
    mesh.setdefault("size", float(scene.patch_size()))
    mesh.setdefault("resolution", list(scene.mesh_resolutions()))
    out_raw["mesh"] = mesh
    sensor = dict(out_raw.get("sensor") or {})
    sensor["resolution"] = int(sm.params.sensor_resolution)
    out_raw["sensor"] = sensor
    scene_from_dict(out_raw, default_name=scene.name)  # re-validate
    out = Path(sm.output[0])
    wfcommon.write_generated_scene(out, out_raw, sm.input[0],
                                   f"surface realisation mesh.seed = {mesh['seed']}, sensor {sensor['resolution']}")
    print(f"{out}: mesh {mesh}, sensor {sensor}", file=log)
