"""simcore.io: atomic writes leave either the old file or the complete new one."""

import json
import os
import threading

import numpy as np
import pytest

from simcore import io


def test_temporary_name_is_hidden_beside_the_file_and_keeps_the_suffix(tmp_path):
    tmp = io.temporary_name(tmp_path / "maps.npz")
    assert tmp.parent == tmp_path and tmp.name.startswith(".maps.") and tmp.suffix == ".npz"
    assert str(os.getpid()) in tmp.name and str(threading.get_ident()) in tmp.name


def test_writers_round_trip_and_leave_no_temporary(tmp_path):
    io.write_text(tmp_path / "a.txt", "hello\n")
    io.write_json(tmp_path / "b.json", {"x": np.float32(0.5), "v": np.arange(3), "z": 1 + 2j})
    io.write_npz(tmp_path / "c.npz", image=np.eye(2), n_hit=np.arange(3), images=np.ones((2, 4, 4, 3), np.float32))
    assert (tmp_path / "a.txt").read_text() == "hello\n"
    assert json.loads((tmp_path / "b.json").read_text()) == {"x": 0.5, "v": [0, 1, 2], "z": [1.0, 2.0]}
    with np.load(tmp_path / "c.npz") as z:
        np.testing.assert_array_equal(z["image"], np.eye(2))
        np.testing.assert_array_equal(z["n_hit"], np.arange(3))
        assert z["images"].dtype == np.float32 and z["images"].shape == (2, 4, 4, 3)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "b.json", "c.npz"]


def test_a_failed_write_keeps_the_old_file(tmp_path):
    path = tmp_path / "summary.json"
    io.write_json(path, {"old": True})
    with pytest.raises(TypeError, match="not JSON serialisable: set"):
        io.write_json(path, {"new": {1, 2}})
    with pytest.raises(RuntimeError):
        with io.atomic_path(path) as tmp:
            tmp.write_text("partial")
            raise RuntimeError("killed half-way")
    assert json.loads(path.read_text()) == {"old": True}
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]


def test_save_figure_writes_the_format_of_the_suffix(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot([0, 1], [1, 0])
    io.save_figure(fig, tmp_path / "lobe.png", dpi=20)
    assert (tmp_path / "lobe.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not plt.fignum_exists(fig.number)
    assert [p.name for p in tmp_path.iterdir()] == ["lobe.png"]
