# Configuration: the preset, its validation, and the helpers every rule file uses.

import sys
from pathlib import Path

import yaml
from snakemake.exceptions import WorkflowError
from snakemake.utils import validate

sys.path.insert(0, str(Path(workflow.basedir) / "workflow" / "scripts"))
import wfcommon  # noqa: E402

# -------------------------------------------------------------------- the preset
if "profile" in config:
    raise WorkflowError(f"config: unknown key 'profile': the campaign preset is chosen with preset=NAME "
                        f"(e.g. --config preset={config['profile']}); --profile is Snakemake's own option")
_PRESET = str(config.get("preset", "default"))
_PRESET_FILE = Path(workflow.basedir) / "configs" / "campaign" / f"{_PRESET}.yaml"
if not _PRESET_FILE.exists():
    known = sorted(p.stem for p in _PRESET_FILE.parent.glob("*.yaml"))
    raise WorkflowError(f"config: preset: no preset {_PRESET!r} (allowed: {', '.join(known)})")
_overrides = {k: v for k, v in config.items()}
_merged = yaml.safe_load(_PRESET_FILE.read_text()) or {}
_merged["preset"] = _PRESET


def _coerce(value):
    """--config parses nested values as strings ("{chunks: 4}" -> {"chunks": "4"}): restore scalars."""
    if isinstance(value, dict):
        return {k: _coerce(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_coerce(v) for v in value]
    if isinstance(value, str):
        try:
            parsed = yaml.safe_load(value)
        except yaml.YAMLError:
            return value
        if parsed is None or isinstance(parsed, (bool, int, float)):
            return parsed
    return value


config.clear()
config.update(wfcommon.deep_merge(_merged, {k: _coerce(v) for k, v in _overrides.items() if k != "preset"}))
config["preset"] = _PRESET
if isinstance(_overrides.get("campaign"), dict) and "sims" in _overrides["campaign"]:
    config["campaign"]["sims"] = _coerce(_overrides["campaign"]["sims"])  # replace, do not extend
_SCHEMA_FILE = Path(workflow.basedir) / "workflow" / "schemas" / "config.schema.yaml"


def _validation_message():
    """One clear line naming the field, from the schema's most relevant error."""
    import jsonschema

    schema = yaml.safe_load(_SCHEMA_FILE.read_text())
    err = jsonschema.exceptions.best_match(jsonschema.Draft202012Validator(schema).iter_errors(config))
    if err is None:
        return "invalid"
    where = ".".join(str(p) for p in err.absolute_path) or "(top level)"
    hint = err.schema.get("description") if isinstance(err.schema, dict) else None
    return f"{where}: {err.message}" + (f" ({hint})" if hint else "")


try:
    validate(config, "../schemas/config.schema.yaml")
except WorkflowError:
    raise WorkflowError(f"bad config (preset {_PRESET}, file {_PRESET_FILE.name}): {_validation_message()}") from None


def _config_error(field, message):
    raise WorkflowError(f"bad config (preset {_PRESET}): {field}: {message}")


OUT = config["outdir"].rstrip("/")
SIM = config["simulate"]
TARGETS = config["targets"]
MASTER_SEED = config.get("seed")  # None: the default seeds (wfcommon.chunk_seed, wfcommon.mesh_seed)
HEITZ = config["heitz"]
ANALYSIS = config["analysis"]
SENSOR_RES = int(config["sensor"]["resolution"])
for _g in [ANALYSIS["map_grid"]] + list(ANALYSIS.get("extra_grids", [])):
    if SENSOR_RES % int(_g):
        _config_error("analysis.extra_grids" if _g != ANALYSIS["map_grid"] else "analysis.map_grid",
                      f"{_g} does not divide sensor.resolution {SENSOR_RES}")
if ANALYSIS["headline"] not in ANALYSIS["thresholds"]:
    _config_error("analysis.headline", f"{ANALYSIS['headline']} is not one of analysis.thresholds {ANALYSIS['thresholds']}")
if HEITZ["main_mesh_factor"] not in HEITZ["mesh_factors"]:
    _config_error("heitz.main_mesh_factor", f"{HEITZ['main_mesh_factor']} is not one of heitz.mesh_factors {HEITZ['mesh_factors']}")
BATCHES = int(SIM["batches_per_chunk"])
if int(SIM["photons_per_chunk"]) % (BATCHES * int(SIM["chunk_photons"])):
    _config_error("simulate.photons_per_chunk",
                  f"{SIM['photons_per_chunk']} is not a multiple of simulate.batches_per_chunk x simulate.chunk_photons "
                  f"({BATCHES * int(SIM['chunk_photons'])}): the batches of a chunk would be unequal")
from simcore.analysis.intervals import MIN_BATCHES  # noqa: E402  (the jackknife's minimum)

if BATCHES * int(TARGETS["initial_chunks"]) < 2 * MIN_BATCHES:
    _config_error("simulate.batches_per_chunk",
                  f"{BATCHES} batches x targets.initial_chunks {TARGETS['initial_chunks']} < {2 * MIN_BATCHES}: the half-batch "
                  f"estimate of round 1 (the stability check) needs at least {MIN_BATCHES} batches")
if TARGETS["max_chunks"] < TARGETS["initial_chunks"]:
    _config_error("targets.max_chunks", f"{TARGETS['max_chunks']} < targets.initial_chunks {TARGETS['initial_chunks']}")

CAMPAIGN = {sim: [wfcommon.theta_label(t) for t in angles] for sim, angles in config["campaign"]["sims"].items()}
HEITZ_ENTRIES = wfcommon.heitz_entries()
HEITZ_VARIANTS = [f"f{float(f):g}" for f in HEITZ["mesh_factors"]]

# Every scene the preset uses is parsed and validated by simcore before work starts.
_SCENES = {}
for _name in sorted(set(CAMPAIGN) | {e["scene"] for e in HEITZ_ENTRIES}):
    _path = wfcommon.SCENE_DIR / f"{_name}.yaml"
    if not _path.exists():
        _config_error("campaign.sims", f"no scene file {_path.relative_to(workflow.basedir)} for {_name!r}")
    try:
        _SCENES[_name] = wfcommon.read_scene_yaml(_path)
        wfcommon.derive_scene(_SCENES[_name], config["mesh"], SENSOR_RES, _name)
    except Exception as exc:  # simcore.errors.InputError names the field
        raise WorkflowError(f"bad scene {_path.name}: {exc}") from None


wildcard_constraints:
    mesh=r"campaign|f[0-9.]+",
    scene=r"[A-Za-z0-9_.-]+",
    theta=r"[0-9.]+(rad)?",
    chunk=r"[0-9]+",
    n=r"[0-9]+",


def event_mixture(scene):
    """simulate.event_mixture's beta for a campaign scene, by its base layer (docs/statistics.md, section 6)."""
    key = "transmissive_base" if wfcommon.base_transmits(_SCENES[scene]) else "opaque_base"
    return float(SIM["event_mixture"][key])


# -------------------------------------------------------------------- paths
def run_dir(mesh, scene, theta, chunk):
    return f"{OUT}/runs/{mesh}/{scene}/theta{theta}/chunk{chunk}"


def merged_dir(mesh, scene, theta):
    return f"{OUT}/merged/{mesh}/{scene}/theta{theta}"


def n_chunks(mesh):
    """Chunks of a Heitz-variant entry (campaign entries: :func:`final_chunks`)."""
    return int(HEITZ["chunks"])


def photons_per_chunk(mesh):
    return int(SIM["photons_per_chunk"] if mesh == "campaign" else HEITZ["photons_per_chunk"])


def sensor_override(mesh):
    return SENSOR_RES if mesh == "campaign" else None


def mesh_settings(mesh, scene):
    """The mesh overrides of variant ``mesh`` for ``scene``: under a master seed the campaign's scenes
    trace the surface realisation it gives them (wfcommon.mesh_seed)."""
    seed = wfcommon.mesh_seed(scene, MASTER_SEED) if mesh == "campaign" else None
    return wfcommon.mesh_variant_settings(mesh, config["mesh"], seed)


_DERIVED = {}


def derived_scene(scene, mesh):
    key = (scene, mesh)
    if key not in _DERIVED:
        _DERIVED[key] = wfcommon.derive_scene(_SCENES[scene], mesh_settings(mesh, scene), sensor_override(mesh), scene)
    return _DERIVED[key]


# -------------------------------------------------------------------- resources
def sim_mem_mb(wildcards, attempt, mesh=None):
    res = config["resources"]
    verts = sum(int(r) ** 2 for r in derived_scene(wildcards.scene, mesh or wildcards.mesh)["mesh"]["resolution"])
    return int((res.get("base_mem_mb", 1000) + res.get("mem_mb_per_mvertex", 700) * verts / 1e6) * attempt)


def sim_runtime_min(wildcards, attempt, mesh=None):
    res = config["resources"]
    minutes = res.get("fixed_runtime_min", 5) + photons_per_chunk(mesh or wildcards.mesh) / res.get("photons_per_second", 3000) / 60.0
    return int(minutes * attempt) + 1


# -------------------------------------------------------------------- targets
def campaign_pairs():
    return [(sim, theta) for sim, angles in CAMPAIGN.items() for theta in angles]


def heitz_outputs():
    return [
        f"{OUT}/heitz/heitz_comparison.csv",
        f"{OUT}/heitz/heitz_comparison.md",
        f"{OUT}/heitz/heitz_convergence.csv",
        f"{OUT}/heitz/heitz_comparison.png",
    ]


# -------------------------------------------------------------------- adaptive rounds
# Round 1 runs targets.initial_chunks chunks of every entry; after round r the checkpoint
# `allocate` (round r) reads every entry's interval and gives each unanswered entry the chunks it
# is predicted to need (up to targets.max_chunks).  A chunk's seed depends on (scene, theta,
# chunk index) only, so the same chunks give the same numbers whichever round scheduled them.
ROUNDS = int(TARGETS["rounds"])


def entry_key(scene, theta):
    return f"{scene}/theta{theta}"


def chunks_through(scene, theta, round_):
    """Chunks an entry has after simulation round ``round_`` (1-based)."""
    if int(round_) <= 1:
        return int(TARGETS["initial_chunks"])
    path = checkpoints.allocate.get(round=str(int(round_) - 1)).output[0]
    return int(wfcommon.read_json(path)[entry_key(scene, theta)]["next_chunks"])


def final_chunks(scene, theta):
    return chunks_through(scene, theta, ROUNDS)


def campaign_chunk_dirs(scene, theta, n):
    return [run_dir("campaign", scene, theta, c) for c in range(int(n))]


def estimate_path(scene, theta, n, half=False):
    """The interval estimate of an entry from its first ``n`` chunks (``half``: from the first half of their batches)."""
    return f"{OUT}/estimates/{scene}/theta{theta}/chunks{int(n)}{'_half' if half else ''}.json"


def round_estimates(round_):
    """The interval estimate of every entry after simulation round ``round_``."""
    return [estimate_path(s, t, chunks_through(s, t, round_)) for s, t in campaign_pairs()]


def entry_benchmarks(scene, theta):
    """The Snakemake benchmark files of every job of an entry: its chunks, its estimates (one per
    distinct chunk count over the rounds), its merge and its difference (their ``cpu_time`` is the
    entry's cost in the summary)."""
    bench = f"{OUT}/benchmarks"
    counts = sorted({chunks_through(scene, theta, r) for r in range(1, ROUNDS + 1)})
    return ([f"{bench}/simulate/campaign/{scene}/theta{theta}/chunk{c}.tsv" for c in range(final_chunks(scene, theta))]
            + [f"{bench}/estimate/{scene}/theta{theta}/chunks{n}.tsv" for n in counts]
            + [f"{bench}/merge/campaign/{scene}/theta{theta}.tsv", f"{bench}/difference/{scene}/theta{theta}.tsv"])


def campaign_benchmarks(wildcards):
    return {"benchmarks": [b for s, t in campaign_pairs() for b in entry_benchmarks(s, t)]}


def round_files():
    return [f"{OUT}/rounds/round{r}.json" for r in range(1, ROUNDS)]


def chunk_inputs(wildcards):
    n = final_chunks(wildcards.scene, wildcards.theta) if wildcards.mesh == "campaign" else n_chunks(wildcards.mesh)
    dirs = [run_dir(wildcards.mesh, wildcards.scene, wildcards.theta, c) for c in range(n)]
    inputs = {"summaries": [f"{d}/summary.json" for d in dirs], "exrs": [f"{d}/sensor.exr" for d in dirs]}
    if wildcards.mesh == "campaign" and n == 1:  # one chunk: the merge's halves are the chunk's own
        inputs["halves"] = [f"{dirs[0]}/halves.npz"]
    return inputs


def final_cells(wildcards):
    """The cells.npz of an entry's final chunks (rule simulate_campaign)."""
    dirs = campaign_chunk_dirs(wildcards.scene, wildcards.theta, final_chunks(wildcards.scene, wildcards.theta))
    return [f"{d}/cells.npz" for d in dirs]


def heitz_chunks(wildcards=None):
    """Chunk summaries of every Heitz entry, ordered (variant, entry, chunk)."""
    return [
        f"{run_dir(v, e['scene'], e['theta'], c)}/summary.json"
        for v in HEITZ_VARIANTS
        for e in HEITZ_ENTRIES
        for c in range(n_chunks(v))
    ]


def campaign_merged(sim):
    return [f"{merged_dir('campaign', sim, theta)}/summary.json" for theta in CAMPAIGN[sim]]


def difference_stats(sim):
    return [f"{OUT}/difference/{sim}/theta{theta}/stats.json" for theta in CAMPAIGN[sim]]


def difference_maps(sim):
    return [f"{OUT}/difference/{sim}/theta{theta}/maps.npz" for theta in CAMPAIGN[sim]]


def campaign_figures():
    out = []
    for sim in CAMPAIGN:
        out += [f"{OUT}/figures/{sim}/dm_maps.png", f"{OUT}/figures/{sim}/lobes.png", f"{OUT}/figures/{sim}/render.png"]
    return out


def summary_outputs():
    if not CAMPAIGN:
        return []
    return [
        f"{OUT}/summary/summary_by_angle.csv",
        f"{OUT}/summary/verdict.csv",
        f"{OUT}/summary/trends.csv",
        f"{OUT}/summary/summary.md",
        f"{OUT}/summary/summary.png",
        f"{OUT}/summary/threshold_dependence.png",
        f"{OUT}/summary/cost.png",
        f"{OUT}/summary/stability.md",
    ]
