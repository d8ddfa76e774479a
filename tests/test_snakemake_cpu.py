"""scripts/snakemake_cpu.py: Snakemake's own CPU time against its jobs'."""

import importlib.util
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
_SPEC = importlib.util.spec_from_file_location("snakemake_cpu", REPO / "scripts" / "snakemake_cpu.py")
sc = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(sc)


def test_script_rules_of_this_workflow():
    rules = sc.script_rules(str(REPO))
    assert {"merge", "difference", "summary", "simulate_campaign"} <= rules
    assert "simulate" not in rules  # a shell: rule (simcore run)


def test_finished_jobs_counts_only_logs_of_this_run(tmp_path):
    old = tmp_path / "2026-01-01T000000.000000.snakemake.log"
    old.write_text("Finished jobid: 1 (Rule: merge)\n")
    os.utime(old, (1000, 1000))
    new = tmp_path / "2026-01-02T000000.000000.snakemake.log"
    new.write_text("Finished jobid: 3 (Rule: merge)\nFinished jobid: 4 (Rule: simulate_campaign)\n"
                   "Finished jobid: 0 (Rule: all)\n")
    assert sc.finished_jobs(str(tmp_path), started=2000) == {"merge": 1, "simulate_campaign": 1, "all": 1}


def _workflow(tmp_path, body):
    (tmp_path / "Snakefile").write_text(textwrap.dedent(body))
    return subprocess.run([sys.executable, str(REPO / "scripts" / "snakemake_cpu.py"), "cpu.json", "--cores", "1", "all"], cwd=tmp_path, capture_output=True, text=True)


def test_a_run_splits_scheduler_and_job_cpu(tmp_path):
    done = _workflow(tmp_path, """
        rule all:
            input: "busy.txt"
        rule busy:
            output: "busy.txt"
            shell: "python -c 'import time; t = time.process_time(); exec(\\"while time.process_time() - t < 0.5: pass\\")' && touch {output}"
        """)
    assert done.returncode == 0, done.stderr
    r = json.loads((tmp_path / "cpu.json").read_text())
    assert r["jobs_cpu_s"] >= 0.5  # the busy job's 0.5 s, and its interpreter
    assert r["scheduler_cpu_s"] > 0
    assert r["jobs_by_rule"] == {"busy": 1, "all": 1} and r["script_jobs"] == 0
    assert abs(r["cpu_s"] - r["scheduler_cpu_s"] - r["jobs_cpu_s"]) < 0.2
    assert 0 < r["overhead_fraction"] < 1


def test_snakemake_failure_is_the_exit_status(tmp_path):
    done = _workflow(tmp_path, """
        rule all:
            input: "x.txt"
        rule fails:
            output: "x.txt"
            shell: "exit 3"
        """)
    assert done.returncode != 0
    assert (tmp_path / "cpu.json").exists()  # the split of a failed run is still written
