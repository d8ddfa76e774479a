"""A skip is never wrong, on the campaign's own reports: at every campaign entry and tolerance
the planner decided (reports/planner_decisions.csv), no decision to skip polarisation is
contradicted by the campaign's brute force (reports/summary_by_angle.csv), i.e. no skip has a
brute-force 95 % lower end above its tolerance.  The headline quantity is max ADM, MDM for
conductor stacks (simcore.pilot.model_bound).  Both tables come from one campaign run
(scripts/campaign.sh), so this checks the planner against the simulations it stands in for."""

from pathlib import Path

import pandas as pd
import pytest

REPORTS = Path(__file__).resolve().parents[1] / "reports"


@pytest.fixture(scope="module")
def decisions():
    planner = pd.read_csv(REPORTS / "planner_decisions.csv")
    campaign = pd.read_csv(REPORTS / "summary_by_angle.csv")
    campaign["scene"] = campaign["sim"].map(lambda s: f"sim{int(s):02d}")
    joined = planner.merge(campaign, on=["scene", "theta_deg"], how="left", validate="many_to_one")
    conductor = joined["mdm_status"].notna()
    joined["brute_low"] = joined["mdm_low"].where(conductor, joined["adm_low"])
    return joined


def test_every_campaign_entry_is_decided_at_each_tolerance(decisions):
    entries = pd.read_csv(REPORTS / "summary_by_angle.csv")[["sim", "theta_deg"]]
    assert len(entries) == 64
    assert decisions["brute_low"].notna().all(), "a decision has no campaign entry"
    assert sorted(decisions["tolerance"].unique()) == [0.01, 0.05]
    assert len(decisions) == 2 * len(entries)
    assert decisions["decision"].isin(["skip polarisation", "keep polarisation"]).all()


def test_no_skip_has_a_brute_force_lower_end_above_its_tolerance(decisions):
    skips = decisions[decisions["decision"] == "skip polarisation"]
    assert len(skips) > 0  # the check is not vacuous: the planner does skip somewhere
    wrong = skips[skips["brute_low"] > skips["tolerance"]]
    assert wrong.empty, wrong[["scene", "theta_deg", "tolerance", "decided_by", "bound", "brute_low"]].to_string()
    # the table's own column says the same
    assert not decisions["wrong_skip"].astype(bool).any()
