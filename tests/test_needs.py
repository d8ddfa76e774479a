"""tests/needs.py: a missing optional dependency skips locally and fails under CI=true."""

import pytest

import needs

MISSING = "simcore_no_such_module_anywhere"


def test_missing_module_skips_locally(monkeypatch):
    monkeypatch.setattr(needs, "ON_CI", False)
    with pytest.raises(pytest.skip.Exception):
        needs.require_module(MISSING)


def test_missing_module_fails_under_ci(monkeypatch):
    monkeypatch.setattr(needs, "ON_CI", True)
    with pytest.raises(ModuleNotFoundError, match=MISSING):
        needs.require_module(MISSING)


def test_missing_program_skips_locally_and_fails_under_ci(monkeypatch):
    monkeypatch.setenv("PATH", "")
    monkeypatch.setattr(needs, "ON_CI", False)
    with pytest.raises(pytest.skip.Exception):
        needs.require_program("snakemake")
    monkeypatch.setattr(needs, "ON_CI", True)
    with pytest.raises(pytest.fail.Exception, match="CI=true"):
        needs.require_program("snakemake")


def test_present_dependencies_are_returned(monkeypatch):
    for on_ci in (False, True):
        monkeypatch.setattr(needs, "ON_CI", on_ci)
        assert needs.require_module("json").dumps([1]) == "[1]"
