"""Optional dependencies of the tests.

Locally a missing optional package or program skips the tests that need it.  Under CI
(``CI=true``), where ``scripts/setup.sh`` installs everything, a missing dependency is an error.
"""

from __future__ import annotations

import importlib
import os
import shutil

import pytest

ON_CI = os.environ.get("CI", "").strip().lower() in ("true", "1", "yes")


def require_module(name: str):
    """Import ``name``; skip if it is missing, except under CI, where the ImportError stands."""
    if ON_CI:
        return importlib.import_module(name)
    return pytest.importorskip(name)


def require_program(name: str) -> str:
    """Path of the executable ``name``; skip if it is not on PATH, fail instead under CI."""
    path = shutil.which(name)
    if path is None:
        message = f"{name} is not on PATH"
        if ON_CI:
            pytest.fail(f"{message} (CI=true: scripts/setup.sh must install it)", pytrace=False)
        pytest.skip(message)
    return path
