"""Fit the allocation's cost model (``targets.cost_model``, workflow/scripts/allocate.py) to the
campaign chunks of a run.

Usage: ``python scripts/chunk_cost_model.py RESULTS_DIR`` (e.g. ``results``: the outdir of a
default campaign).  Reads every ``RESULTS_DIR/runs/campaign/*/theta*/chunk*/summary.json`` and fits,
by least squares, the chunk job's measured run time (Snakemake's benchmark file of the job,
``RESULTS_DIR/benchmarks/simulate/campaign/...tsv``, column ``s``: one thread, so its CPU-seconds
including the process start, which the run's own ``timing.total_s`` leaves out) to the model of
``allocate.chunk_cpu_s``::

    per_chunk_s + per_mtriangle_s T / 1e6 + (casts / 1e6) (per_mcast_s + per_mcast_channel_s K)

(T: mesh triangles, casts: the chunk's ray casts, K: traced channels; the features of
``wfcommon.chunk_features``).  Prints the coefficients as the YAML of ``targets.cost_model`` and the
relative error of the model over the chunks (median, 90th percentile), and the same for the model
in the config file given with ``--config`` (default configs/campaign/default.yaml).
"""

from __future__ import annotations

import argparse
import glob
import json
import sys
from pathlib import Path

import numpy as np
import yaml

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "workflow" / "scripts"))
import allocate  # noqa: E402
import wfcommon  # noqa: E402

KEYS = ("per_chunk_s", "per_mtriangle_s", "per_mcast_s", "per_mcast_channel_s")


def _errors(pred, measured) -> str:
    rel = np.abs(pred - measured) / measured
    return f"median {100 * np.median(rel):.1f} %, 90th percentile {100 * np.percentile(rel, 90):.1f} %"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", help="the outdir of a campaign run")
    ap.add_argument("--config", default=str(REPO / "configs" / "campaign" / "default.yaml"))
    args = ap.parse_args(argv)
    paths = sorted(glob.glob(str(Path(args.results) / "runs" / "campaign" / "*" / "theta*" / "chunk*" / "summary.json")))
    if len(paths) < len(KEYS):
        print(f"chunk_cost_model: {len(paths)} chunk summaries under {args.results}/runs/campaign; need >= {len(KEYS)}",
              file=sys.stderr)
        return 2
    results = Path(args.results)
    summaries = [json.loads(Path(p).read_text()) for p in paths]
    feats = [wfcommon.chunk_features([s]) for s in summaries]
    measured = []
    for p in paths:
        rel = Path(p).parent.relative_to(results / "runs")
        bench = results / "benchmarks" / "simulate" / rel.parent / f"{rel.name}.tsv"
        if not bench.exists():
            print(f"chunk_cost_model: no benchmark file {bench} for {p}", file=sys.stderr)
            return 2
        measured.append(float(bench.read_text().splitlines()[1].split("\t")[0]))
    measured = np.array(measured)
    x = np.array([[1.0, f["triangles"] / 1e6, f["casts"] / 1e6, f["casts"] * f["traced_channels"] / 1e6] for f in feats])
    coef = np.linalg.lstsq(x, measured, rcond=None)[0]
    fitted = dict(zip(KEYS, (round(float(c), 4) for c in coef)))
    print(f"{len(paths)} chunks, {measured.sum():.0f} job-seconds; fitted cost_model (targets.cost_model):")
    print(yaml.safe_dump({"cost_model": fitted}, sort_keys=False).rstrip())
    print(f"fitted model: {_errors(np.array([allocate.chunk_cpu_s(f, fitted) for f in feats]), measured)}")
    model = ((yaml.safe_load(Path(args.config).read_text()) or {}).get("targets") or {}).get("cost_model")
    if model is None:
        print(f"{args.config} has no targets.cost_model")
        return 0
    print(f"model of {args.config}: {_errors(np.array([allocate.chunk_cpu_s(f, model) for f in feats]), measured)}; "
          f"modelled {sum(allocate.chunk_cpu_s(f, model) for f in feats):.0f} CPU-s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
