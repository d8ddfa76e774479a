"""scripts/compare_merged.py: the identity check between a SLURM run and a local run."""

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from simcore.sensor import write_exr

_SPEC = importlib.util.spec_from_file_location(
    "compare_merged", Path(__file__).resolve().parents[1] / "scripts" / "compare_merged.py"
)
cm = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(cm)


def _make_run(outdir: Path, seed=7):
    """A minimal campaign outdir: two merged cases with summary.json, sensor.exr and halves.npz."""
    rng = np.random.default_rng(seed)
    for case in ("campaign/sim01/theta60", "campaign/sim07/theta60"):
        d = outdir / "merged" / case
        d.mkdir(parents=True)
        summary = {
            "scene": case.split("/")[1],
            "theta_deg": 60.0,
            "energy": {"pol": {"R_multi": [0.125, float("nan")]}},
            "chunks": [{"dir": f"{outdir}/runs/{case}/chunk{c}", "seed": 11 + c} for c in range(2)],
            "timing": {"total_s": float(rng.uniform(1, 2))},
            "versions": {"numpy": np.__version__},
        }
        (d / "summary.json").write_text(json.dumps(summary))
        write_exr(d / "sensor.exr", {"pol.s0.500nm": rng.random((4, 4), dtype=np.float32),
                                     "nonpol.s0.500nm": rng.random((4, 4), dtype=np.float32)})
        np.savez(d / "halves.npz", pol=rng.random((2, 4, 4, 1)), n_hit=np.array([10, 12]))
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
    # scene, theta_deg, the two R_multi values (NaN equals NaN), two chunks x (dir, seed)
    assert counts["summary_fields"] == 2 * (1 + 1 + 2 + 4)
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
