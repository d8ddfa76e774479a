"""Helpers shared by the Snakefile and the workflow scripts (plain Python, no Snakemake).

* :func:`chunk_seed` - the seed of one simulate job, derived deterministically from
  (scene, theta, chunk) and the campaign's master seed only, so a job's result never depends on
  the preset's other settings, on the entries run with it, on the order jobs run in, or on the
  machine.  :func:`mesh_seed` - the surface realisation (``mesh.seed``) a master seed gives a scene.
* :func:`theta_degrees` - the theta wildcard: ``60`` (degrees) or ``0.5rad`` (radians, as
  in the Heitz tables).
* :func:`derive_scene` - the scene file a job actually runs: the source scene with the
  preset's mesh / sensor overrides applied, validated by :mod:`simcore.scene`.
* :func:`heitz_entries` - the rows of ``reference_data/heitz_energy_tables.csv`` grouped into
  (surface, alpha, theta) entries with the scene that simulates each.
"""

from __future__ import annotations

import copy
import csv
import hashlib
import math
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[2]
SCENE_DIR = REPO / "configs" / "scenes"
HEITZ_TABLE = REPO / "reference_data" / "heitz_energy_tables.csv"
PAPER_TABLE = REPO / "reference_data" / "paper_table34.csv"
CMF_TABLE = REPO / "reference_data" / "cie1931_2deg_d65_5nm.csv"


def chunk_seed(scene: str, theta: str, chunk: int, master_seed: int | None = None) -> int:
    """A 63-bit seed from ``sha256("scene|theta|chunk")``, or ``sha256("scene|theta|chunk|seed=N")``
    under the campaign's master seed ``N`` (config ``seed``; None keeps the first form)."""
    key = f"{scene}|{theta}|{int(chunk)}" + ("" if master_seed is None else f"|seed={int(master_seed)}")
    digest = hashlib.sha256(key.encode()).digest()
    return int.from_bytes(digest[:8], "big") >> 1


def mesh_seed(scene: str, master_seed: int | None) -> int | None:
    """The heightfield realisation (scene ``mesh.seed``) of ``scene`` under the master seed ``N``:
    31 bits of ``sha256("scene|mesh|seed=N")``; None (no master seed) keeps the scene's own."""
    if master_seed is None:
        return None
    digest = hashlib.sha256(f"{scene}|mesh|seed={int(master_seed)}".encode()).digest()
    return int.from_bytes(digest[:4], "big") >> 1


def theta_degrees(theta: str) -> float:
    theta = str(theta)
    if theta.endswith("rad"):
        return math.degrees(float(theta[:-3]))
    return float(theta)


def theta_label(theta) -> str:
    """Wildcard form of a campaign angle in degrees (``60``, ``56.5``)."""
    return f"{float(theta):g}"


def deep_merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for key, val in (over or {}).items():
        if isinstance(val, dict) and isinstance(out.get(key), dict):
            out[key] = deep_merge(out[key], val)
        else:
            out[key] = copy.deepcopy(val)
    return out


def cell_label(theta_o_deg, phi_o_deg) -> str:
    """An analysis cell as "θ_o°, φ_o°" in whole degrees; "–" without one (an empty lobe)."""
    if theta_o_deg is None or math.isnan(theta_o_deg):
        return "–"
    return f"{theta_o_deg:.0f}°, {phi_o_deg:.0f}°"


def read_json(path) -> dict:
    import json

    return json.loads(Path(path).read_text())


def read_scene_yaml(path) -> dict:
    raw = yaml.safe_load(Path(path).read_text())
    if not isinstance(raw, dict):
        raise ValueError(f"{path}: a scene file must hold a mapping")
    return raw


def base_transmits(raw: dict) -> bool:
    """Whether the bottom layer of a parsed scene mapping lets light through (a dielectric), as
    :attr:`simcore.materials.Material.transmissive` says."""
    from simcore.scene import scene_from_dict

    return bool(scene_from_dict(raw).layers[-1].material.transmissive)


def mesh_variant_settings(variant: str, mesh_cfg: dict, seed: int | None = None) -> dict:
    """``campaign`` -> the preset's mesh section (and the realisation ``seed`` of :func:`mesh_seed`, if
    not None); ``f0.5`` -> factor 0.5 of the scene default."""
    if variant == "campaign":
        out = {"resolution": mesh_cfg.get("resolution"), "factor": float(mesh_cfg.get("factor", 1.0))}
        return out if seed is None else {**out, "seed": int(seed)}
    if variant.startswith("f"):
        return {"resolution": None, "factor": float(variant[1:])}
    raise ValueError(f"unknown mesh variant {variant!r} (campaign or f<factor>)")


def derive_scene(raw: dict, mesh: dict, sensor_resolution: int | None, name: str | None = None) -> dict:
    """Apply mesh/sensor overrides to a parsed scene mapping; return the new mapping.

    ``mesh["resolution"]`` (an int) sets every layer's mesh resolution; otherwise
    ``mesh["factor"]`` scales the scene's own resolutions (explicit, or the defaults that
    resolve each layer's roughness, see :meth:`simcore.scene.Scene.mesh_resolutions`),
    rounded to a multiple of 16 and at least 16; ``mesh["seed"]``, if given, replaces the scene's
    ``mesh.seed`` (another surface realisation).  The result is validated by simcore.
    """
    from simcore.scene import scene_from_dict

    scene = scene_from_dict(raw, default_name=name or "scene")
    out = copy.deepcopy(raw)
    out.setdefault("name", scene.name)
    mesh_out = dict(out.get("mesh") or {})
    if mesh.get("resolution"):
        res = [int(mesh["resolution"])] * len(scene.layers)
    else:
        f = float(mesh.get("factor", 1.0))
        res = [max(16, int(round(r * f / 16.0)) * 16) for r in scene.mesh_resolutions()]
    mesh_out["resolution"] = res
    if mesh.get("seed") is not None:
        mesh_out["seed"] = int(mesh["seed"])
    # pin the patch size so that a resolution change never changes the surface itself
    mesh_out.setdefault("size", float(scene.patch_size()))
    out["mesh"] = mesh_out
    if sensor_resolution:
        sensor_out = dict(out.get("sensor") or {})
        sensor_out["resolution"] = int(sensor_resolution)
        out["sensor"] = sensor_out
    scene_from_dict(out, default_name=scene.name)  # re-validate
    return out


def mesh_vertices(raw: dict, mesh: dict) -> int:
    derived = derive_scene(raw, mesh, None)
    return sum(int(r) ** 2 for r in derived["mesh"]["resolution"])


def alpha_tag(alpha: str) -> str:
    """Heitz table alpha (``0.25``, ``0.1/1.0``) -> scene-name suffix (``0.25``, ``0.1x1.0``)."""
    return str(alpha).replace("/", "x")


def heitz_scene(surface: str, alpha: str) -> str:
    return f"heitz_{surface}_a{alpha_tag(alpha)}"


def heitz_rows(path=HEITZ_TABLE) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def heitz_entries(path=HEITZ_TABLE) -> list[dict]:
    """Unique (surface, alpha, theta_rad) entries: ``{surface, alpha, theta_rad, scene, theta}``."""
    seen, out = set(), []
    for row in heitz_rows(path):
        key = (row["surface"], row["alpha"], row["theta_rad"])
        if key in seen:
            continue
        seen.add(key)
        out.append({
            "surface": row["surface"], "alpha": row["alpha"], "theta_rad": row["theta_rad"],
            "scene": heitz_scene(row["surface"], row["alpha"]), "theta": f"{float(row['theta_rad']):g}rad",
        })
    return out


def atomic_output(path):
    """A temporary path beside ``path`` that replaces it when the block succeeds and is removed when
    it fails (:func:`simcore.io.atomic_path`): a killed job never leaves a partial output that
    Snakemake would trust."""
    from simcore.io import atomic_path

    return atomic_path(path)


def write_text_atomic(path, text: str):
    from simcore.io import write_text

    write_text(path, text)


def write_generated_scene(path, scene: dict, source, note: str):
    """Write a scene the workflow derived from ``source`` (YAML with a do-not-edit header)."""
    header = f"# generated by the workflow from {source} ({note}) - do not edit\n"
    write_text_atomic(path, header + yaml.safe_dump(scene, sort_keys=False, default_flow_style=None))


def save_figure(fig, path, dpi: int = 110):
    """Save a matplotlib figure atomically (:func:`simcore.io.save_figure`) and close it."""
    from simcore.io import save_figure as _save

    _save(fig, path, dpi=dpi)


def chunk_features(summaries) -> dict:
    """Deterministic features of an entry's chunk runs (their ``summary.json``), the input of the
    allocation's cost model (workflow/scripts/allocate.py, ``chunk_cpu_s``): mean ray ``casts`` per
    chunk, ``triangles`` of the heightfield meshes (``2 (R - 1)^2`` per layer of resolution R; 0 for
    the mesh-free Smith walk) and ``traced_channels``."""
    first = summaries[0]
    resolutions = (first.get("mesh") or {}).get("resolutions") or []
    return {"casts": sum(float(s["timing"]["casts"]) for s in summaries) / len(summaries),
            "triangles": sum(2 * (int(r) - 1) ** 2 for r in resolutions),
            "traced_channels": int(first["plan"]["traced_channels"])}


def campaign_cell_specs(cells: dict, extra_dtheta_deg, extra_grids):
    """The campaign's analysis cells, headline first (configs/campaign/*.yaml ``analysis``): the
    polar ``cells``, the same with the ``extra_dtheta_deg`` band widths, the Cartesian ``extra_grids``."""
    from simcore.analysis.answer import CellSpec

    specs = [CellSpec(kind="polar", **cells)]
    specs += [CellSpec(kind="polar", **{**cells, "dtheta_deg": float(d)}, grid=int(d)) for d in extra_dtheta_deg]
    specs += [CellSpec(kind="cartesian", grid=int(g)) for g in extra_grids]
    return specs


def git_head() -> str:
    """``HEAD`` of the checkout the workflow runs in, marked when tracked files differ from it
    (the commit a record names; "unknown" outside a git checkout)."""
    import subprocess

    def git(*args):
        return subprocess.run(["git", *args], capture_output=True, text=True, check=True).stdout.strip()

    try:
        head = git("rev-parse", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.CalledProcessError):
        return "unknown (not a git checkout)"
    return head + (" (with uncommitted changes)" if dirty else "")


#: an entry's final statuses (workflow/scripts/summary.py's docstring), and those that answer
FINAL_STATUSES = ("resolved", "bounded", "threshold", "budget")
ANSWERED = ("resolved", "bounded")


def final_status(entry: dict) -> str:
    """An interval's final status: its answer (``resolved``, ``bounded``), else ``threshold`` when a
    cell within its noise of the lobe threshold could change the answer, else ``budget``."""
    return entry["status"] or ("threshold" if entry.get("threshold_matters") else "budget")


def campaign_answer_settings(targets: dict, cells: dict, adaptive: bool = False):
    """The campaign's :class:`~simcore.analysis.answer.Targets` and headline polar
    :class:`~simcore.analysis.answer.CellSpec` from the config's ``targets`` and ``analysis.cells``.
    ``adaptive``: the entry may stop at the end of any of the ``targets.rounds`` rounds, so each
    look gets its share of the error rate (``Targets.looks``); otherwise one look."""
    from simcore.analysis.answer import Targets

    settings = {k: targets[k] for k in ("confidence", "rel_half_width", "decision_level", "margin")}
    settings["mask_share"] = float(targets.get("mask_share", Targets.mask_share))
    settings["looks"] = int(targets["rounds"]) if adaptive else 1
    return Targets(**settings), campaign_cell_specs(cells, [], [])[0]
