"""Checkpoint `allocate`: after a simulation round, the status of every entry and its chunks in
the next round (docs/statistics.md, "How the campaign uses it").

An answered entry (resolved or bounded, ADM and, for conductors, MDM) keeps its chunks. An open
entry asks for ``ceil(photons_needed / photons_per_chunk)`` chunks in all (at least one more), at
most ``max_chunks``. What a round may add to one entry is capped in CPU-seconds
(``entry_round_cpu_s``, at least one chunk), because the campaign's budget is time and a photon of a
three-layer metal stack costs several times one of a single dielectric interface. The cap is per
entry, so an entry's chunks depend on its own estimates only, never on the entries run with it:
``--config 'campaign={sims: {sim01: [65]}}'`` replicates an entry as the whole campaign runs it. A
chunk's CPU-seconds come from a cost model of deterministic features of the entry's chunks
(:func:`chunk_cpu_s`, ``targets.cost_model``), not from measured times, so that a rerun on another
machine schedules the same chunks and gives the same numbers. An entry still open after the last
round is ``budget`` (or ``threshold``, docs/statistics.md section 4).
"""

import json
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import wfcommon  # noqa: E402


def chunk_cpu_s(features: dict, model: dict) -> float:
    """Modelled CPU-seconds of one chunk of an entry, from the deterministic features of its chunks
    (the rule estimate's ``chunk_features``): ``triangles`` of the meshes, mean ray ``casts`` per chunk
    and ``traced_channels``::

        per_chunk_s + per_mtriangle_s T / 1e6 + (casts / 1e6) (per_mcast_s + per_mcast_channel_s K)

    (process start, mesh and Embree build; tracing; the per-wavelength Stokes events).  The
    coefficients are ``targets.cost_model``, fitted by ``python scripts/chunk_cost_model.py RESULTS``."""
    m_casts = float(features["casts"]) / 1e6
    return (float(model["per_chunk_s"]) + float(model["per_mtriangle_s"]) * float(features["triangles"]) / 1e6
            + m_casts * (float(model["per_mcast_s"]) + float(model["per_mcast_channel_s"]) * float(features["traced_channels"])))


def allocate_entry(est: dict, photons_per_chunk: int, max_chunks: int, entry_round_cpu_s: float, cost_model: dict) -> dict:
    """One entry's estimate (the rule estimate's JSON) -> its allocation for the next round (module docstring)."""
    head = est["headline"]
    n = int(est["chunks"])
    needed_chunks = math.ceil(head["photons_needed"] / photons_per_chunk)
    want = n if head["answered"] else min(max_chunks, max(n + 1, needed_chunks))
    reachable = head["answered"] or needed_chunks <= max_chunks
    cpu_chunk = chunk_cpu_s(est["chunk_features"], cost_model)
    cpu_needed = 0.0 if head["answered"] else max(needed_chunks - n, 1) * cpu_chunk
    grant = min(want - n, max(1, int(float(entry_round_cpu_s) // cpu_chunk))) if want > n else 0
    lobe = est["grids"][head["grid"]]["lobes"][f"{head['fraction']:g}"]
    return {"chunks": n, "next_chunks": n + grant, "requested_chunks": want, "answered": head["answered"],
            "at_cap": n >= max_chunks, "reachable_within_cap": reachable, "photons_needed": head["photons_needed"],
            "chunk_cpu_s_model": cpu_chunk, "cpu_s_needed_model": cpu_needed,
            **{f"{q}_status": lobe[q]["status"] for q in ("adm", "mdm") if q in lobe},
            **{f"{q}_interval": [lobe[q]["value"], lobe[q]["low"], lobe[q]["high"]] for q in ("adm", "mdm") if q in lobe}}


def allocate(estimates: dict, photons_per_chunk: int, max_chunks: int, entry_round_cpu_s: float, cost_model: dict) -> dict:
    """``{entry: estimate}`` -> ``{entry: allocation}``, each entry on its own (:func:`allocate_entry`)."""
    return {key: allocate_entry(est, photons_per_chunk, max_chunks, entry_round_cpu_s, cost_model)
            for key, est in estimates.items()}


if "snakemake" in globals():
    sm = snakemake  # noqa: F821  (injected by Snakemake)
    estimates = {key: wfcommon.read_json(path) for key, path in zip(sm.params.entries, sm.input)}
    out = allocate(estimates, int(sm.params.photons_per_chunk), int(sm.params.max_chunks), float(sm.params.entry_round_cpu_s),
                   dict(sm.params.cost_model))
    with open(sm.log[0], "w") as log:
        for key, e in out.items():
            print(f"{key}: {e['chunks']} -> {e['next_chunks']} chunks (asked {e['requested_chunks']}; "
                  f"{'answered' if e['answered'] else 'open'}; needs {e['photons_needed']:.3g} photons, "
                  f"{e['cpu_s_needed_model']:.0f} CPU-s at {e['chunk_cpu_s_model']:.1f} a chunk)", file=log)
        n_open = sum(not v["answered"] for v in out.values())
        added = [(v["next_chunks"] - v["chunks"], v["chunk_cpu_s_model"]) for v in out.values()]
        print(f"round {sm.params.round}: {len(out) - n_open} of {len(out)} answered; "
              f"{sum(c for c, _ in added)} chunks scheduled, {sum(c * t for c, t in added):.0f} modelled CPU-s", file=log)
    wfcommon.write_text_atomic(sm.output[0], json.dumps(out, indent=1))
