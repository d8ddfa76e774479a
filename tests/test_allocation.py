"""The adaptive allocation of the campaign (workflow/scripts/allocate.py) and the zero noise floor."""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "workflow" / "scripts"))
import allocate  # noqa: E402

from simcore.analysis import difference as dif  # noqa: E402


#: one CPU-second a chunk whatever its features: the round budget counts chunks
PER_CHUNK = {"per_chunk_s": 1.0, "per_mtriangle_s": 0.0, "per_mcast_s": 0.0, "per_mcast_channel_s": 0.0}
#: what the casts of a chunk cost
PER_CAST = {"per_chunk_s": 0.0, "per_mtriangle_s": 0.0, "per_mcast_s": 1.0, "per_mcast_channel_s": 0.0}


def estimate(chunks, answered, needed, value=0.05, casts=1e6, triangles=0, channels=1):
    lobe = {"adm": {"status": "resolved" if answered else None, "value": value, "low": value * 0.9, "high": value * 1.1}}
    return {"chunks": chunks, "headline": {"grid": "polar", "fraction": 0.05, "answered": answered, "photons_needed": needed},
            "grids": {"polar": {"lobes": {"0.05": lobe}}},
            "chunk_features": {"casts": casts, "triangles": triangles, "traced_channels": channels}}


def test_answered_entries_get_nothing_open_ones_what_they_need_up_to_the_cap():
    ests = {"a": estimate(2, True, 100), "b": estimate(2, False, 5 * 1000), "c": estimate(2, False, 10**9)}
    out = allocate.allocate(ests, photons_per_chunk=1000, max_chunks=8, entry_round_cpu_s=1e9, cost_model=PER_CHUNK)
    assert out["a"]["next_chunks"] == 2
    assert out["b"]["next_chunks"] == 5
    assert out["c"]["next_chunks"] == 8 and not out["c"]["reachable_within_cap"]


def test_the_round_budget_caps_each_entry_on_its_own():
    ests = {"cheap": estimate(2, False, 3000), "dear": estimate(2, False, 7000), "hopeless": estimate(2, False, 10**9)}
    out = allocate.allocate(ests, photons_per_chunk=1000, max_chunks=8, entry_round_cpu_s=4, cost_model=PER_CHUNK)  # 4 chunks an entry
    assert out["cheap"]["next_chunks"] == 3  # +1: all it asked for
    assert out["dear"]["next_chunks"] == 6  # +4 of the 5 it asked for: its own budget
    assert out["hopeless"]["next_chunks"] == 6  # +4 towards its cap, whatever the others asked


def test_an_entry_is_allocated_alone_as_with_the_others():
    """--config 'campaign={sims: {sim01: [65]}}' must replicate an entry as the whole campaign runs it."""
    ests = {"a": estimate(1, False, 9000), "b": estimate(1, False, 10**9, casts=5e6), "c": estimate(1, False, 2500)}
    together = allocate.allocate(ests, photons_per_chunk=1000, max_chunks=8, entry_round_cpu_s=6, cost_model=PER_CAST)
    for key, est in ests.items():
        alone = allocate.allocate({key: est}, photons_per_chunk=1000, max_chunks=8, entry_round_cpu_s=6, cost_model=PER_CAST)
        assert alone[key] == together[key]
    assert [together[k]["next_chunks"] for k in "abc"] == [7, 2, 3]  # +6 (its budget), +1 (one 5-s chunk), +2


def test_an_open_entry_always_asks_for_at_least_one_more_chunk():
    out = allocate.allocate({"x": estimate(3, False, 10)}, photons_per_chunk=1000, max_chunks=8, entry_round_cpu_s=1e6, cost_model=PER_CHUNK)
    assert out["x"]["next_chunks"] == 4


def test_an_entry_whose_chunk_costs_more_than_its_budget_still_gets_one():
    out = allocate.allocate({"x": estimate(1, False, 5000, casts=5e6)}, photons_per_chunk=1000, max_chunks=8,
                            entry_round_cpu_s=2, cost_model=PER_CAST)
    assert out["x"]["next_chunks"] == 2


def test_the_round_budget_is_in_cpu_seconds():
    """Cheap chunks (1e6 casts each, 1 CPU-s) and dear ones (5e6 casts, 5 CPU-s) under a budget of 6 CPU-s an entry."""
    ests = {"a_dear": estimate(1, False, 3000, casts=5e6), "b_cheap": estimate(1, False, 8000, casts=1e6)}
    out = allocate.allocate(ests, photons_per_chunk=1000, max_chunks=8, entry_round_cpu_s=6, cost_model=PER_CAST)
    assert out["b_cheap"]["cpu_s_needed_model"] == 7.0 and out["a_dear"]["cpu_s_needed_model"] == 10.0
    assert out["b_cheap"]["next_chunks"] == 7  # +6 chunks, 6 CPU-s
    assert out["a_dear"]["next_chunks"] == 2  # +1: a second 5-s chunk would pass 6 CPU-s


def test_the_cost_model_adds_its_terms():
    model = {"per_chunk_s": 2.0, "per_mtriangle_s": 0.5, "per_mcast_s": 1.0, "per_mcast_channel_s": 0.25}
    cpu = allocate.chunk_cpu_s({"casts": 4e6, "triangles": 2e6, "traced_channels": 9}, model)
    assert cpu == 2.0 + 0.5 * 2 + 4 * (1.0 + 0.25 * 9)


def test_chunk_features_are_read_from_the_chunks_summaries():
    import wfcommon

    s = {"timing": {"casts": 3e6, "total_s": 99.0}, "plan": {"traced_channels": 9}, "mesh": {"resolutions": [3, 5]}}
    t = {**s, "timing": {"casts": 5e6, "total_s": 1.0}}
    assert wfcommon.chunk_features([s, t]) == {"casts": 4e6, "triangles": 2 * 2**2 + 2 * 4**2, "traced_channels": 9}
    assert wfcommon.chunk_features([{**s, "mesh": None}])["triangles"] == 0  # the Smith walk has no mesh


def test_a_zero_noise_floor_is_not_significance():
    f = np.ones((8, 8, 2))
    halves = {"pol": np.stack([f, f]), "nonpol": np.stack([f, f]), "n_hit": np.array([100.0, 100.0])}
    stats, _ = dif.analyse_images(f, f.copy(), halves)
    head = stats["thresholds"]["0.05"]
    assert head["max_adm"] == 0.0 and head["noise_paired_adm"] == 0.0
    assert head["significant_adm"] is False
