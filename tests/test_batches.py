"""The independent batches of a run (``simcore run --batch-images``, simcore/run.py)."""

import json

import numpy as np
import pytest

from simcore.engine import RunOptions
from simcore.run import run_scene
from simcore.scene import scene_from_dict
from simcore.sensor import read_exr


def _scene():
    return scene_from_dict({
        "name": "b", "wavelengths_nm": [460, 620], "polarisation": "both", "sensor": {"resolution": 32},
        "mesh": {"resolution": 64},
        "layers": [{"material": "dielectric", "ior": 1.5, "roughness": 0.3},
                   {"material": "conductor", "metal": "gold", "roughness": 0.3}],
    })


def _run(tmp_path, name, workers, photons=16 * 512, **kw):
    opts = RunOptions(theta_deg=60.0, photons=photons, seed=5, workers=workers, batch_images=True, chunk_photons=512, **kw)
    run_scene(_scene(), opts, tmp_path / name)
    with np.load(tmp_path / name / "batches.npz") as b:
        return {k: b[k] for k in b}, read_exr(tmp_path / name / "sensor.exr")


def test_batches_merge_to_the_run_and_do_not_depend_on_workers(tmp_path):
    one, channels = _run(tmp_path, "w1", 1)
    two, _ = _run(tmp_path, "w2", 2)
    assert one["pol"].shape == (8, 32, 32, 2) and one["nonpol"].shape == (8, 32, 32, 2)
    assert one["n_hit"].sum() == 16 * 512  # every photon hits at 60 degrees
    for key in ("pol", "nonpol", "n_hit"):
        np.testing.assert_array_equal(one[key], two[key])
    w = one["n_hit"] / one["n_hit"].sum()
    for mode in ("pol", "nonpol"):
        merged = np.tensordot(w, one[mode].astype(float), axes=1)
        for k, tag in enumerate(("460nm", "620nm")):
            np.testing.assert_allclose(merged[..., k], channels[f"{mode}.S0.{tag}"], rtol=2e-6, atol=1e-6)
    # the batches are not copies of one another: each slot drew its own photons
    assert not np.array_equal(one["pol"][0], one["pol"][1])


def test_more_batches_split_the_same_photons(tmp_path):
    """16 batches of one chunk each: the same chunks (streams) as 8 batches of two, regrouped."""
    eight, channels8 = _run(tmp_path, "b8", 1)
    sixteen, channels16 = _run(tmp_path, "b16", 2, batches=16)
    assert sixteen["pol"].shape == (16, 32, 32, 2)
    assert sixteen["n_hit"].sum() == eight["n_hit"].sum()
    for name in channels8:  # the run's image is the same photons summed in another order
        np.testing.assert_allclose(channels16[name], channels8[name], rtol=1e-5, atol=1e-6)
    # batch b of 8 holds chunks b and b + 8, which are batches b and b + 8 of 16
    n8, n16 = eight["n_hit"].astype(float), sixteen["n_hit"].astype(float)
    for b in range(8):
        pair = (n16[b] * sixteen["pol"][b].astype(float) + n16[b + 8] * sixteen["pol"][b + 8].astype(float)) / n8[b]
        np.testing.assert_allclose(pair, eight["pol"][b], rtol=1e-5, atol=1e-5)


def test_bad_batches_is_one_clear_error():
    from simcore.errors import InputError

    for bad in (0, 1025, True):
        with pytest.raises(InputError, match="--batches"):
            RunOptions(theta_deg=30.0, batches=bad).validate()


def test_run_without_batch_images_writes_none(tmp_path):
    run_scene(_scene(), RunOptions(theta_deg=30.0, photons=2000, seed=1, workers=1), tmp_path / "r")
    assert not (tmp_path / "r" / "batches.npz").exists()


def test_bad_chunk_photons_is_one_clear_error():
    from simcore.errors import InputError

    with pytest.raises(InputError, match="--chunk-photons"):
        RunOptions(theta_deg=30.0, chunk_photons=0).validate()


def test_one_chunk_merges_with_halves_from_its_batches(tmp_path):
    """A campaign entry of one chunk: merge_runs halves it by its batches (even -> A, odd -> B)."""
    from simcore.analysis.merge import merge_runs

    batches, channels = _run(tmp_path, "one", 1)
    merge_runs([tmp_path / "one"], tmp_path / "merged")
    with np.load(tmp_path / "merged" / "halves.npz") as h:
        assert h["n_hit"].tolist() == [batches["n_hit"][0::2].sum(), batches["n_hit"][1::2].sum()]
        w = h["n_hit"] / h["n_hit"].sum()
        for mode in ("pol", "nonpol"):
            assert h[mode].shape == (2, 32, 32, 2)
            assert not np.array_equal(h[mode][0], h[mode][1])
            both = np.tensordot(w, h[mode].astype(float), axes=1)
            np.testing.assert_allclose(both[..., 0], channels[f"{mode}.S0.460nm"], rtol=2e-5, atol=1e-5)


def _sink_run(tmp_path, name):
    """The run of :func:`_run` with a batch sink: the campaign chunk's cells.npz and halves.npz."""
    from simcore.analysis.answer import CellSpec, write_batch_cells
    from simcore.analysis.merge import batch_halves, write_halves

    specs = [CellSpec(), CellSpec(dtheta_deg=10.0, grid=10), CellSpec(kind="cartesian", grid=8)]
    out, seen = tmp_path / name, []

    def keep(arrays):
        seen.append(arrays)
        write_batch_cells(out / "cells.npz", arrays, specs)
        write_halves(out / "halves.npz", batch_halves(arrays))

    opts = RunOptions(theta_deg=60.0, photons=16 * 512, seed=5, workers=1, batch_images=True, chunk_photons=512)
    run_scene(_scene(), opts, out, batch_sink=keep)
    return specs, seen


def test_a_chunks_cells_give_the_numbers_of_its_batch_images(tmp_path):
    """cells.npz (binned as the chunk runs) and batches.npz (binned when read) answer identically."""
    from simcore.analysis.answer import Targets, binned_batches, entry_answer

    batches, _ = _run(tmp_path, "pixels", 1)
    specs, seen = _sink_run(tmp_path, "cells")
    assert not (tmp_path / "cells" / "batches.npz").exists() and len(seen) == 1
    for key in ("pol", "nonpol", "n_hit"):  # the sink saw the arrays batches.npz would have held
        np.testing.assert_array_equal(seen[0][key], batches[key])
    g_pix, b_pix, n_pix = binned_batches([tmp_path / "pixels"], specs)
    g_cell, b_cell, n_cell = binned_batches([tmp_path / "cells"], specs)
    np.testing.assert_array_equal(n_pix, n_cell)
    assert set(b_pix) == set(b_cell) == {"polar", "polar10", "g8"}
    for label in b_pix:
        assert g_pix[label].n_cells == g_cell[label].n_cells
        for a, b in zip(b_pix[label], b_cell[label]):
            np.testing.assert_array_equal(a, b)  # bit for bit, NaN in the same invalid cells
    first = json.loads((tmp_path / "pixels" / "summary.json").read_text())
    a = entry_answer([tmp_path / "pixels"], first, Targets(), [0.05], specs, 0.05)
    b = entry_answer([tmp_path / "cells"], first, Targets(), [0.05], specs, 0.05)
    assert a["grids"] == b["grids"]


def test_cells_of_other_analysis_cells_are_one_clear_error(tmp_path):
    from simcore.analysis.answer import CellSpec, binned_batches
    from simcore.errors import InputError

    _sink_run(tmp_path, "cells")
    with pytest.raises(InputError, match="other polar cells"):
        binned_batches([tmp_path / "cells"], [CellSpec(dtheta_deg=7.5)])
    with pytest.raises(InputError, match="no g16 cells"):
        binned_batches([tmp_path / "cells"], [CellSpec(kind="cartesian", grid=16)])


def test_one_chunk_merges_with_the_halves_it_wrote(tmp_path):
    """An entry of one campaign chunk: the merge takes the chunk's halves.npz, the halves of batches.npz."""
    from simcore.analysis.merge import merge_runs

    _run(tmp_path, "pixels", 1)
    _sink_run(tmp_path, "cells")
    merge_runs([tmp_path / "pixels"], tmp_path / "m_pixels")
    merge_runs([tmp_path / "cells"], tmp_path / "m_cells")
    with np.load(tmp_path / "m_pixels" / "halves.npz") as a, np.load(tmp_path / "m_cells" / "halves.npz") as b:
        assert set(a) == set(b) == {"pol", "nonpol", "n_hit"}
        for key in a:
            np.testing.assert_array_equal(a[key], b[key])
