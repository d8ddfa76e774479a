"""Every `--config` override that the docs show (workflow/README.md, README.md, the Snakefile and
the rule files' headers) is accepted by `snakemake -n`: documented settings exist in the schema."""

import re
import shlex
import subprocess
from pathlib import Path

import pytest

from needs import require_program

REPO = Path(__file__).resolve().parents[1]
DOCS = [REPO / "workflow" / "README.md", REPO / "README.md", REPO / "Snakefile", *sorted((REPO / "workflow" / "rules").glob("*.smk"))]


def documented_overrides():
    """The argument lists that follow `--config` in the docs' commands (code spans, code lines, comments)."""
    found = []
    for path in DOCS:
        for line in path.read_text().splitlines():
            for span in re.findall(r"`([^`]*--config[^`]*)`", line) or ([line] if "--config" in line else []):
                text = span.split("#", 1)[0] if not span.lstrip().startswith("#") else span.lstrip("# ")
                text = text.split("#", 1)[0]
                if "--config" not in text:
                    continue
                tail = text[text.index("--config") + len("--config"):]
                tail = tail.split("`", 1)[0]  # a code span that began on an earlier line ends here
                try:
                    tokens = shlex.split(tail)
                except ValueError:
                    continue
                args = []
                for tok in tokens:
                    if tok.startswith("-") or "=" not in tok:
                        break
                    args.append(tok.rstrip(".,;"))  # sentence punctuation after an example
                if args and all(not a.endswith("=NAME") for a in args):
                    found.append(tuple(args))
    return sorted(set(found))


OVERRIDES = documented_overrides()


def test_the_docs_show_overrides():
    assert len(OVERRIDES) >= 5, OVERRIDES  # a parser that finds nothing would make the next test vacuous
    keys = {a.split("=", 1)[0] for args in OVERRIDES for a in args}
    assert {"preset", "scatmech", "ellipsometry", "accuracy", "targets", "campaign"} <= keys, keys


@pytest.mark.parametrize("args", OVERRIDES, ids=[" ".join(a) for a in OVERRIDES])
def test_documented_override_is_accepted(args):
    snakemake = require_program("snakemake")
    proc = subprocess.run([snakemake, "-n", "--nolock", "--quiet", "rules", "--config", *args], cwd=REPO,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-2000:]
