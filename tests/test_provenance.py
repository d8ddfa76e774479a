"""reports/provenance.json is the record scripts/campaign.sh writes (scripts/provenance.py), and
nothing else: its keys, the parts it times, the machine and cache state it states, and the tables
campaign.sh copies (each one a workflow output, a missing one fails the run)."""

import importlib.util
import json
import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("provenance", ROOT / "scripts" / "provenance.py")
provenance = importlib.util.module_from_spec(spec)
spec.loader.exec_module(provenance)

CPUINFO = """processor\t: 0
model name\t: Example CPU @ 2.0GHz
flags\t\t: fpu sse4_2 avx avx2 fma
processor\t: 1
model name\t: Example CPU @ 2.0GHz
flags\t\t: fpu sse4_2 avx avx2 fma
"""


def part_record(wall, cpu):
    return {"wall_s": wall, "cpu_s": cpu, "scheduler_cpu_s": 1.0, "jobs_finished": 3, "jobs_by_rule": {"x": 3}}


def test_the_preset_and_outdir_follow_the_config_arguments():
    assert provenance.preset_and_outdir([]) == ("default", "results")
    assert provenance.preset_and_outdir(["--config", "preset=smoke"]) == ("smoke", "results/smoke")
    assert provenance.preset_and_outdir(["--config", "preset=smoke", "outdir=/tmp/x", "--dry-run"]) == ("smoke", "/tmp/x")
    assert provenance.preset_and_outdir(["--config", "outdir=o", "--quiet", "outdir=p"]) == ("default", "o")
    with pytest.raises(SystemExit, match="preset"):
        provenance.preset_and_outdir(["--config", "preset=nosuch"])


def test_the_heightfield_cache_is_cold_when_empty_and_warm_otherwise(tmp_path):
    assert provenance.heightfield_cache_state(tmp_path / "missing")["state"] == "cold"
    assert provenance.heightfield_cache_state(tmp_path)["state"] == "cold"
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "mesh.npy").write_bytes(b"12345")
    state = provenance.heightfield_cache_state(tmp_path)
    assert state == {"state": "warm", "files": 1, "bytes": 5, "path": str(tmp_path)}


def test_the_machine_names_its_cpu_and_instruction_sets():
    m = provenance.machine(CPUINFO)
    assert m["cpu_model"] == "Example CPU @ 2.0GHz"
    assert m["isa"] == ["sse4_2", "avx", "avx2", "fma"]  # no AVX-512 on this one
    assert m["logical_cores"] >= 1 and m["python"]


def test_the_record_has_exactly_its_keys_and_sums_the_parts():
    parts = {p: part_record(10.0 * (i + 1), 20.0 * (i + 1)) for i, p in enumerate(provenance.PARTS)}
    rec = provenance.build(parts, {"state": "cold"}, "2026-01-01T00:00:00Z", ["--config", "preset=smoke"],
                           "results/smoke", ["summary.md"], 2, {"answered": 1})
    assert tuple(rec) == provenance.KEYS
    assert rec["preset"] == "smoke" and rec["cores"] == 2 and rec["heightfield_cache"] == {"state": "cold"}
    assert rec["wall_s"]["total"] == pytest.approx(150.0) and rec["cpu_s"]["total"] == pytest.approx(300.0)
    assert list(rec["parts"]) == list(provenance.PARTS)
    assert re.fullmatch(r"[0-9a-f]{40}", rec["commit"])
    del parts["report"]
    with pytest.raises(SystemExit, match="report"):
        provenance.build(parts, {}, "", [], "results", [], 2, None)


def campaign_tables():
    text = (ROOT / "scripts" / "campaign.sh").read_text()
    block = re.search(r"tables=\((.*?)\)", text, re.S).group(1)
    return block.split()


def test_every_table_campaign_sh_copies_is_a_workflow_output():
    rules = "\n".join(p.read_text() for p in (ROOT / "workflow" / "rules").glob("*.smk"))
    tables = campaign_tables()
    assert len(tables) >= 20
    for table in tables:
        assert f'{{OUT}}/{table}"' in rules, f"{table}: no rule writes it"


def test_campaign_sh_fails_on_a_missing_table():
    text = (ROOT / "scripts" / "campaign.sh").read_text()
    # every table is checked before any is copied, and a missing one exits non-zero
    check = text.index('if [ ! -f "$OUTDIR/$table" ]')
    assert "exit 1" in text[check:check + 200]
    assert check < text.index('cp "$OUTDIR/$table" reports/')
    out = subprocess.run(["bash", "-n", str(ROOT / "scripts" / "campaign.sh")], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr


def test_the_committed_record_is_one_campaign_sh_wrote():
    record = json.loads((ROOT / "reports" / "provenance.json").read_text())
    assert tuple(record) == provenance.KEYS
    assert list(record["parts"]) == list(provenance.PARTS)
    assert set(record["tables"]) == {t.split("/")[-1] for t in campaign_tables()}
    for table in record["tables"]:
        assert (ROOT / "reports" / table).exists(), table
