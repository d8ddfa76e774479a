"""scripts/compare_merged.py: the identity check between a SLURM run and a local run."""

import importlib.util
import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from simcore.sensor import write_exr

_SPEC = importlib.util.spec_from_file_location(
    "compare_merged", Path(__file__).resolve().parents[1] / "scripts" / "compare_merged.py"
)
cm = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(cm)


SUMMARY_BY_ANGLE = """sim,theta_deg,max_adm,adm_low,adm_high,adm_status,max_mdm,photons,cpu_s,rounds
1,60,0.0123,0.011,0.0135,resolved,,200000,12.5,1
7,60,0.0456,0.04,0.051,bounded,0.0211,400000,31.25,2
"""

SUMMARY_MD = """# Does ignoring polarisation matter? (preset `smoke`)

**1 of 2 entries answered**.

## Every entry

| sim | θ | max ADM [95 %] | status | photons | CPU s | rounds |
|---|---|---|---|---|---|---|
| sim01 | 60 | 1.23 [1.10, 1.35] | resolved | 2e+05 | 12 | 1 |
| sim07 | 60 | 4.56 [4.00, 5.10] | bounded | 4e+05 | 31 | 2 |
"""


def _estimate(case, chunks, half, seed):
    rng = np.random.default_rng(seed)  # the same in both runs: the estimates depend only on the seeds
    value = float(rng.uniform(0.01, 0.05))
    return {"scene": case.split("/")[1], "theta_deg": 60.0, "photons": 100000 * chunks // (2 if half else 1),
            "chunks": chunks, "grids": {"polar": {"lobes": {"0.05": {"adm": {"value": value, "low": value - 0.001,
                                                                              "high": float("nan"), "status": None}}}}},
            "headline": {"grid": "polar", "fraction": 0.05, "answered": False, "photons_needed": 800000},
            "timing": {"cpu_s": float(rng.uniform(1, 2))},
            "chunk_features": {"casts": 1234567.5, "triangles": 2 * 63 ** 2, "traced_channels": 9}}


def _make_run(outdir: Path, seed=7):
    """A minimal campaign outdir: two merged cases with summary.json, sensor.exr and halves.npz; the
    summary tables; the estimates of both entries; one allocation round."""
    rng = np.random.default_rng(seed)
    for case in ("campaign/sim01/theta60", "campaign/sim07/theta60"):
        d = outdir / "merged" / case
        d.mkdir(parents=True)
        summary = {
            "scene": case.split("/")[1],
            "theta_deg": 60.0,
            "energy": {"pol": {"R_multi": [0.125, float("nan")]}},
            "chunks": [{"dir": f"{outdir}/runs/{case}/chunk{c}", "seed": 11 + c} for c in range(2)],
            # measured in a real run (here: random), except the ray casts, the workers and the note
            "timing": {"total_s": float(rng.uniform(1, 2)), "mesh_s": float(rng.uniform(0, 1)),
                       "trace_s": float(rng.uniform(1, 2)), "casts": 2469135, "workers": 1,
                       "note": "sums over chunks (CPU-seconds of the chunk runs)"},
            "versions": {"numpy": np.__version__},
        }
        (d / "summary.json").write_text(json.dumps(summary))
        write_exr(d / "sensor.exr", {"pol.s0.500nm": rng.random((4, 4), dtype=np.float32),
                                     "nonpol.s0.500nm": rng.random((4, 4), dtype=np.float32)})
        np.savez(d / "halves.npz", pol=rng.random((2, 4, 4, 1)), n_hit=np.array([10, 12]))
        est = outdir / "estimates" / case.split("/", 1)[1]
        est.mkdir(parents=True)
        for n, half in ((1, False), (1, True), (2, False)):
            e = _estimate(case, n, half, seed=n + 10 * half)
            (est / f"chunks{n}{'_half' if half else ''}.json").write_text(json.dumps(e, indent=1))
    s = outdir / "summary"
    s.mkdir()
    (s / "summary_by_angle.csv").write_text(SUMMARY_BY_ANGLE)
    (s / "verdict.csv").write_text("sim,paper_adm,adm_5pct,adm_5pct_verdict\nsim01,,0.0123,\nsim07,0.04,0.0456,agrees\n")
    (s / "status_counts.json").write_text(json.dumps(
        {"adm": {"resolved": 1, "bounded": 1, "budget": 0}, "mdm": {"resolved": 0, "bounded": 1, "budget": 0},
         "entries": 2, "answered": 1}, indent=1))
    (s / "summary.md").write_text(SUMMARY_MD)
    (s / "stability.md").write_text("# Doubling the photons\n\n| entry | inside |\n|---|---|\n| sim01/theta60 | yes |\n")
    (s / "cost.png").write_bytes(rng.bytes(16))  # a figure: present in both, content not compared
    r = outdir / "rounds"
    r.mkdir()
    (r / "round1.json").write_text(json.dumps(
        {"sim01/theta60": {"chunks": 1, "next_chunks": 1, "answered": True, "chunk_cpu_s_model": 3.5},
         "sim07/theta60": {"chunks": 1, "next_chunks": 2, "answered": False, "chunk_cpu_s_model": 7.25}}, indent=1))
    return outdir


def _pair(tmp_path):
    a = _make_run(tmp_path / "results" / "slurm-smoke")
    b = _make_run(tmp_path / "results" / "slurm-smoke-local")
    return a, b


def _edit_summary(outdir, case, edit):
    p = outdir / "merged" / case / "summary.json"
    s = json.loads(p.read_text())
    edit(s)
    p.write_text(json.dumps(s))


def test_identical_runs_pass_and_are_counted(tmp_path):
    a, b = _pair(tmp_path)
    counts = cm.compare_trees(a, b)
    assert counts["summary_files"] == 2 and counts["exr_files"] == 2 and counts["npz_files"] == 2
    assert counts["exr_channels"] == 4 and counts["npz_arrays"] == 4
    # scene, theta_deg, the two R_multi values (NaN equals NaN), two chunks x (dir, seed), and in
    # timing the casts, the workers and the note (not total_s, mesh_s, trace_s)
    assert counts["summary_fields"] == 2 * (1 + 1 + 2 + 4 + 3)
    assert counts["timing_fields"] == 2 * 3
    # summary_by_angle.csv: 2 rows x 9 columns (not cpu_s); verdict.csv: 2 rows x 4 columns
    assert (counts["csv_files"], counts["csv_rows"], counts["csv_cells"]) == (2, 4, 2 * 9 + 2 * 4)
    assert (counts["md_files"], counts["md_lines"]) == (2, 11 + 6)
    assert (counts["json_files"], counts["json_fields"]) == (1, 8)  # status_counts.json
    # 6 estimates x (scene, theta_deg, photons, chunks, value, low, high, status, 4 headline fields, 3 features)
    assert (counts["estimate_files"], counts["estimate_fields"]) == (6, 6 * 15)
    assert (counts["round_files"], counts["round_fields"]) == (1, 8)
    assert counts["not_compared"] == ["summary/cost.png"]
    assert cm.main([str(a), str(b)]) == 0


def test_timing_and_versions_are_ignored_but_every_other_field_counts(tmp_path):
    a, b = _pair(tmp_path)

    def retime(s):
        s["timing"]["total_s"] += 100.0
        s["versions"]["numpy"] = "0.0"

    _edit_summary(b, "campaign/sim07/theta60", retime)
    cm.compare_trees(a, b)
    _edit_summary(b, "campaign/sim07/theta60", lambda s: s["energy"]["pol"]["R_multi"].__setitem__(0, np.nextafter(0.125, 1.0)))
    with pytest.raises(cm.Difference, match=r"merged/campaign/sim07/theta60/summary.json/energy/pol/R_multi\[0\]"):
        cm.compare_trees(a, b)


def test_a_path_that_differs_beyond_the_outdir_is_a_difference(tmp_path):
    a, b = _pair(tmp_path)

    def move(s):
        s["chunks"][0]["dir"] = s["chunks"][0]["dir"].replace("/runs/", "/other/")

    _edit_summary(b, "campaign/sim01/theta60", move)
    with pytest.raises(cm.Difference, match=r"chunks\[0\]/dir"):
        cm.compare_trees(a, b)


def test_one_ulp_in_one_exr_channel_is_a_difference(tmp_path):
    a, b = _pair(tmp_path)
    p = b / "merged/campaign/sim01/theta60/sensor.exr"
    ch = cm._read_exr(p)
    ch["pol.s0.500nm"][2, 3] = np.nextafter(ch["pol.s0.500nm"][2, 3], np.float32(2))
    write_exr(p, ch)
    with pytest.raises(cm.Difference, match=r"sensor.exr: channel pol.s0.500nm: 1 element\(s\) differ, first at \(2, 3\)"):
        cm.compare_trees(a, b)
    assert cm.main([str(a), str(b)]) == 1


def test_missing_channel_file_or_array_is_a_difference(tmp_path):
    a, b = _pair(tmp_path)
    p = b / "merged/campaign/sim01/theta60/halves.npz"
    np.savez(p, pol=np.load(p)["pol"])
    with pytest.raises(cm.Difference, match="halves.npz: channels differ \\(n_hit\\)"):
        cm.compare_trees(a, b)
    (b / "merged/campaign/sim01/theta60/halves.npz").unlink()
    with pytest.raises(cm.Difference, match="only in"):
        cm.compare_trees(a, b)


def test_no_merged_results_is_bad_input_not_a_pass(tmp_path):
    (tmp_path / "x" / "merged").mkdir(parents=True)
    (tmp_path / "y" / "merged").mkdir(parents=True)
    with pytest.raises(ValueError, match="no merged summary.json or sensor.exr"):
        cm.compare_trees(tmp_path / "x", tmp_path / "y")
    assert cm.main([str(tmp_path / "x"), str(tmp_path / "nope")]) == 2


def test_the_printed_line_counts_what_was_compared(tmp_path, capsys):
    a, b = _pair(tmp_path)
    assert cm.main([str(a), str(b)]) == 0
    out = capsys.readouterr().out
    assert "2 summary.json (22 fields, 6 of them in timing)" in out
    assert "2 CSV tables (4 rows, 26 cells)" in out and "2 markdown files (17 lines)" in out
    assert "estimates: 6 JSON (90 fields)" in out and "rounds: 1 JSON (8 fields)" in out
    assert "content not compared: summary/cost.png" in out


def _rewrite(path, edit):
    path.write_text(edit(path.read_text()))


def _edit_json(path, edit):
    d = json.loads(path.read_text())
    edit(d)
    path.write_text(json.dumps(d, indent=1))


def test_timing_casts_and_workers_are_compared_wall_clock_fields_are_not(tmp_path):
    a, b = _pair(tmp_path)

    def retime(s):
        s["timing"].update(total_s=1e6, mesh_s=0.0, trace_s=3.5, cast_s=1.0, photon_trace_s=2.0, setup_s=0.5)
        s["timing"]["phase_s"] = {"trace": 1.0}  # as in a chunk's summary.json

    _edit_summary(b, "campaign/sim01/theta60", retime)
    _edit_summary(a, "campaign/sim01/theta60", lambda s: s["timing"].update(cast_s=9.0, phase_s={"x": 2.0}))
    cm.compare_trees(a, b)
    _edit_summary(b, "campaign/sim07/theta60", lambda s: s["timing"].__setitem__("casts", 2469136))
    with pytest.raises(cm.Difference, match=r"^merged/campaign/sim07/theta60/summary.json/timing/casts: 2469135 != 2469136$"):
        cm.compare_trees(a, b)
    _edit_summary(b, "campaign/sim07/theta60", lambda s: s["timing"].update(casts=2469135, workers=2))
    with pytest.raises(cm.Difference, match=r"summary.json/timing/workers: 1 != 2"):
        cm.compare_trees(a, b)
    _edit_summary(b, "campaign/sim07/theta60", lambda s: s["timing"].pop("workers"))
    with pytest.raises(cm.Difference, match=r"summary.json/timing: keys differ \(workers\)"):
        cm.compare_trees(a, b)


def test_one_summary_csv_value_is_a_difference_named_by_row_and_column(tmp_path):
    a, b = _pair(tmp_path)
    _rewrite(b / "summary/summary_by_angle.csv", lambda t: t.replace("0.0456", "0.0457"))
    with pytest.raises(cm.Difference,
                       match=r"^summary/summary_by_angle.csv: row 2 \(sim=7, theta_deg=60\), column max_adm: '0.0456' != '0.0457'$"):
        cm.compare_trees(a, b)
    assert cm.main([str(a), str(b)]) == 1


def test_nan_equals_nan_but_not_a_number_in_a_summary_csv(tmp_path):
    a, b = _pair(tmp_path)
    _rewrite(b / "summary/verdict.csv", lambda t: t.replace("sim01,,", "sim01,0.01,"))
    with pytest.raises(cm.Difference, match=r"summary/verdict.csv: row 1 \(sim=sim01, paper_adm=\), column paper_adm: '' != '0.01'"):
        cm.compare_trees(a, b)


def test_columns_and_rows_of_a_summary_csv_must_agree(tmp_path):
    a, b = _pair(tmp_path)
    p = b / "summary/verdict.csv"
    _rewrite(p, lambda t: t.replace("adm_5pct_verdict", "adm_5pct_status"))
    with pytest.raises(cm.Difference, match=r"summary/verdict.csv: columns differ \(adm_5pct_verdict, adm_5pct_status\)"):
        cm.compare_trees(a, b)
    _rewrite(p, lambda t: t.replace("adm_5pct_status", "adm_5pct_verdict") + "sim09,,0.1,\n")
    with pytest.raises(cm.Difference, match=r"summary/verdict.csv: rows differ \(2 != 3\)"):
        cm.compare_trees(a, b)


def test_the_cpu_seconds_of_the_summary_are_not_compared(tmp_path):
    a, b = _pair(tmp_path)
    _rewrite(b / "summary/summary_by_angle.csv", lambda t: t.replace(",12.5,", ",99.75,"))
    _rewrite(b / "summary/summary.md", lambda t: t.replace("| 2e+05 | 12 |", "| 2e+05 | 100 |"))
    counts = cm.compare_trees(a, b)
    assert counts["csv_files"] == 2 and counts["md_files"] == 2
    assert "cpu_s" in cm.WALL_CLOCK_COLUMNS["summary_by_angle.csv"] and "CPU s" in cm.WALL_CLOCK_COLUMNS["summary.md"]


def test_a_markdown_table_cell_or_line_is_a_difference(tmp_path):
    a, b = _pair(tmp_path)
    p = b / "summary/summary.md"
    _rewrite(p, lambda t: t.replace("| bounded | 4e+05", "| budget | 4e+05"))
    with pytest.raises(cm.Difference, match=r"^summary/summary.md: line 10, column 'status': 'bounded' != 'budget'$"):
        cm.compare_trees(a, b)
    _rewrite(p, lambda t: t.replace("| budget | 4e+05", "| bounded | 4e+05").replace("**1 of 2", "**2 of 2"))
    with pytest.raises(cm.Difference, match=r"summary/summary.md: line 3: "):
        cm.compare_trees(a, b)
    _rewrite(b / "summary/stability.md", lambda t: t.replace("| yes |", "| **no** |"))
    _rewrite(p, lambda t: t.replace("**2 of 2", "**1 of 2"))
    with pytest.raises(cm.Difference, match=r"summary/stability.md: line 5, column 'inside': 'yes' != '\*\*no\*\*'"):
        cm.compare_trees(a, b)


def test_status_counts_json_is_compared(tmp_path):
    a, b = _pair(tmp_path)
    _edit_json(b / "summary/status_counts.json", lambda d: d["adm"].update(resolved=2, bounded=0))
    with pytest.raises(cm.Difference, match=r"^summary/status_counts.json/adm/bounded: 1 != 0$"):
        cm.compare_trees(a, b)


def test_an_estimate_is_compared_but_not_its_cpu_seconds(tmp_path):
    a, b = _pair(tmp_path)
    p = b / "estimates/sim07/theta60/chunks2.json"
    _edit_json(p, lambda d: d["timing"].update(cpu_s=1e6))
    cm.compare_trees(a, b)
    low = json.loads(p.read_text())["grids"]["polar"]["lobes"]["0.05"]["adm"]["low"]
    _edit_json(p, lambda d: d["grids"]["polar"]["lobes"]["0.05"]["adm"].update(low=float(np.nextafter(low, 1.0))))
    with pytest.raises(cm.Difference, match=r"^estimates/sim07/theta60/chunks2.json/grids/polar/lobes/0.05/adm/low: "):
        cm.compare_trees(a, b)
    _edit_json(p, lambda d: d["grids"]["polar"]["lobes"]["0.05"]["adm"].update(low=low))
    cm.compare_trees(a, b)
    _edit_json(b / "estimates/sim01/theta60/chunks1_half.json", lambda d: d["chunk_features"].update(casts=1234568.5))
    with pytest.raises(cm.Difference,
                       match=r"^estimates/sim01/theta60/chunks1_half.json/chunk_features/casts: 1234567.5 != 1234568.5$"):
        cm.compare_trees(a, b)


def test_a_round_is_compared(tmp_path):
    a, b = _pair(tmp_path)
    _edit_json(b / "rounds/round1.json", lambda d: d["sim07/theta60"].update(next_chunks=3))
    with pytest.raises(cm.Difference, match=r"^rounds/round1.json/sim07/theta60/next_chunks: 2 != 3$"):
        cm.compare_trees(a, b)


def test_a_file_in_one_run_only_is_a_difference_in_every_folder(tmp_path):
    a, b = _pair(tmp_path)
    for extra in ("summary/extra.csv", "estimates/sim01/theta60/chunks3.json", "rounds/round2.json"):
        (b / extra).write_text("{}")
        with pytest.raises(cm.Difference, match=rf"^{re.escape(extra)}: only in {re.escape(str(b))}"):
            cm.compare_trees(a, b)
        (b / extra).unlink()
    cm.compare_trees(a, b)


def test_rounds_may_be_absent_from_both_runs_but_not_from_one(tmp_path):
    a, b = _pair(tmp_path)
    shutil.rmtree(b / "rounds")
    with pytest.raises(cm.Difference, match=r"^rounds/: only in"):
        cm.compare_trees(a, b)
    shutil.rmtree(a / "rounds")
    assert cm.compare_trees(a, b)["round_files"] == 0


@pytest.mark.parametrize("remove, message", [
    ("summary", "summary: no such directory"),
    ("estimates", "estimates: no such directory"),
    ("summary/*.csv", "no summary table"),
    ("estimates/*/*/*.json", "no interval estimate"),
])
def test_no_summary_tables_or_estimates_is_bad_input_not_a_pass(tmp_path, capsys, remove, message):
    a, b = _pair(tmp_path)
    for run in (a, b):
        for p in run.glob(remove):
            shutil.rmtree(p) if p.is_dir() else p.unlink()
    with pytest.raises(ValueError, match=message):
        cm.compare_trees(a, b)
    assert cm.main([str(a), str(b)]) == 2
    assert message in capsys.readouterr().err


def test_a_copy_of_a_run_equals_it_though_its_paths_name_the_original(tmp_path):
    a = _make_run(tmp_path / "smokeA")
    b = shutil.copytree(a, tmp_path / "smokeB")
    assert json.loads((b / "merged/campaign/sim01/theta60/summary.json").read_text())["chunks"][0]["dir"].startswith(str(a))
    assert cm.main([str(a), str(b)]) == 0
