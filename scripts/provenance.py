"""The record of one campaign run, written by ``scripts/campaign.sh`` (and by nothing else).

    python scripts/provenance.py outdir [SNAKEMAKE ARGS...]      # the outdir those args select
    python scripts/provenance.py cache-state OUT.json            # the heightfield cache, before the run
    python scripts/provenance.py write reports/provenance.json --parts DIR --cache CACHE.json \\
        --started UTC --args-file ARGS --outdir OUTDIR --cores N --tables T1 T2 ...

``write`` collects what the run measured and what it ran on into one JSON file, with exactly the
keys of :data:`KEYS`:

* ``commit`` (``git rev-parse HEAD``) and ``uncommitted_changes`` (tracked files differ from it);
* ``preset``, ``snakemake_args`` (what campaign.sh passed on), ``outdir``;
* ``started_utc``, ``finished_utc``;
* ``wall_s`` and ``cpu_s`` per part (:data:`PARTS`, in the order campaign.sh runs them) and
  ``total``; ``parts``: each part's record from ``scripts/snakemake_cpu.py`` (Snakemake's own CPU
  against its jobs', jobs finished per rule: a part that reused up-to-date outputs of an earlier
  invocation shows it here, as fewer jobs);
* ``cores`` (Snakemake's ``--cores``), ``machine`` (CPU model, logical cores, the vector
  instruction sets that Embree and the compiled kernel choose between, Python, platform);
* ``heightfield_cache``: the state of ``$SIMCORE_CACHE/heightfields`` before the run (``cold``:
  empty or missing, else ``warm``, with its file count and size);
* ``status_counts`` (the campaign's ``summary/status_counts.json``) and ``tables`` (the tables
  campaign.sh copied into reports/).
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
from datetime import datetime, timezone
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
#: the parts of the default target, in the order scripts/campaign.sh runs them
PARTS = ("campaign", "fast_model", "validations", "figures", "report")
#: every key of reports/provenance.json
KEYS = ("commit", "uncommitted_changes", "preset", "snakemake_args", "outdir", "started_utc", "finished_utc",
        "wall_s", "cpu_s", "parts", "cores", "machine", "heightfield_cache", "status_counts", "tables")
#: the instruction-set flags of /proc/cpuinfo that select code paths (Embree's ISA, LLVM's target)
ISA_FLAGS = ("sse4_2", "avx", "avx2", "fma", "avx512f", "avx512vl", "avx512bw", "avx512dq")


def preset_and_outdir(args: list[str]) -> tuple[str, str]:
    """The preset and outdir that Snakemake ``--config`` arguments select (the preset's own outdir
    unless ``outdir=`` is given)."""
    preset, outdir = "default", None
    for i, a in enumerate(args):
        for tok in args[i + 1:] if a == "--config" else []:
            if tok.startswith("-"):
                break
            key, _, val = tok.partition("=")
            if key == "preset":
                preset = val
            elif key == "outdir":
                outdir = val
    preset_file = ROOT / "configs" / "campaign" / f"{preset}.yaml"
    if not preset_file.exists():
        raise SystemExit(f"provenance: error: preset: no preset {preset!r} ({preset_file} is missing)")
    return preset, outdir or yaml.safe_load(preset_file.read_text())["outdir"]


def heightfield_cache_state(cache_dir: Path | None = None) -> dict:
    """``{"state": "cold"|"warm", "files", "bytes", "path"}`` of the heightfield cache."""
    if cache_dir is None:
        cache_dir = Path(os.environ.get("SIMCORE_CACHE", Path.home() / ".cache" / "simcore")) / "heightfields"
    files = [p for p in Path(cache_dir).rglob("*") if p.is_file()] if Path(cache_dir).is_dir() else []
    return {"state": "warm" if files else "cold", "files": len(files),
            "bytes": sum(p.stat().st_size for p in files), "path": str(cache_dir)}


def machine(cpuinfo: str | None = None) -> dict:
    """The CPU model, logical cores and vector instruction sets of this machine."""
    if cpuinfo is None:
        try:
            cpuinfo = Path("/proc/cpuinfo").read_text()
        except OSError:
            cpuinfo = ""
    model, flags = None, None
    for line in cpuinfo.splitlines():
        key, _, value = line.partition(":")
        if key.strip() == "model name" and model is None:
            model = value.strip()
        elif key.strip() == "flags" and flags is None:
            flags = set(value.split())
    flags = flags or set()
    return {"cpu_model": model or platform.processor() or "unknown", "logical_cores": os.cpu_count(), "isa": [f for f in ISA_FLAGS if f in flags],
            "python": platform.python_version(), "platform": platform.platform()}


def git(*args: str) -> str:
    return subprocess.run(["git", *args], capture_output=True, text=True, cwd=ROOT).stdout.strip()


def build(parts: dict, cache: dict, started_utc: str, args: list[str], outdir: str, tables: list[str],
          cores: int, status_counts: dict | None) -> dict:
    """The provenance record (keys :data:`KEYS`) from each part's snakemake_cpu record."""
    missing = [p for p in PARTS if p not in parts]
    if missing:
        raise SystemExit(f"provenance: error: parts: no record of {', '.join(missing)}")
    preset, _ = preset_and_outdir(args)
    wall = {p: float(parts[p]["wall_s"]) for p in PARTS}
    cpu = {p: float(parts[p]["cpu_s"]) for p in PARTS}
    wall["total"], cpu["total"] = round(sum(wall.values()), 1), round(sum(cpu.values()), 1)
    record = {
        "commit": git("rev-parse", "HEAD"),
        "uncommitted_changes": bool(git("status", "--porcelain", "--untracked-files=no")),
        "preset": preset, "snakemake_args": args, "outdir": outdir,
        "started_utc": started_utc, "finished_utc": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "wall_s": wall, "cpu_s": cpu, "parts": {p: parts[p] for p in PARTS},
        "cores": int(cores), "machine": machine(), "heightfield_cache": cache,
        "status_counts": status_counts, "tables": list(tables),
    }
    assert tuple(record) == KEYS
    return record


def main(argv: list[str]) -> None:
    if not argv:
        raise SystemExit("usage: python scripts/provenance.py outdir|cache-state|write ...")
    verb, rest = argv[0], argv[1:]
    if verb == "outdir":
        print(preset_and_outdir(rest)[1])
    elif verb == "cache-state":
        Path(rest[0]).write_text(json.dumps(heightfield_cache_state()))
    elif verb == "write":
        import argparse

        ap = argparse.ArgumentParser(prog="provenance.py write")
        ap.add_argument("out")
        ap.add_argument("--parts", required=True, help="folder of the parts' snakemake_cpu records (PART.json)")
        ap.add_argument("--cache", required=True)
        ap.add_argument("--started", required=True)
        ap.add_argument("--args-file", required=True, help="the snakemake arguments, one a line")
        ap.add_argument("--outdir", required=True)
        ap.add_argument("--cores", type=int, required=True)
        ap.add_argument("--tables", nargs="*", default=[])
        a = ap.parse_args(rest)
        parts = {p.stem: json.loads(p.read_text()) for p in Path(a.parts).glob("*.json")}
        counts = Path(a.outdir) / "summary" / "status_counts.json"
        args = [line for line in Path(a.args_file).read_text().splitlines() if line]
        record = build(parts, json.loads(Path(a.cache).read_text()), a.started, args, a.outdir,
                       a.tables, a.cores, json.loads(counts.read_text()) if counts.exists() else None)
        tmp = Path(a.out).with_suffix(".json.tmp")
        tmp.write_text(json.dumps(record, indent=1) + "\n")
        os.replace(tmp, a.out)
        print(json.dumps({k: record[k] for k in ("commit", "preset", "wall_s", "heightfield_cache", "status_counts")},
                         indent=1))
    else:
        raise SystemExit(f"provenance: error: unknown verb {verb!r} (allowed: outdir, cache-state, write)")


if __name__ == "__main__":
    main(sys.argv[1:])
