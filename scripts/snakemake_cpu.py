"""Run Snakemake and account for its CPU time: Snakemake's own against its jobs'.

    python scripts/snakemake_cpu.py OUT.json [SNAKEMAKE ARGS...]

Snakemake runs in this process, so the split is exact rather than sampled:

- *scheduler*: this process and its threads (``RUSAGE_SELF``): start-up, parsing, DAG building and
  its updates after checkpoints, file checks, job dispatch and bookkeeping;
- *jobs*: every child process, waited for (``RUSAGE_CHILDREN``), which includes the processes the
  jobs start themselves;
- *preamble*: the part of the jobs' CPU that Snakemake adds to each ``script:`` job (importing
  ``snakemake.logging`` and ``snakemake.iocontainers`` in the job's interpreter to unpickle its
  ``snakemake`` object). It is measured here once, in a fresh interpreter, and multiplied by the
  number of ``script:`` jobs the run finished (from Snakemake's log, which ``--quiet`` leaves
  without them).

Snakemake's overhead = (scheduler + preamble) / (scheduler + jobs). The interpreter start-up that
any job pays is counted as the job's. OUT.json gets the figures; Snakemake's exit status is kept.
"""
import atexit
import glob
import json
import os
import re
import resource
import subprocess
import sys
import time

PREAMBLE_IMPORTS = "import pickle; from snakemake.logging import logger; from snakemake.iocontainers import Snakemake"


def child_cpu_s(code: str, repeat: int = 3) -> float:
    """Median CPU seconds (user + system) of ``python -c code`` in a fresh interpreter."""
    times = []
    for _ in range(repeat):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        subprocess.run([sys.executable, "-c", code], check=True)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        times.append(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
    return sorted(times)[len(times) // 2]


def finished_jobs(log_dir: str, started: float) -> dict[str, int]:
    """Jobs finished per rule, from the Snakemake logs written since ``started`` (epoch seconds)."""
    counts: dict[str, int] = {}
    for path in glob.glob(os.path.join(log_dir, "*.snakemake.log")):
        if os.path.getmtime(path) < started:
            continue
        with open(path) as f:
            for rule in re.findall(r"Finished jobid: \d+ \(Rule: ([\w-]+)\)", f.read()):
                counts[rule] = counts.get(rule, 0) + 1
    return counts


def script_rules(root: str = ".") -> set[str]:
    """Names of the rules that run a ``script:``, in the workflow at ``root``."""
    names = set()
    for path in glob.glob(os.path.join(root, "workflow", "rules", "*.smk")) + [os.path.join(root, "Snakefile")]:
        if not os.path.exists(path):
            continue
        rule = None
        for line in open(path):
            m = re.match(r"(?:rule|checkpoint)\s+(\w+)\s*:", line)
            if m:
                rule = m.group(1)
            elif rule and re.match(r"\s+script:", line):
                names.add(rule)
    return names


def main() -> None:
    if len(sys.argv) < 2 or sys.argv[1].startswith("-"):
        sys.exit("usage: python scripts/snakemake_cpu.py OUT.json [SNAKEMAKE ARGS...]")
    out, args = sys.argv[1], sys.argv[2:]
    started_epoch, t0 = time.time(), time.monotonic()

    def record() -> None:
        own = resource.getrusage(resource.RUSAGE_SELF)
        kids = resource.getrusage(resource.RUSAGE_CHILDREN)
        scheduler_s = own.ru_utime + own.ru_stime
        jobs_s = kids.ru_utime + kids.ru_stime
        wall_s = time.monotonic() - t0
        jobs = finished_jobs(os.path.join(".snakemake", "log"), started_epoch - 1)
        scripts = script_rules()
        n_script = sum(n for rule, n in jobs.items() if rule in scripts)
        per_job = child_cpu_s(PREAMBLE_IMPORTS) - child_cpu_s("pass")
        preamble_s = max(per_job, 0.0) * n_script
        total = scheduler_s + jobs_s
        result = {
            "snakemake_args": args, "wall_s": round(wall_s, 1), "cpu_s": round(total, 1),
            "scheduler_cpu_s": round(scheduler_s, 1), "jobs_cpu_s": round(jobs_s, 1),
            "jobs_finished": sum(jobs.values()), "jobs_by_rule": jobs, "script_jobs": n_script,
            "preamble_cpu_s_per_job": round(per_job, 3), "preamble_cpu_s": round(preamble_s, 1),
            "overhead_fraction": round((scheduler_s + preamble_s) / total, 4) if total > 0 else None,
        }
        with open(out, "w") as f:
            json.dump(result, f, indent=1)
        print(f"snakemake_cpu: Snakemake's own CPU {scheduler_s:.0f} s (scheduler) + {preamble_s:.0f} s "
              f"(script preambles, {n_script} x {per_job:.2f} s) of {total:.0f} s in all "
              f"({100 * (result['overhead_fraction'] or 0):.1f} %), {sum(jobs.values())} jobs, {wall_s:.0f} s wall -> {out}",
              file=sys.stderr)

    atexit.register(record)
    from snakemake.cli import main as snakemake_main

    sys.argv = ["snakemake", *args]
    snakemake_main()


if __name__ == "__main__":
    main()
