"""Bad input: one clear line per error, and no half-written output.

* Every scene field and CLI flag out of range gets exactly one line on stderr,
  ``simcore: error: FIELD: problem (allowed: RANGE)``, exit status 2, no traceback, and no
  output file.  Scene fields are checked through :func:`simcore.cli.main` in-process (the
  function the console script calls; any exception other than the reported error would
  propagate and fail the test); flags, and a sample of scene errors, through real
  ``python -m simcore.cli`` / ``simcore`` subprocesses.
* Fuzzed scenes (hypothesis): :func:`simcore.scene.scene_from_dict` returns a Scene or raises
  :class:`simcore.errors.InputError`, never anything else; fuzzed scene *files* never make
  the CLI raise.
* A run killed mid-way leaves nothing a later step trusts (atomic writes).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from needs import require_program
from simcore import cli
from simcore.engine import RunOptions
from simcore.errors import InputError
from simcore.run import run_scene
from simcore.scene import LAYER_KEYS, SCENE_KEYS, Scene, load_scene, scene_from_dict

REPO = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
ENV.setdefault("SIMCORE_CACHE", str(REPO / ".cache" / "test"))
TRUSTED = ("summary.json", "sensor.exr")

VALID = {
    "name": "bad",
    "layers": [{"material": "dielectric", "ior": 1.5, "roughness": 0.3}],
    "wavelengths_nm": [540],
    "polarisation": "both",
    "mesh": {"resolution": 32, "size": 40},
    "sensor": {"resolution": 32},
}
GOLD = {"material": "conductor", "metal": "gold", "roughness": 0.3}


def with_(path, value, base=VALID):
    """A deep copy of ``base`` with ``path`` (tuple of keys/indices) set to ``value`` (or deleted)."""
    raw = json.loads(json.dumps(base))
    node = raw
    for key in path[:-1]:
        node = node[key]
    if value is DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return raw


DELETE = object()


def write_scene(tmp_path, raw, name="scene.yaml"):
    path = tmp_path / name
    path.write_text(raw if isinstance(raw, str) else yaml.safe_dump(raw))
    return path


def check_error_line(rc, err, field, allowed=True, out=""):
    """Exit status 2 and exactly one line ``simcore: error: ...`` naming ``field``."""
    assert "Traceback" not in err, err
    assert rc == 2, (rc, err)
    lines = err.strip("\n").splitlines()
    assert len(lines) == 1, err
    line = lines[0]
    assert line.startswith("simcore: error: "), line
    assert field in line, (field, line)
    if allowed:
        assert "(allowed: " in line, f"no allowed range in: {line}"
    assert "Traceback" not in out
    return line


def assert_no_trusted_output(out_dir):
    out_dir = Path(out_dir)
    if not out_dir.exists():
        return
    left = [p.name for p in out_dir.iterdir()]
    assert not any(name in TRUSTED for name in left), left
    assert all(name.startswith(".") for name in left), left  # only hidden temporary names may remain


def run_cli_inprocess(capsys, args):
    rc = cli.main([str(a) for a in args])
    cap = capsys.readouterr()
    return rc, cap.err, cap.out


def run_cli(args, timeout=120, module=True):
    cmd = ([sys.executable, "-m", "simcore.cli"] if module else [shutil.which("simcore") or "simcore"]) + [str(a) for a in args]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=ENV)
    return p.returncode, p.stderr, p.stdout


# ------------------------------------------------------------------------ scene fields

# (id, scene (dict or YAML text), field the message must name, message must state the allowed range)
SCENE_CASES = [
    ("roughness-zero", with_(("layers", 0, "roughness"), 0), "layers[0].roughness", True),
    ("roughness-negative", with_(("layers", 0, "roughness"), -0.1), "layers[0].roughness", True),
    ("roughness-too-large", with_(("layers", 0, "roughness"), 4.5), "layers[0].roughness", True),
    ("roughness-wrong-type", with_(("layers", 0, "roughness"), "rough"), "layers[0].roughness", True),
    ("roughness-bool", with_(("layers", 0, "roughness"), True), "layers[0].roughness", True),
    ("roughness-nan", "layers:\n  - {material: dielectric, ior: 1.5, roughness: .nan}\n", "layers[0].roughness", True),
    ("roughness-inf", "layers:\n  - {material: dielectric, ior: 1.5, roughness: .inf}\n", "layers[0].roughness", True),
    ("roughness-list-length", with_(("layers", 0, "roughness"), [0.1]), "layers[0].roughness", True),
    ("roughness-list-zero", with_(("layers", 0, "roughness"), [0.1, 0]), "layers[0].roughness[1]", True),
    ("roughness-missing", with_(("layers", 0, "roughness"), DELETE), "layers[0].roughness", True),
    ("ior-zero", with_(("layers", 0, "ior"), 0), "layers[0].ior", True),
    ("ior-negative", with_(("layers", 0, "ior"), -1.5), "layers[0].ior", True),
    ("ior-too-large", with_(("layers", 0, "ior"), 25), "layers[0].ior", True),
    ("ior-wrong-type", with_(("layers", 0, "ior"), "glass"), "layers[0].ior", True),
    ("ior-missing", with_(("layers", 0, "ior"), DELETE), "layers[0].ior", True),
    ("metal-unknown", with_(("layers",), [{"material": "conductor", "metal": "unobtainium", "roughness": 0.3}]),
     "layers[0].metal", True),
    ("gold-below-300nm", with_(("layers",), [GOLD], with_(("wavelengths_nm",), [250])), "wavelengths_nm[0]", True),
    ("gold-above-1700nm", with_(("layers",), [GOLD], with_(("wavelengths_nm",), [540, 1800])), "wavelengths_nm[1]", True),
    ("wavelength-below-100nm", with_(("wavelengths_nm",), [50]), "wavelengths_nm[0]", True),
    ("wavelength-wrong-type", with_(("wavelengths_nm",), ["green"]), "wavelengths_nm[0]", True),
    ("wavelengths-empty", with_(("wavelengths_nm",), []), "wavelengths_nm", True),
    ("wavelengths-repeat", with_(("wavelengths_nm",), [540, 540]), "wavelengths_nm", True),
    ("layers-empty", with_(("layers",), []), "layers", True),
    ("layers-missing", with_(("layers",), DELETE), "layers", True),
    ("layers-not-a-list", with_(("layers",), "glass"), "layers", True),
    ("layers-too-many", with_(("layers",), [VALID["layers"][0]] * 9), "layers", True),
    ("layer-not-a-mapping", with_(("layers",), [1.5]), "layers[0]", True),
    ("material-unknown", with_(("layers", 0, "material"), "plastic"), "layers[0].material", True),
    ("conductor-on-top", with_(("layers",), [GOLD, VALID["layers"][0]]), "layers[0].material", True),
    ("mirror-on-top", with_(("layers",), [{"material": "mirror", "roughness": 0.3}, VALID["layers"][0]]),
     "layers[0].material", True),
    ("conductor-n-zero", with_(("layers",), [{"material": "conductor", "n": 0, "k": 2, "roughness": 0.3}]), "layers[0].n", True),
    ("conductor-k-negative", with_(("layers",), [{"material": "conductor", "n": 0.5, "k": -1, "roughness": 0.3}]),
     "layers[0].k", True),
    ("conductor-k-too-large", with_(("layers",), [{"material": "conductor", "n": 0.5, "k": 200, "roughness": 0.3}]),
     "layers[0].k", True),
    ("conductor-n-without-k", with_(("layers",), [{"material": "conductor", "n": 0.5, "roughness": 0.3}]),
     "layers[0]", False),
    ("conductor-metal-and-nk", with_(("layers",), [{**GOLD, "n": 0.5, "k": 2}]), "layers[0].metal", False),
    ("unknown-scene-key", with_(("colour",), "red"), "colour", True),
    ("unknown-layer-key", with_(("layers", 0, "thickness"), 10), "layers[0].thickness", True),
    ("ior-on-a-mirror", with_(("layers",), [{"material": "mirror", "roughness": 0.3, "ior": 1.5}]), "layers[0].ior", True),
    ("polarisation-unknown", with_(("polarisation",), "circular"), "polarisation", True),
    ("polarisation-wrong-type", with_(("polarisation",), 3), "polarisation", True),
    ("mesh-resolution-too-small", with_(("mesh", "resolution"), 4), "mesh.resolution", True),
    ("mesh-resolution-too-large", with_(("mesh", "resolution"), 10000), "mesh.resolution", True),
    ("mesh-resolution-fraction", with_(("mesh", "resolution"), 32.5), "mesh.resolution", True),
    ("mesh-resolution-wrong-type", with_(("mesh", "resolution"), "fine"), "mesh.resolution", True),
    ("mesh-resolution-per-layer-count", with_(("mesh", "resolution"), [32, 32]), "mesh.resolution", True),
    ("mesh-resolution-huge-int", "layers:\n  - {material: dielectric, ior: 1.5, roughness: 0.3}\n"
                                 "mesh: {resolution: 1" + "0" * 400 + "}\n", "mesh.resolution", True),
    ("mesh-size-zero", with_(("mesh", "size"), 0), "mesh.size", True),
    ("mesh-size-negative", with_(("mesh", "size"), -40), "mesh.size", True),
    ("mesh-waves-zero", with_(("mesh", "waves"), 0), "mesh.waves", True),
    ("mesh-seed-negative", with_(("mesh", "seed"), -1), "mesh.seed", True),
    ("thickness-zero", with_(("thickness",), 0), "thickness", True),
    ("thickness-negative", with_(("thickness",), -2.5), "thickness", True),
    ("thickness-too-large", with_(("thickness",), 2e4), "thickness", True),
    ("thickness-wrong-type", with_(("thickness",), "thin"), "thickness", True),
    ("mesh-not-a-mapping", with_(("mesh",), "dense"), "mesh", True),
    ("mesh-unknown-key", with_(("mesh", "colour"), 1), "mesh.colour", True),
    ("sensor-resolution-too-small", with_(("sensor", "resolution"), 4), "sensor.resolution", True),
    ("sensor-resolution-too-large", with_(("sensor", "resolution"), 5000), "sensor.resolution", True),
    ("sensor-resolution-fraction", with_(("sensor", "resolution"), 16.5), "sensor.resolution", True),
    ("sensor-resolution-wrong-type", with_(("sensor", "resolution"), "hd"), "sensor.resolution", True),
    ("sensor-lower-not-bool", with_(("sensor", "lower"), "yes"), "sensor.lower", True),
    ("sensor-not-a-mapping", with_(("sensor",), [32]), "sensor", True),
    ("yaml-syntax-error", "layers: [\n  {material: dielectric\n", "scene", False),
    ("yaml-top-level-list", "- layers\n- mesh\n", "scene", True),
    ("yaml-bad-timestamp", "name: 2001-13-45\n" + yaml.safe_dump({k: v for k, v in VALID.items() if k != "name"}),
     "scene", False),
    ("yaml-bad-tagged-int", "name: x\nmesh: {resolution: !!int abc}\n", "scene", False),
    ("empty-file", "", "layers", True),
]


@pytest.mark.parametrize("raw,field,allowed", [c[1:] for c in SCENE_CASES], ids=[c[0] for c in SCENE_CASES])
def test_bad_scene_field_one_line_exit_2_no_output(tmp_path, capsys, raw, field, allowed):
    scene = write_scene(tmp_path, raw)
    out = tmp_path / "out"
    rc, err, stdout = run_cli_inprocess(capsys, ["run", scene, "--theta", 30, "--photons", 50, "--workers", 1, "--out", out])
    check_error_line(rc, err, field, allowed, stdout)
    assert not out.exists()  # rejected before any work (or folder) was made
    # `simcore plan` validates the same way
    rc, err, stdout = run_cli_inprocess(capsys, ["plan", scene])
    check_error_line(rc, err, field, allowed, stdout)


def test_missing_scene_file(tmp_path, capsys):
    out = tmp_path / "out"
    rc, err, _ = run_cli_inprocess(capsys, ["run", tmp_path / "nope.yaml", "--theta", 30, "--out", out])
    check_error_line(rc, err, "scene", allowed=False)
    assert not out.exists()


# scene errors run through a real process: (id, scene text or None for a missing file, field, allowed)
SUBPROCESS_SCENE_CASES = [
    ("ior-zero", yaml.safe_dump(with_(("layers", 0, "ior"), 0)), "layers[0].ior", True),  # via the `simcore` script
    # too deep for the YAML parser's recursion (in-process the RecursionError can crash pytest itself)
    ("yaml-deep-nesting", "name: " + "[" * 3000 + "]" * 3000 + "\n" + yaml.safe_dump(
        {k: v for k, v in VALID.items() if k != "name"}), "scene", False),
]


@pytest.mark.parametrize("field,allowed", [c[2:] for c in SUBPROCESS_SCENE_CASES], ids=[c[0] for c in SUBPROCESS_SCENE_CASES])
def test_scene_error_in_a_subprocess_has_no_traceback(cli_results, request, field, allowed):
    """The console script itself (and ``python -m simcore.cli``): one line, status 2."""
    rc, err, stdout, out = cli_results["scene:" + request.node.callspec.id]
    check_error_line(rc, err, field, allowed, stdout)
    assert not out.exists()


def test_valid_scene_is_accepted(tmp_path, capsys):
    """The base scene of the cases above is valid: each case fails for its own field only."""
    rc, err, out = run_cli_inprocess(capsys, ["plan", write_scene(tmp_path, VALID)])
    assert rc == 0 and err == "" and "simulates:" in out
    assert isinstance(scene_from_dict(with_(("layers",), [GOLD], with_(("wavelengths_nm",), [300, 1700]))), Scene)


# ------------------------------------------------------------------------ CLI flags


@pytest.fixture(scope="module")
def valid_scene(tmp_path_factory):
    return write_scene(tmp_path_factory.mktemp("scene"), VALID)


# (id, extra args replacing the defaults, field, allowed range required)
FLAG_CASES = [
    ("theta-negative", ["--theta", "-1"], "--theta", True),
    ("theta-90", ["--theta", "90"], "--theta", True),
    ("theta-above-90", ["--theta", "120"], "--theta", True),
    ("theta-nan", ["--theta", "nan"], "--theta", True),
    ("theta-inf", ["--theta", "inf"], "--theta", True),
    ("theta-not-a-number", ["--theta", "abc"], "--theta", False),
    ("photons-zero", ["--photons", "0"], "--photons", True),
    ("photons-negative", ["--photons", "-5"], "--photons", True),
    ("photons-fraction", ["--photons", "1.5"], "--photons", True),
    ("photons-too-many", ["--photons", "1e11"], "--photons", True),
    ("seed-negative", ["--seed", "-1"], "--seed", True),
    ("seed-too-large", ["--seed", str(2**63)], "--seed", True),
    ("workers-zero", ["--workers", "0"], "--workers", True),
    ("workers-too-many", ["--workers", "257"], "--workers", True),
    ("parallel-unknown", ["--parallel", "fibres"], "--parallel", True),
    ("tolerance-zero", ["--tolerance", "0"], "--tolerance", True),
    ("tolerance-two", ["--tolerance", "2"], "--tolerance", True),
    ("tolerance-nan", ["--tolerance", "nan"], "--tolerance", True),
    ("polarisation-unknown", ["--polarisation", "circular"], "--polarisation", True),
    ("max-interactions-zero", ["--max-interactions", "0"], "max", True),
    ("max-interactions-too-large", ["--max-interactions", "100001"], "max", True),
    ("out-unwritable", ["--out", "/proc/forbidden"], "--out", True),
    ("unknown-flag", ["--frobnicate"], "--frobnicate", False),
]


GRID_CASES = ["0", "-2", "100", "nan", "abc"]


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "done"
    run_scene(scene_from_dict(VALID), RunOptions(theta_deg=30.0, photons=500, workers=1), out)
    assert (out / "summary.json").exists() and (out / "sensor.exr").exists()
    return out


@pytest.fixture(scope="module")
def cli_results(tmp_path_factory, valid_scene, finished_run):
    """Every subprocess case of this module, run 4 at a time: {id: (rc, stderr, stdout, out path)}."""
    base = tmp_path_factory.mktemp("cli")
    jobs = {}
    for cid, extra, _, _ in FLAG_CASES:
        if cid in SUBPROCESS_FLAG_CASES:
            out = base / cid / "out"
            jobs[f"flag:{cid}"] = (run_argv(valid_scene, extra, out), out, True)
    for grid in SUBPROCESS_GRID_CASES:
        csv = base / f"grid{grid}.csv"
        jobs[f"grid:{grid}"] = (["table", finished_run, "--out", csv, "--grid-deg", grid], csv, True)
    jobs["missing:theta"] = (["run", valid_scene, "--out", base / "mt"], base / "mt", True)
    jobs["table:no-run"] = (["table", base, "--out", base / "nr.csv"], base / "nr.csv", True)
    for i, (cid, text, _, _) in enumerate(SUBPROCESS_SCENE_CASES):
        scene = base / f"{cid}.yaml" if text is None else write_scene(base, text, f"{cid}.yaml")
        out = base / f"scene-{cid}"
        jobs[f"scene:{cid}"] = (["run", scene, "--theta", 30, "--photons", 50, "--out", out], out, i != 0)

    def one(item):
        key, (argv, out, module) = item
        return key, (*run_cli(argv, module=module), out)

    with ThreadPoolExecutor(max_workers=4) as pool:
        return dict(pool.map(one, jobs.items()))


def run_argv(scene, extra, out):
    args = {"--theta": "30", "--photons": "50", "--workers": "1", "--out": str(out)}
    for flag in [a for a in extra if a in args]:
        args.pop(flag)
    return ["run", scene] + [x for kv in args.items() for x in kv] + extra


#: one case per flag also runs in a real process (each costs ~1.3 s of imports)
SUBPROCESS_FLAG_CASES = ("theta-nan", "photons-negative", "out-unwritable", "unknown-flag")
SUBPROCESS_GRID_CASES = ("0",)


@pytest.mark.parametrize("extra,field,allowed", [c[1:] for c in FLAG_CASES], ids=[c[0] for c in FLAG_CASES])
def test_bad_run_flag_one_line_exit_2_no_output(tmp_path, capsys, valid_scene, extra, field, allowed):
    out = tmp_path / "out"
    rc, err, stdout = run_cli_inprocess(capsys, run_argv(valid_scene, extra, out))
    check_error_line(rc, err, field, allowed, stdout)
    assert not out.exists()
    assert not Path("/proc/forbidden").exists()


@pytest.mark.parametrize("field,allowed", [c[2:] for c in FLAG_CASES if c[0] in SUBPROCESS_FLAG_CASES],
                         ids=[c[0] for c in FLAG_CASES if c[0] in SUBPROCESS_FLAG_CASES])
def test_bad_run_flag_in_a_subprocess(cli_results, request, field, allowed):
    rc, err, stdout, out = cli_results["flag:" + request.node.callspec.id]
    check_error_line(rc, err, field, allowed, stdout)
    assert not out.exists()


def test_missing_theta_and_missing_command(capsys, cli_results):
    rc, err, out, _ = cli_results["missing:theta"]
    check_error_line(rc, err, "--theta", allowed=False, out=out)
    rc, err, out = run_cli_inprocess(capsys, [])
    check_error_line(rc, err, "command", allowed=False, out=out)


@pytest.mark.parametrize("kind", ["existing-file", "below-a-file"])
def test_out_is_not_a_directory(tmp_path, capsys, valid_scene, kind):
    blocker = tmp_path / "blocker"
    blocker.write_text("not a folder")
    out = blocker if kind == "existing-file" else blocker / "sub"
    rc, err, stdout = run_cli_inprocess(capsys, ["run", valid_scene, "--theta", 30, "--photons", 50, "--workers", 1, "--out", out])
    check_error_line(rc, err, "--out", True, stdout)
    assert blocker.read_text() == "not a folder"


def test_plan_bad_polarisation(capsys, valid_scene):
    rc, err, out = run_cli_inprocess(capsys, ["plan", valid_scene, "--polarisation", "circular"])
    check_error_line(rc, err, "--polarisation", True, out)


def test_run_options_reject_bad_values_directly():
    """The same checks guard the Python entry point (run_scene), before any work starts."""
    scene = scene_from_dict(VALID)
    bad = [dict(theta_deg=90.0), dict(theta_deg=-0.0001), dict(theta_deg=float("nan")), dict(theta_deg=True),
           dict(theta_deg=30.0, photons=0), dict(theta_deg=30.0, photons=1.5), dict(theta_deg=30.0, seed=-1),
           dict(theta_deg=30.0, workers=0), dict(theta_deg=30.0, tolerance=0.0), dict(theta_deg=30.0, polarisation="x"),
           dict(theta_deg=30.0, max_interactions=0)]
    for kw in bad:
        with pytest.raises(InputError):
            run_scene(scene, RunOptions(**kw))


# ------------------------------------------------------------------------ simcore table


@pytest.mark.parametrize("grid", GRID_CASES)
def test_table_bad_grid(tmp_path, capsys, cli_results, finished_run, grid):
    csv = tmp_path / "t.csv"
    rc, err, out = run_cli_inprocess(capsys, ["table", finished_run, "--out", csv, "--grid-deg", grid])
    check_error_line(rc, err, "--grid-deg", grid != "abc", out)
    assert not csv.exists()
    if grid in SUBPROCESS_GRID_CASES:
        rc, err, out, csv = cli_results[f"grid:{grid}"]
        check_error_line(rc, err, "--grid-deg", grid != "abc", out)
        assert not csv.exists()


def test_table_on_a_directory_without_a_run(tmp_path, capsys, cli_results):
    csv = tmp_path / "t.csv"
    for d in (tmp_path, tmp_path / "does-not-exist"):
        rc, err, out = run_cli_inprocess(capsys, ["table", d, "--out", csv])
        check_error_line(rc, err, "DIR", False, out)
    assert not csv.exists()
    rc, err, out, csv = cli_results["table:no-run"]  # and in a real process
    check_error_line(rc, err, "DIR", False, out)
    assert not csv.exists()


def test_table_out_in_a_missing_folder(tmp_path, capsys, finished_run):
    rc, err, out = run_cli_inprocess(capsys, ["table", finished_run, "--out", tmp_path / "nope" / "t.csv"])
    check_error_line(rc, err, "--out", False, out)


@pytest.mark.parametrize("kind", ["unwritable", "a-directory"])
def test_table_out_unwritable(tmp_path, capsys, finished_run, kind):
    target = Path("/proc/forbidden.csv") if kind == "unwritable" else tmp_path
    rc, err, out = run_cli_inprocess(capsys, ["table", finished_run, "--out", target])
    check_error_line(rc, err, "--out", False, out)
    assert_no_trusted_output(tmp_path)


def test_table_on_a_corrupt_summary(tmp_path, capsys, finished_run):
    broken = tmp_path / "broken"
    shutil.copytree(finished_run, broken)
    (broken / "summary.json").write_text('{"theta_deg": 30.0, "wavel')  # e.g. a non-atomic writer died
    csv = tmp_path / "t.csv"
    rc, err, out = run_cli_inprocess(capsys, ["table", broken, "--out", csv])
    check_error_line(rc, err, "summary.json", False, out)
    assert not csv.exists()


# ------------------------------------------------------------------------ fuzzed scenes

FUZZ = settings(max_examples=200, derandomize=True, database=None, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

scalars = st.one_of(
    st.none(), st.booleans(), st.integers(-10, 10), st.integers(), st.integers(-(10**400), 10**400),
    st.floats(allow_nan=True, allow_infinity=True), st.floats(-5, 5), st.text(max_size=8),
    st.sampled_from(["dielectric", "conductor", "mirror", "gold", "Au", "aluminum", "both", "polarised", "", "nan"]),
    st.dates(),
)
anything = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.one_of(st.text(max_size=6), st.integers(), st.none()), inner, max_size=4)),
    max_leaves=12)
plausible_number = st.one_of(st.floats(-1, 30), st.integers(-2, 30), st.sampled_from([0, 0.001, 4, 4.0001, 20, 1e-300]))


#: values that have broken validators before: huge integers, non-finite floats, dates, empty containers
nasty = st.sampled_from([10**400, -(10**400), 2**64, 2**63, -1, 0, float("nan"), float("inf"), -float("inf"), 1e-320,
                         1e308, "", " ", "1.5", None, True, [], {}, [[]], [None], {"a": None}])


def _maybe(strategy):
    return st.one_of(strategy, anything)


layer = st.dictionaries(
    st.one_of(st.sampled_from(LAYER_KEYS), st.text(max_size=6)),
    st.one_of(_maybe(plausible_number), st.sampled_from(["dielectric", "conductor", "mirror", "gold", "silver", "copper",
                                                         "aluminium", "unobtainium"]),
              st.lists(plausible_number, max_size=3)),
    max_size=6,
)
scene_dicts = st.one_of(
    st.dictionaries(
        st.one_of(st.sampled_from(SCENE_KEYS), st.text(max_size=6)),
        st.one_of(
            anything,
            st.lists(_maybe(layer), max_size=10),  # layers
            st.lists(_maybe(st.one_of(plausible_number, st.integers(50, 3000))), max_size=4),  # wavelengths
            st.dictionaries(st.sampled_from(["size", "resolution", "waves", "seed", "lower", "x"]),
                            _maybe(st.one_of(plausible_number, st.integers(0, 10000), st.lists(st.integers(0, 100), max_size=3))),
                            max_size=4),  # mesh / sensor
        ),
        max_size=7,
    ),
    anything,
)


@FUZZ
@given(scene_dicts)
def test_fuzzed_scene_dicts_only_raise_input_error(raw):
    try:
        scene = scene_from_dict(raw)
    except InputError as exc:
        text = str(exc)
        assert text and "\n" not in text
        return
    assert isinstance(scene, Scene)
    assert scene.layers and all(1e-3 <= l.alpha_x <= 4 and 1e-3 <= l.alpha_y <= 4 for l in scene.layers)
    assert all(math.isfinite(w) and 100 <= w <= 20000 for w in scene.wavelengths_nm)
    assert all(8 <= r <= 8192 for r in scene.mesh_resolutions())
    assert math.isfinite(scene.patch_size()) and scene.patch_size() > 0


@st.composite
def mutated_valid_scene(draw):
    """The valid scene with one field anywhere replaced by anything (including deletion)."""
    raw = json.loads(json.dumps({**VALID, "layers": [VALID["layers"][0], GOLD]}))
    paths = [("name",), ("layers",), ("wavelengths_nm",), ("polarisation",), ("mesh",), ("sensor",),
             ("layers", 0), ("layers", 1), ("layers", 0, "ior"), ("layers", 0, "roughness"), ("layers", 0, "material"),
             ("layers", 1, "metal"), ("layers", 1, "roughness"), ("wavelengths_nm", 0), ("mesh", "resolution"),
             ("mesh", "size"), ("sensor", "resolution"), ("sensor", "lower"), ("mesh", "seed"), ("mesh", "waves")]
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(paths))
        node = raw
        try:
            for key in path[:-1]:
                node = node[key]
            if draw(st.booleans()) and isinstance(node, dict):
                node.pop(path[-1], None)
            else:
                node[path[-1]] = draw(st.one_of(nasty, anything))
        except (KeyError, IndexError, TypeError):
            pass
    return raw


@FUZZ
@given(mutated_valid_scene())
def test_mutated_valid_scenes_only_raise_input_error(raw):
    try:
        scene_from_dict(raw)
    except InputError:
        pass


SCENE_TEMPLATE = """name: {name}
layers:
  - {{material: dielectric, ior: {ior}, roughness: {roughness}}}
  - {{material: conductor, metal: {metal}, roughness: [{roughness}, 0.2]}}
wavelengths_nm: [{wl}, 600]
polarisation: {pol}
mesh: {{resolution: {res}, size: {size}, seed: {seed}}}
sensor: {{resolution: {sres}, lower: {lower}}}
"""
TEMPLATE_DEFAULTS = {"name": "fuzz", "ior": "1.5", "roughness": "0.3", "metal": "gold", "wl": "540", "pol": "both",
                     "res": "32", "size": "40", "seed": "7", "sres": "32", "lower": "false"}
#: YAML scalars that the YAML parser or a validator may choke on
YAML_TOKENS = ["2001-13-45", "2001-02-30", "2001-02-03", "2001-02-03 25:61:00", "!!int abc", "!!float x", "!!bool maybe",
               "!!timestamp 1", "!!binary x", "!!set {a}", "!!omap [a]", "!!str", "!!null x", "!!python/none",
               "1" + "0" * 400, "-1" + "0" * 400, "1e400", "-1e400", ".nan", ".inf", "-.inf", "0x1F", "0o17", "0b101",
               "1_000", "190:20:30", "~", "null", "yes", "no", "on", "''", "[]", "{}", "[" * 40 + "]" * 40,
               "&x 1", "*undefined", "@", "`", "%", "a: b", "- x", "\"\\xZZ\"", "'unterminated", "1.5.5", "+.5", "-0"]


@st.composite
def templated_scene_text(draw):
    """A valid scene file with one to three values replaced by awkward YAML tokens."""
    values = dict(TEMPLATE_DEFAULTS)
    for key in draw(st.lists(st.sampled_from(sorted(values)), min_size=1, max_size=3, unique=True)):
        values[key] = draw(st.sampled_from(YAML_TOKENS))
    return SCENE_TEMPLATE.format(**values)


yaml_texts = st.one_of(
    templated_scene_text(),
    templated_scene_text(),
    st.text(max_size=120),
    st.builds(lambda v: yaml.safe_dump(v), scene_dicts.filter(lambda v: not isinstance(v, float) or math.isfinite(v))),
    st.lists(st.sampled_from([
        "layers:", "  - {material: dielectric, ior: 1.5, roughness: 0.3}", "  - {material: conductor, metal: gold, roughness: .nan}",
        "name: 2001-13-45", "name: 2001-02-03", "mesh: {resolution: 1" + "0" * 40 + "}", "mesh: {resolution: !!int abc}",
        "wavelengths_nm: [540, !!float x]", "sensor: {resolution: 32, lower: yes}", "polarisation: [", "? [1, 2]", ": x",
        "&a [*a]", "layers: *b", "- 1", "\t", "%YAML 1.1", "---", "...", "!!python/object:os.system x", "{", "'", "\"\\x\"",
        "wavelengths_nm: " + "[" * 200 + "]" * 200,
    ]), max_size=6).map("\n".join),
)


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


@settings(max_examples=120, derandomize=True, database=None, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture, HealthCheck.data_too_large])
@given(text=yaml_texts)
def test_fuzzed_scene_files_never_raise_in_the_cli(fuzz_dir, capsys, text):
    path = fuzz_dir / "fuzz.yaml"
    path.write_bytes(text.encode("utf-8", errors="replace"))
    try:
        load_scene(path)
    except InputError:
        pass
    rc = cli.main(["plan", str(path)])  # would raise (a traceback in the console script) on anything else
    cap = capsys.readouterr()
    assert rc in (0, 2)
    if rc == 2:
        assert len(cap.err.strip().splitlines()) == 1 and cap.err.startswith("simcore: error: ")


# ------------------------------------------------------------------------ killed runs (atomic writes)


def _default_sigint():
    """In the child: Ctrl-C as in a terminal, even when the tests run as a background job
    (whose children inherit SIGINT ignored, so Python would not install its handler)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start_long_run(scene, out):
    cmd = [sys.executable, "-m", "simcore.cli", "run", str(scene), "--theta", "60", "--photons", str(10**8),
           "--workers", "1", "--out", str(out)]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=ENV, text=True,
                            preexec_fn=_default_sigint)


def _wait_until_tracing(proc, out, timeout=60.0):
    t0 = time.monotonic()
    while not out.exists():  # the folder is made after validation, right before the mesh and tracing
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t0 < timeout
        time.sleep(0.05)
    time.sleep(1.0)
    assert proc.poll() is None, proc.communicate()


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT], ids=["SIGKILL", "SIGINT"])
def test_killed_run_leaves_nothing_a_later_step_trusts(tmp_path, capsys, valid_scene, sig):
    out = tmp_path / "out"
    proc = _start_long_run(valid_scene, out)
    try:
        _wait_until_tracing(proc, out)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    if sig == signal.SIGKILL:
        assert proc.returncode == -signal.SIGKILL
    else:
        # the message, then death by SIGINT (simcore.cli.entry_point)
        assert proc.returncode == -signal.SIGINT and "Traceback" not in err, (proc.returncode, err)
        assert err.strip().splitlines() == ["simcore: interrupted"], err
    assert_no_trusted_output(out)
    # and the next step refuses the folder with one line
    rc, err, stdout = run_cli_inprocess(capsys, ["table", out, "--out", tmp_path / "t.csv"])
    check_error_line(rc, err, "DIR", False, stdout)
    assert not (tmp_path / "t.csv").exists()


KILL_BETWEEN_WRITES = r"""
import os, signal, sys
import simcore.run as run
def die(*a, **k):
    os.kill(os.getpid(), signal.SIGKILL)
run.write_json = die   # killed after sensor.exr was renamed into place, before summary.json
from simcore import cli
sys.exit(cli.main(sys.argv[1:]))
"""


def test_killed_between_the_two_writes_over_an_earlier_run(tmp_path, valid_scene):
    """A run folder that already holds a finished run (theta 30) is rerun (theta 60) and the
    process dies after ``sensor.exr`` is in place but before ``summary.json`` is: the folder must
    not pair the new sensor with the old summary (a later step would trust the pair)."""
    out = tmp_path / "out"
    run_scene(scene_from_dict(VALID), RunOptions(theta_deg=30.0, photons=500, workers=1), out)
    old_exr = (out / "sensor.exr").read_bytes()
    old_summary = json.loads((out / "summary.json").read_text())
    p = subprocess.run([sys.executable, "-c", KILL_BETWEEN_WRITES, "run", str(valid_scene), "--theta", "60",
                        "--photons", "500", "--workers", "1", "--out", str(out)],
                       capture_output=True, text=True, env=ENV, timeout=120)
    assert p.returncode == -signal.SIGKILL, p.stderr
    summary, exr = out / "summary.json", out / "sensor.exr"
    if summary.exists() and exr.exists():
        s = json.loads(summary.read_text())
        matches_old = s == old_summary
        assert matches_old == (exr.read_bytes() == old_exr), (
            "summary.json and sensor.exr come from different runs: "
            f"summary theta={s['theta_deg']}, sensor.exr {'old' if exr.read_bytes() == old_exr else 'new'}")


# ------------------------------------------------------------------------ interrupted snakemake campaign

SMOKE_TARGET = "results/merged/campaign/sim01/theta60"


def _snakemake(workdir, *extra, timeout=300, popen=False):
    targets = [] if "--unlock" in extra else [f"{SMOKE_TARGET}/summary.json"]
    cmd = [require_program("snakemake"), *targets, "-s", str(REPO / "Snakefile"), "-d", str(workdir),
           "--cores", "1", *extra, "--config", "preset=smoke", "outdir=results",
           "campaign={sims: {sim01: [60]}}"]  # one entry: its round-1 chunks, the checkpoint, round 2, the merge
    if popen:
        return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=ENV, start_new_session=True)
    p = subprocess.run(cmd, capture_output=True, text=True, env=ENV, timeout=timeout)
    assert p.returncode == 0, p.stderr[-3000:]
    return p


def _campaign_dir(tmp_path, name):
    d = tmp_path / name
    d.mkdir()
    (d / "configs").symlink_to(REPO / "configs")  # the rules read configs/scenes/<scene>.yaml relative to -d
    return d


def _drop_timing(obj):
    if isinstance(obj, dict):
        return {k: _drop_timing(v) for k, v in obj.items() if k != "timing"}
    if isinstance(obj, list):
        return [_drop_timing(v) for v in obj]
    return obj


def _outputs(workdir):
    """Every result file of the target (merged and chunk runs): comparable content, timings dropped."""
    from simcore.sensor import read_exr

    out = {}
    for path in sorted((workdir / "results").rglob("*")):
        rel = str(path.relative_to(workdir))
        if path.is_dir() or "/logs/" in rel or "/benchmarks/" in rel or path.name.startswith("."):
            continue  # logs and Snakemake's per-job timing records differ between any two runs
        if path.suffix == ".json":
            out[rel] = _drop_timing(json.loads(path.read_text()))
        elif path.suffix == ".exr":
            out[rel] = {k: v.tobytes() for k, v in read_exr(path).items()}
        elif path.suffix == ".npz":
            with np.load(path) as z:
                out[rel] = {k: z[k].tobytes() for k in z.files}
        else:
            out[rel] = path.read_bytes()
    return out


def test_interrupted_snakemake_campaign_resumes_to_identical_outputs(tmp_path):
    """Smoke preset, one scene x angle (scene -> 2 simulate chunks -> estimate -> the allocation
    checkpoint -> the chunks of round 2 -> merge): a campaign killed
    (SIGKILL to snakemake and its jobs) after the first chunk, then unlocked and resumed, ends
    with the same outputs as an uninterrupted campaign."""
    clean = _campaign_dir(tmp_path, "uninterrupted")
    _snakemake(clean)
    reference = _outputs(clean)
    assert f"{SMOKE_TARGET}/summary.json" in reference and f"{SMOKE_TARGET}/sensor.exr" in reference

    broken = _campaign_dir(tmp_path, "interrupted")
    proc = _snakemake(broken, popen=True)
    try:
        t0 = time.monotonic()
        while not list((broken / "results" / "runs").rglob("summary.json")):
            assert proc.poll() is None, "campaign ended before it could be interrupted"
            assert time.monotonic() - t0 < 120
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGKILL)  # the session we started: snakemake and its running job
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert not (broken / SMOKE_TARGET / "summary.json").exists()
    for run_dir in (broken / "results" / "runs").rglob("chunk*"):  # nothing half-written is trusted
        names = {p.name for p in run_dir.iterdir()}
        assert "summary.json" not in names or "sensor.exr" in names, names
    _snakemake(broken, "--unlock")
    _snakemake(broken, "--rerun-incomplete")
    resumed = _outputs(broken)
    assert sorted(resumed) == sorted(reference)
    for key in reference:
        assert resumed[key] == reference[key], key
