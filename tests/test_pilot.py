"""The planner asks the fast model first (simcore.pilot): clearly below the tolerance the Smith
model skips polarisation, clearly above it keeps it, and only a straddling interval falls through
to the brute-force pilot; the plan records which model decided and on what bound."""

from dataclasses import replace

import numpy as np
import pytest

from simcore.analysis.intervals import UNREACHABLE_PHOTONS, MaxInterval, clear_of, photons_to_clear
from simcore.engine import RunOptions
from simcore.errors import InputError
from simcore.pilot import (BRUTE_FORCE_MODEL, FAST_MODEL, FastPilot, apply_pilot, discrepancy_margins, fast_verdict,
                           model_bound)
from simcore.plan import make_plan
from simcore.scene import scene_from_dict

FAST_PHOTONS = 40_000


def scene(layers, resolution=64, wavelengths=(550.0,)):
    return scene_from_dict({"name": "t", "layers": layers, "wavelengths_nm": list(wavelengths), "polarisation": "both",
                            "sensor": {"resolution": resolution}, "mesh": {"resolution": 128}})


FLAT = [{"material": "dielectric", "ior": 1.5, "roughness": 0.02}]  # single scattering only: DM = 0
LAYERED = [{"material": "dielectric", "ior": 1.5, "roughness": 0.1}, {"material": "dielectric", "ior": 2.4, "roughness": 0.1}]


def decide(layers, tolerance, theta_deg, fast, brute_photons=None):
    sc = scene(layers)
    opts = RunOptions(theta_deg=theta_deg, photons=10_000, seed=3, workers=1, tolerance=tolerance)
    return apply_pilot(sc, make_plan(sc), opts, fast, brute_photons=brute_photons)


def test_clearly_below_the_fast_model_skips_polarisation():
    plan = decide(FLAT, 0.01, 10.0, FastPilot(photons=FAST_PHOTONS, max_photons=4 * FAST_PHOTONS))
    p = plan.pilot
    assert p["decided_by"] == FAST_MODEL and p["decision"] == "skip polarisation", p
    assert "brute_force" not in p
    assert p["bound"]["end"] == "high" and p["bound"]["value"] == p["fast"]["high"] < 0.01
    assert p["fast"]["runs"] == 1  # far from the tolerance: one run decides
    assert not plan.polarised and plan.nonpol
    skip = [s for s in plan.skipped if s.effect == "polarised transport"][0]
    # the skip's bound on the heightfield is the fast model's upper end times the model discrepancy
    assert p["discrepancy"] == FastPilot().discrepancy > 1
    assert not skip.exact and skip.error_bound == pytest.approx(p["fast"]["high"] * p["discrepancy"])
    assert skip.error_bound < 0.01
    assert FAST_MODEL in skip.reason


def test_clearly_above_the_fast_model_keeps_polarisation():
    plan = decide(LAYERED, 0.01, 60.0, FastPilot(photons=FAST_PHOTONS, max_photons=8 * FAST_PHOTONS))
    p = plan.pilot
    assert p["decided_by"] == FAST_MODEL and p["decision"] == "keep polarisation", p
    assert "brute_force" not in p
    assert p["bound"]["end"] == "low" and p["bound"]["value"] == p["fast"]["low"] > 0.01
    assert plan.polarised
    assert not any(s.effect == "polarised transport" for s in plan.skipped)


def test_a_straddling_interval_falls_through_to_the_brute_force_pilot():
    # the tolerance at the fast model's own estimate lies inside its interval by construction;
    # the photon cap at the first run leaves it straddling
    fast = FastPilot(photons=FAST_PHOTONS, max_photons=FAST_PHOTONS)
    probe = model_bound(replace(scene(LAYERED), polarisation="both"), 60.0, model=FAST_MODEL, photons=FAST_PHOTONS,
                        max_photons=FAST_PHOTONS, levels=[0.5], seed=3, workers=1)
    tolerance = probe["value"]
    assert probe["low"] < tolerance < probe["high"]
    plan = decide(LAYERED, tolerance, 60.0, fast, brute_photons=20_000)
    p = plan.pilot
    assert p["fast"]["value"] == pytest.approx(probe["value"]) and not p["fast"]["decided"]
    assert p["decided_by"] == BRUTE_FORCE_MODEL and p["brute_force"]["model"] == BRUTE_FORCE_MODEL
    assert p["brute_force"]["photons"] == 20_000
    assert p["bound"]["value"] == pytest.approx(p["max_dm"] + 2 * p["noise_floor"]) == pytest.approx(p["upper_bound"])
    assert p["decision"] == ("skip polarisation" if p["upper_bound"] < tolerance else "keep polarisation")
    assert plan.polarised == (p["decision"] == "keep polarisation")


def test_model_bound_adds_photons_up_to_its_cap():
    b = model_bound(scene(LAYERED), 60.0, model=FAST_MODEL, photons=16_000, max_photons=48_000, levels=[0.5], seed=5)
    # ADM of this scene is far below 50 % but 16 000 photons leave rim cells uninformative
    assert b["photons"] <= 48_000 and b["runs"] >= 1
    assert b["decided"] == clear_of(MaxInterval(b["value"], b["low"], b["high"], -1, 1, 1.0), [0.5])
    assert b["decided"] or b["photons"] == 48_000


def test_clear_of_and_photons_to_clear():
    iv = MaxInterval(value=0.02, low=0.005, high=0.04, argmax=0, n_cells=10, z=3.0)
    assert not clear_of(iv, [0.01]) and clear_of(iv, [0.05]) and not clear_of(iv, [0.01, 0.05])
    assert photons_to_clear(iv, 1000, [0.05]) == 1000
    # lower end must rise above 0.01: l = 0.015 -> N = 1000 (0.015 / 0.01)^2 = 2250, x margin 1.2
    assert photons_to_clear(iv, 1000, [0.01], margin=1.2) == int(np.floor(1.2 * 2250)) + 1
    # upper end must fall below 0.03: u = 0.02 -> N = 1000 (0.02 / 0.01)^2 = 4000; both: the larger
    assert photons_to_clear(iv, 1000, [0.03], margin=1.0) == 4001
    assert photons_to_clear(iv, 1000, [0.01, 0.03], margin=1.0) == 4001
    assert photons_to_clear(iv, 1000, [0.02]) == UNREACHABLE_PHOTONS  # the level is the value
    assert photons_to_clear(MaxInterval(0.02, 0.0, np.inf, 0, 1, 3.0), 1000, [0.01]) == UNREACHABLE_PHOTONS
    assert not clear_of(MaxInterval(np.nan, np.nan, np.nan, -1, 0, np.nan), [0.01])


def test_the_model_discrepancy_margin_sends_a_near_skip_to_the_brute_force():
    bound = {"low": 0.002, "high": 0.008}
    assert fast_verdict(bound, 0.01) == "skip polarisation"
    assert fast_verdict(bound, 0.01, discrepancy=1.2) == "skip polarisation"  # 0.0096 < 0.01
    assert fast_verdict(bound, 0.01, discrepancy=1.3) is None  # 0.0104: the brute force decides
    assert fast_verdict(bound, 0.001, discrepancy=1.3) == "keep polarisation"  # a keep needs no margin
    assert fast_verdict(bound, 0.01, discrepancy=np.inf) is None
    # on a scene the fast model would skip, an infinite margin leaves every skip to the brute force
    plan = decide(FLAT, 0.01, 10.0, FastPilot(photons=FAST_PHOTONS, max_photons=FAST_PHOTONS, discrepancy=np.inf),
                  brute_photons=20_000)
    p = plan.pilot
    assert p["fast"]["high"] < 0.01 and p["discrepancy"] == np.inf
    assert p["decided_by"] == BRUTE_FORCE_MODEL and p["brute_force"]["photons"] == 20_000
    with pytest.raises(InputError, match="discrepancy"):
        FastPilot(discrepancy=0.9).validate()


def test_discrepancy_margins_are_measured_on_the_other_groups():
    groups = ["a", "a", "b", "c", "c"]
    brute = [0.02, 0.010, 0.030, 0.004, 0.0]
    high = [0.01, 0.020, 0.020, 0.0, 0.0]  # ratios 2, 0.5, 1.5, inf (the fast model bounds 0), 1 (both 0)
    m = discrepancy_margins(groups, brute, high)
    assert m["ratios"] == [2.0, 0.5, 1.5, np.inf, 1.0]
    assert m["global"] == np.inf
    assert m["held_out"] == {"a": np.inf, "b": np.inf, "c": 2.0}  # c's own infinite ratio is held out
    m = discrepancy_margins(["a", "b"], [0.001, 0.002], [0.01, 0.01])
    assert m["global"] == 1.0 and m["held_out"] == {"a": 1.0, "b": 1.0}  # never below 1
    m = discrepancy_margins(["a", "b"], [np.nan, 0.03], [0.01, 0.01])
    assert m["ratios"][0] is None and m["held_out"] == {"a": 3.0, "b": np.inf}  # b: no other entry measures it
    with pytest.raises(InputError):
        discrepancy_margins(["a"], [0.1, 0.2], [0.1, 0.2])
