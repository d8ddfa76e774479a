"""The header of a record a study writes into reports/: the commit it ran on and its command.

A study's table is not written by scripts/campaign.sh, so it names its own provenance:
:func:`git_commit` gives ``HEAD``, marked when anything the run read (the script, the simcore
modules it imported, further paths it names) had uncommitted changes; :func:`command_line` the
command as typed from the repository root.
"""

from __future__ import annotations

import shlex
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def git_commit(script_file: str, *read_also: str) -> str:
    """``HEAD`` of this checkout, with the uncommitted changes to what the run read, if any."""
    read = [str(Path(script_file).resolve().relative_to(ROOT)), *read_also]
    for module in list(sys.modules.values()):
        path = Path(getattr(module, "__file__", None) or "/").resolve()
        if path.is_relative_to(ROOT / "simcore"):
            read.append(str(path.relative_to(ROOT)))

    def git(*args):
        return subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, text=True, check=True).stdout.strip()

    try:
        head = git("rev-parse", "HEAD")
        dirty = git("diff", "--name-only", "HEAD", "--", *sorted(set(read))).split()
    except (OSError, subprocess.CalledProcessError):
        return "unknown (not a git checkout)"
    return head + (f" (with uncommitted changes to {', '.join(dirty)})" if dirty else "")


def command_line(argv: list[str]) -> str:
    """The command as typed from the repository root (``argv`` as in ``sys.argv``)."""
    script = Path(argv[0]).resolve()
    try:
        script = script.relative_to(ROOT)
    except ValueError:
        pass
    return shlex.join(["python", str(script), *argv[1:]])
