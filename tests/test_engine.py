"""The engine's entry point (simcore/engine.py): simulate(scene, plan, options) -> RunResult."""

import dataclasses

import numpy as np
import pytest

from simcore.engine import RunOptions, RunResult, batch_s0, simulate
from simcore.errors import InputError
from simcore.plan import make_plan
from simcore.run import run_scene
from simcore.scene import scene_from_dict


def _scene():
    return scene_from_dict({
        "name": "e", "wavelengths_nm": [550], "polarisation": "both", "sensor": {"resolution": 16},
        "mesh": {"resolution": 32},
        "layers": [{"material": "conductor", "metal": "gold", "roughness": 0.3}],
    })


def _opts(**kw):
    return RunOptions(**{"theta_deg": 45.0, "photons": 4 * 256, "seed": 3, "workers": 1, "chunk_photons": 256, **kw})


def _without_timing(summary):
    return {k: v for k, v in summary.items() if k not in ("timing", "_images")}


def test_simulate_returns_what_run_scene_writes_and_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    scene, opts = _scene(), _opts(batch_images=True)
    result = simulate(scene, make_plan(scene), opts)
    assert isinstance(result, RunResult) and list(tmp_path.iterdir()) == []
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.summary = {}
    assert "_images" not in result.summary
    summary = run_scene(scene, opts)
    assert _without_timing(result.summary) == _without_timing(summary)
    assert set(result.summary["timing"]) == set(summary["timing"])
    for side in summary["_images"]:
        for mode, img in summary["_images"][side].items():
            np.testing.assert_array_equal(result.images[side][mode], img)
    # 4 chunks fill 4 of the sum slots: one batch each, their hits add up to the run's
    assert len(result.sums.batches) == 4
    assert sum(b[0] for b in result.sums.batches) == result.summary["counters"]["hit"]
    n_hit, pol, nonpol = batch_s0(result.sums)
    assert n_hit == result.summary["counters"]["hit"] and pol.shape == nonpol.shape == (16, 16, 1)


def test_simulate_keeps_no_batches_unless_asked():
    scene = _scene()
    assert simulate(scene, make_plan(scene), _opts()).sums.batches == []


def test_simulate_rejects_bad_options_with_one_line():
    scene = _scene()
    with pytest.raises(InputError, match="--photons"):
        simulate(scene, make_plan(scene), _opts(photons=0))
