"""The adaptive allocation of the campaign (workflow/scripts/allocate.py) and the zero noise floor."""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "workflow" / "scripts"))
import allocate  # noqa: E402

from simcore.analysis import difference as dif  # noqa: E402


def estimate(chunks, answered, needed, value=0.05):
    lobe = {"adm": {"status": "resolved" if answered else None, "value": value, "low": value * 0.9, "high": value * 1.1}}
    return {"chunks": chunks, "headline": {"grid": "polar", "fraction": 0.05, "answered": answered, "photons_needed": needed},
            "grids": {"polar": {"lobes": {"0.05": lobe}}}}


def test_answered_entries_get_nothing_open_ones_what_they_need_up_to_the_cap():
    ests = {"a": estimate(2, True, 100), "b": estimate(2, False, 5 * 1000), "c": estimate(2, False, 10**9)}
    out = allocate.allocate(ests, photons_per_chunk=1000, max_chunks=8, round_photons=10**9)
    assert out["a"]["next_chunks"] == 2
    assert out["b"]["next_chunks"] == 5
    assert out["c"]["next_chunks"] == 8 and not out["c"]["reachable_within_cap"]


def test_round_budget_goes_to_the_cheapest_reachable_answers_first():
    ests = {"cheap": estimate(2, False, 3000), "dear": estimate(2, False, 7000), "hopeless": estimate(2, False, 10**9)}
    out = allocate.allocate(ests, photons_per_chunk=1000, max_chunks=8, round_photons=4000)  # 4 chunks this round
    assert out["cheap"]["next_chunks"] == 3  # +1 (asked 3 in all)
    assert out["dear"]["next_chunks"] == 5  # +3 of the 5 it asked for: what was left
    assert out["hopeless"]["next_chunks"] == 2  # predicted beyond its cap: served last, nothing left


def test_entries_beyond_their_cap_are_served_cheapest_need_first():
    ests = {"a_far": estimate(2, False, 10**9), "b_near": estimate(2, False, 9000), "c_cheap": estimate(2, False, 4000)}
    out = allocate.allocate(ests, photons_per_chunk=1000, max_chunks=8, round_photons=9000)  # 9 chunks this round
    assert out["c_cheap"]["next_chunks"] == 4  # reachable: +2
    assert out["b_near"]["next_chunks"] == 8  # beyond the cap (needs 9), but the nearest: +6 to the cap
    assert out["a_far"]["next_chunks"] == 3  # what is left: +1, whatever its name sorts like


def test_an_open_entry_always_asks_for_at_least_one_more_chunk():
    out = allocate.allocate({"x": estimate(3, False, 10)}, photons_per_chunk=1000, max_chunks=8, round_photons=10**6)
    assert out["x"]["next_chunks"] == 4


def test_a_zero_noise_floor_is_not_significance():
    f = np.ones((8, 8, 2))
    halves = {"pol": np.stack([f, f]), "nonpol": np.stack([f, f]), "n_hit": np.array([100.0, 100.0])}
    stats, _ = dif.analyse_images(f, f.copy(), halves)
    head = stats["thresholds"]["0.05"]
    assert head["max_adm"] == 0.0 and head["noise_paired_adm"] == 0.0
    assert head["significant_adm"] is False
