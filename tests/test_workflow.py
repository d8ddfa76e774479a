"""Fast tests of the campaign workflow (well under 60 s): config validation, a dry run of the
smoke preset, the difference statistics on synthetic images, the chunk merge, helpers."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]
SCHEMA = REPO / "workflow" / "schemas" / "config.schema.yaml"
sys.path.insert(0, str(REPO / "workflow" / "scripts"))

import wfcommon  # noqa: E402
from needs import require_module, require_program  # noqa: E402

from simcore.analysis import difference as dif  # noqa: E402
from simcore.analysis import merge  # noqa: E402

def preset(name="default"):
    cfg = yaml.safe_load((REPO / "configs" / "campaign" / f"{name}.yaml").read_text())
    return cfg


# ----------------------------------------------------------------------------- config
@pytest.mark.parametrize("name", ["default", "smoke", "paper"])
def test_presets_validate(name):
    from snakemake.utils import validate

    validate(preset(name), str(SCHEMA))


@pytest.mark.parametrize(
    "path, value, words",
    [
        (("simulate", "photons_per_chunk"), 0, ["photons_per_chunk", "minimum"]),
        (("targets", "initial_chunks"), 0, ["initial_chunks", "minimum"]),
        (("targets", "rel_half_width"), 0, ["rel_half_width"]),
        (("analysis", "map_grid"), "64", ["map_grid", "integer"]),
        (("campaign", "sims"), {"sim01": [95]}, ["95", "maximum"]),
    ],
)
def test_schema_rejects_bad_values(path, value, words):
    from snakemake.exceptions import WorkflowError
    from snakemake.utils import validate

    cfg = preset("smoke")
    node = cfg
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    with pytest.raises(WorkflowError) as info:
        validate(cfg, str(SCHEMA))
    text = str(info.value)
    for w in words:
        assert w in text


def test_schema_rejects_unknown_key():
    from snakemake.exceptions import WorkflowError
    from snakemake.utils import validate

    cfg = preset("smoke")
    cfg["simulate"]["photon"] = 10
    with pytest.raises(WorkflowError):
        validate(cfg, str(SCHEMA))


def _snakemake(*args, timeout=120):
    return subprocess.run([require_program("snakemake"), "-n", "--nolock", "--quiet", *args], cwd=REPO, capture_output=True, text=True, timeout=timeout)


def test_workflow_reports_bad_config_clearly():
    proc = _snakemake("--config", "preset=smoke", "simulate={photons_per_chunk: 0}")
    assert proc.returncode != 0
    text = proc.stdout + proc.stderr
    assert "bad config" in text and "simulate.photons_per_chunk" in text and "minimum" in text


@pytest.mark.parametrize("args, words", [
    (["profile=smoke"], ["unknown key 'profile'", "--config preset=smoke"]),
    (["preset=nosuch"], ["preset", "'nosuch'", "smoke"]),
])
def test_workflow_names_the_preset_key(args, words):
    proc = _snakemake("--config", *args)
    assert proc.returncode != 0
    text = proc.stdout + proc.stderr
    assert all(w in text for w in words), text[-2000:]


def test_dry_run_smoke_preset():
    proc = _snakemake("--config", "preset=smoke")
    assert proc.returncode == 0, proc.stderr[-2000:]


# ----------------------------------------------------------------------------- helpers
def test_chunk_seed_is_deterministic_and_distinct():
    a = wfcommon.chunk_seed("sim07", "60", 0)
    assert a == wfcommon.chunk_seed("sim07", "60", 0)
    seeds = {wfcommon.chunk_seed(s, t, c) for s in ("sim01", "sim07") for t in ("10", "60", "0.5rad") for c in range(4)}
    assert len(seeds) == 24 and all(0 <= s < 2**63 for s in seeds)


def test_the_master_seed_changes_every_chunk_and_surface_and_none_keeps_the_default():
    import hashlib

    key = hashlib.sha256(b"sim01|65|3").digest()
    assert wfcommon.chunk_seed("sim01", "65", 3) == wfcommon.chunk_seed("sim01", "65", 3, None) == int.from_bytes(key[:8], "big") >> 1
    runs = [{wfcommon.chunk_seed(s, t, c, m) for s in ("sim01", "sim07") for t in ("10", "60") for c in range(4)}
            for m in (None, 1, 2)]
    assert all(len(r) == 16 for r in runs) and not (runs[0] & runs[1] or runs[0] & runs[2] or runs[1] & runs[2])
    assert wfcommon.mesh_seed("sim01", None) is None
    meshes = {wfcommon.mesh_seed(s, m) for s in ("sim01", "sim07") for m in (1, 2, 3)}
    assert len(meshes) == 6 and all(0 <= m < 2**31 for m in meshes)
    raw = wfcommon.read_scene_yaml(REPO / "configs" / "scenes" / "sim07.yaml")
    settings = wfcommon.mesh_variant_settings("campaign", {"resolution": None, "factor": 1.0}, wfcommon.mesh_seed("sim07", 1))
    assert wfcommon.derive_scene(raw, settings, None, "sim07")["mesh"]["seed"] == wfcommon.mesh_seed("sim07", 1)
    default = wfcommon.derive_scene(raw, wfcommon.mesh_variant_settings("campaign", {"resolution": None, "factor": 1.0}), None, "sim07")
    assert default["mesh"].get("seed") == raw.get("mesh", {}).get("seed")  # the scene's own realisation


def test_theta_wildcards():
    assert wfcommon.theta_degrees("60") == 60.0
    assert wfcommon.theta_degrees("0.5rad") == pytest.approx(np.degrees(0.5))
    assert wfcommon.theta_label(60) == "60" and wfcommon.theta_label(56.5) == "56.5"


def test_derive_scene_overrides():
    raw = wfcommon.read_scene_yaml(REPO / "configs" / "scenes" / "sim07.yaml")
    out = wfcommon.derive_scene(raw, {"resolution": 64, "factor": 1.0}, 32, "sim07")
    assert out["mesh"]["resolution"] == [64, 64] and out["sensor"]["resolution"] == 32
    full = wfcommon.derive_scene(raw, {"resolution": None, "factor": 1.0}, None, "sim07")
    half = wfcommon.derive_scene(raw, {"resolution": None, "factor": 0.5}, None, "sim07")
    assert [2 * h for h in half["mesh"]["resolution"]] == pytest.approx(full["mesh"]["resolution"], abs=16)
    assert half["mesh"]["size"] == full["mesh"]["size"]  # same surface, coarser sampling


def test_heitz_entries_cover_the_tables():
    entries = wfcommon.heitz_entries()
    assert len(entries) == 12 + 15
    for e in entries:
        assert (REPO / "configs" / "scenes" / f"{e['scene']}.yaml").exists()


# ----------------------------------------------------------------------------- difference
def lobe(grid=16, k=3):
    x, y, inside, _ = dif.pixel_directions(grid)
    f = np.exp(-((x - 0.3) ** 2 + y**2) / 0.05)[..., None] * np.ones(k)
    return np.where(inside[..., None], f, 0.0)


def test_rebin_averages_inside_pixels_only():
    r, g = 8, 2
    img = np.arange(r * r, dtype=float).reshape(r, r)
    inside = np.ones((r, r), bool)
    inside[0, 0] = False
    out, valid = dif.rebin(img, g, inside)
    block = img[:4, :4].ravel()[1:]
    assert out[0, 0] == pytest.approx(block.mean())
    assert out[1, 1] == pytest.approx(img[4:, 4:].mean())
    assert valid.all()
    with pytest.raises(ValueError):
        dif.rebin(img, 3, inside)


def test_difference_statistics_on_synthetic_images():
    f_pol = lobe()
    rel = np.array([0.02, 0.04, 0.09])  # known DM per wavelength in the lobe
    f_nonpol = f_pol * (1 + rel)
    stats, maps = dif.analyse_images(f_pol, f_nonpol, thresholds=(0.01, 0.05, 0.1))
    sig = maps["mask_0.05"]
    assert sig.any()
    assert np.allclose(maps["dm"][sig], rel)
    h = stats["thresholds"]["0.05"]
    assert h["max_adm"] == pytest.approx(rel.mean())
    assert h["max_mdm"] == pytest.approx(rel.max())
    # the mask follows the threshold: more cells at 1 % than at 10 %
    assert stats["thresholds"]["0.01"]["n_cells"] > stats["thresholds"]["0.1"]["n_cells"]


def test_difference_on_rim_only_and_thresholds():
    f_pol = lobe(32, 1)
    peak = f_pol.max()
    rim = (f_pol[..., 0] > 0.02 * peak) & (f_pol[..., 0] < 0.08 * peak)
    f_nonpol = f_pol.copy()
    f_nonpol[rim] *= 1.2
    stats, _ = dif.analyse_images(f_pol, f_nonpol, thresholds=(0.01, 0.05, 0.1))
    assert stats["thresholds"]["0.01"]["max_adm"] == pytest.approx(0.2)
    assert stats["thresholds"]["0.1"]["max_adm"] == pytest.approx(0.0)
    assert stats["rim_mean_adm"] > stats["core_mean_adm"] == 0.0


def test_paired_noise_floor():
    f_pol = lobe(16, 2)
    f_nonpol = f_pol * 0.9  # true DM 0.1
    delta = 0.01 * f_pol  # half A and B disagree by +-delta in the paired difference
    d = f_pol - f_nonpol
    halves = {"n_hit": np.array([100.0, 100.0]),
              "pol": np.stack([f_pol, f_pol]),
              "nonpol": np.stack([f_pol - (d + delta), f_pol - (d - delta)])}
    stats, _ = dif.analyse_images(f_pol, f_nonpol, halves)
    h = stats["thresholds"]["0.05"]
    # e = (d_A - d_B) sqrt(N_A N_B) / (N_A + N_B) = 2 delta / 2
    assert h["noise_paired_adm"] == pytest.approx(0.01)
    assert h["noise_unpaired_adm"] == pytest.approx(0.0)
    assert h["significant_adm"] and h["ratio_adm"] == pytest.approx(10.0)
    same = {"n_hit": halves["n_hit"], "pol": halves["pol"], "nonpol": np.stack([f_nonpol, f_nonpol])}
    assert dif.analyse_images(f_pol, f_nonpol, same)[0]["thresholds"]["0.05"]["noise_paired_adm"] == 0.0


def test_single_scatter_check():
    f = lobe(16, 2)
    # the check reads the single-scattering pair, not the full images, and only inside the lobe
    # (f_pol >= 1 % of its peak): a 3 % deficit in one wavelength inside, 50 % outside the lobe
    f_nonpol = f.copy()
    f_nonpol[..., 1] *= 0.97
    tail = (f[..., 0] > 0) & (f[..., 0] < 0.005 * f[..., 0].max())
    assert tail.any()
    f_nonpol[tail] *= 0.5
    stats, _ = dif.analyse_images(f, f * 1.1, single=(f, f_nonpol))
    assert stats["single_scatter_max_dm"] == pytest.approx(0.03, rel=1e-12)
    same, _ = dif.analyse_images(f, f * 1.1, single=(f, f.copy()))
    assert same["single_scatter_max_dm"] == 0.0


# ----------------------------------------------------------------------------- merge
def fake_run(path: Path, value: float, n_hit: int, seed: int, k=(540.0,)):
    from simcore.sensor import write_exr

    path.mkdir(parents=True)
    r = 8
    ch = {}
    for wl in k:
        tag = f"{wl:g}nm"
        for mode in ("pol", "nonpol"):
            for order, scale in (("single.", 0.25), ("multi.", 0.75), ("", 1.0)):
                ch[f"{mode}.{order}S0.{tag}"] = np.full((r, r), value * scale, np.float32)
    write_exr(path / "sensor.exr", ch)
    energy = {m: {"R_single": [0.1 * value], "R_multi": [0.2], "T_single": [0.3], "T_multi": [0.0]} for m in ("pol", "nonpol")}
    counters = {"launched": n_hit + 1, "hit": n_hit, "missed": 1, "sensor_up": n_hit, "sensor_down": 0,
                "discarded_down": 0, "lost_sideways": 0, "absorbed": 0, "bounce_capped": 0}
    summary = {"scene": "fake", "layers": ["dielectric(ior=1.5) alpha=0.1"], "theta_deg": 30.0, "photons": n_hit + 1,
               "seed": seed, "wavelengths_nm": list(k), "counters": counters, "energy": energy,
               "mesh": {"resolutions": [64]}, "sensor": {"resolution": r}, "timing": {"total_s": 1.0, "trace_s": 0.5}}
    (path / "summary.json").write_text(json.dumps(summary))
    return path


def test_merge_weights_by_hits(tmp_path):
    dirs = [fake_run(tmp_path / "c0", 1.0, 100, 1), fake_run(tmp_path / "c1", 3.0, 300, 2),
            fake_run(tmp_path / "c2", 2.0, 100, 3)]
    out = tmp_path / "merged"
    summary = merge.merge_runs(dirs, out)
    from simcore.sensor import read_exr

    ch = read_exr(out / "sensor.exr")
    expect = (100 * 1.0 + 300 * 3.0 + 100 * 2.0) / 500
    assert np.allclose(ch["pol.S0.540nm"], expect)
    assert np.allclose(ch["nonpol.multi.S0.540nm"], 0.75 * expect)
    assert summary["counters"]["hit"] == 500 and summary["counters"]["launched"] == 503
    assert summary["photons"] == 503 and summary["seeds"] == [1, 2, 3]
    assert summary["energy"]["nonpol"]["R_single"][0] == pytest.approx(0.1 * expect)
    h = np.load(out / "halves.npz")
    # half A = chunks 0, 2 (200 hits, mean 1.5); half B = chunk 1
    assert np.allclose(h["pol"][0], 1.5) and np.allclose(h["pol"][1], 3.0)
    assert list(h["n_hit"]) == [200, 300]
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk["counters"] == summary["counters"]


def test_merge_rejects_repeated_seed_and_mismatch(tmp_path):
    a = fake_run(tmp_path / "a", 1.0, 10, 5)
    b = fake_run(tmp_path / "b", 1.0, 10, 5)
    with pytest.raises(ValueError, match="seed"):
        merge.merge_runs([a, b], tmp_path / "m")
    c = fake_run(tmp_path / "c", 1.0, 10, 6, k=(540.0, 580.0))
    with pytest.raises(ValueError):
        merge.merge_runs([a, c], tmp_path / "m2")


def test_energy_standard_errors():
    chunks = [{"hit": 100, "energy": {"nonpol": {"R_single": [x]}}} for x in (0.1, 0.3)]
    s = {"counters": {"hit": 200}, "energy": {"nonpol": {"R_single": [0.2]}}, "chunks": chunks}
    se = merge.energy_standard_errors(s)["R_single"]
    assert se["se_binomial"] == pytest.approx(np.sqrt(0.2 * 0.8 / 200))
    assert se["se_chunks"] == pytest.approx(np.sqrt(0.5 * 0.01 + 0.5 * 0.01))


# ----------------------------------------------------------------------------- colour
def test_white_lambertian_is_white():
    from simcore.analysis import colour as col

    wl = [380, 420, 460, 500, 540, 580, 620, 660, 700]
    xyz = col.spectral_to_xyz(np.full((1, len(wl)), 1 / np.pi), wl)
    assert xyz[0, 1] == pytest.approx(1.0)
    rgb = col.xyz_to_srgb(xyz)
    assert np.all(rgb > 0.85)  # near white (9 samples of the CMFs)


def test_cmf_table_matches_colour_science():
    require_module("colour")
    from simcore.analysis import colour as col

    wl = [380, 460, 540, 620, 700]
    a = col.spectral_weights(wl, "colour")
    col._table.cache_clear()
    b = col.spectral_weights(wl, "table")
    col._table.cache_clear()
    assert np.allclose(a, b, rtol=1e-4, atol=1e-8)


def test_projected_lobe_statistics():
    f = lobe(16, 2)
    _, _, _, cos_t = dif.pixel_directions(16)
    stats, maps = dif.analyse_images(f, f * 1.05, f_projected=f * cos_t[..., None])
    assert stats["thresholds_projected"]["0.05"]["max_adm"] == pytest.approx(0.05)
    assert "proj_mask_0.05" in maps


def test_trend_verdicts_compare_intervals():
    import summary

    assert summary._greater((0.10, 0.09, 0.11), (0.05, 0.04, 0.06)) == "yes"
    assert summary._greater((0.10, 0.05, 0.15), (0.08, 0.07, 0.09)) == "inconclusive"  # overlapping
    assert summary._greater((0.05, 0.04, 0.06), (0.10, 0.09, 0.11)) == "no"
    assert summary._combine(["yes", "inconclusive"]) == "yes"
    assert summary._combine(["inconclusive"]) == "inconclusive"
    assert summary._combine(["yes", "no"]) == "no"


def test_verdict_on_the_paper_is_judged_by_the_interval():
    import summary

    assert summary.verdict(0.225, 0.235, 0.10, 0.14) == "lower"
    assert summary.verdict(0.045, 0.055, 0.06, 0.08) == "higher"
    assert summary.verdict(0.065, 0.075, 0.06, 0.08) == "agrees"
    assert summary.verdict(0.045, 0.055, 0.052, 0.056) == "agrees"  # overlaps the printed value's rounding only
    assert summary.verdict(0.065, 0.075, 0.06, 0.08, answered=False) == "uninformative"  # an unanswered angle
    assert summary.verdict(0.0075, 0.0085, 0.001, 0.012) == "uninformative"  # wider than the paper's value
    assert summary.verdict(float("nan"), float("nan"), 0.06, 0.08) == ""


def test_the_papers_values_stand_for_their_last_printed_digit(tmp_path):
    import summary

    csv = tmp_path / "paper.csv"
    csv.write_text("sim,theta_deg,layers,paper_max_adm,paper_max_mdm,note\n"
                   "a,,x,0.23,,n\nb,,x,0.008,0.02,n\nc,,x,0.10,0.025,n\n")
    p = summary.read_paper(csv).set_index("sim")
    assert p.loc["a", "paper_adm_lo"] == pytest.approx(0.225) and p.loc["a", "paper_adm_hi"] == pytest.approx(0.235)
    assert p.loc["b", "paper_adm_lo"] == pytest.approx(0.0075) and p.loc["b", "paper_mdm_hi"] == pytest.approx(0.025)
    assert p.loc["c", "paper_adm_hi"] == pytest.approx(0.105)  # "0.10": the trailing zero is a printed digit
    assert p.loc["c", "paper_mdm_lo"] == pytest.approx(0.0245)
    assert np.isnan(p.loc["a", "paper_mdm_lo"])


def test_an_entrys_cost_is_the_cpu_time_of_all_its_jobs(tmp_path):
    """summary.entry_cpu_s sums `cpu_time` over the benchmark files of an entry's chunks, estimates,
    merge and difference (common.smk, entry_benchmarks), per entry, and refuses any other file."""
    import summary

    header = "s\th:m:s\tmax_rss\tmax_vms\tmax_uss\tmax_pss\tio_in\tio_out\tmean_load\tcpu_time\n"
    files = {"simulate/campaign/sim01/theta65/chunk0.tsv": 7.25, "simulate/campaign/sim01/theta65/chunk1.tsv": 7.5,
             "estimate/sim01/theta65/chunks1.tsv": 0.5, "estimate/sim01/theta65/chunks2.tsv": 0.625,
             "merge/campaign/sim01/theta65.tsv": 0.25, "difference/sim01/theta65.tsv": 1.5,
             "simulate/campaign/sim01/theta56.5/chunk0.tsv": 3.0, "difference/sim01/theta56.5.tsv": 1.0}
    paths = []
    for rel, cpu in files.items():
        path = tmp_path / "benchmarks" / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(header + f"9.9\t0:00:09\t1\t1\t1\t1\t0\t0\t50\t{cpu}\n")
        paths.append(path)
    assert summary.entry_cpu_s(paths) == {"sim01/theta65": 17.625, "sim01/theta56.5": 4.0}
    other = tmp_path / "benchmarks" / "decision_map" / "x" / "theta60.tsv"
    other.parent.mkdir(parents=True)
    other.write_text(header + "1\t0:00:01\t1\t1\t1\t1\t0\t0\t50\t1\n")
    with pytest.raises(ValueError, match="not a campaign job's benchmark file"):
        summary.entry_cpu_s(paths + [other])
