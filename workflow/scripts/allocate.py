"""Checkpoint `allocate`: after a simulation round, the status of every entry and its chunks in
the next round (docs/statistics.md, "How the campaign uses it").

An answered entry (resolved or bounded, ADM and, for conductors, MDM) keeps its chunks. An open
entry asks for ``ceil(photons_needed / photons_per_chunk)`` chunks in all (at least one more), at
most ``max_chunks``. The round's photons are capped (``round_photons``): requests are granted in
the order of the photons each entry is predicted to need for its answer, cheapest first, so that
entries the cap lets reach their answer come before those predicted to need more than
``max_chunks`` (which get only what is left); a request the rest of the round's photons cannot
cover gets what is left, in whole chunks. An entry still open after the last round is ``budget``.
"""

import json
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import wfcommon  # noqa: E402


def allocate(estimates: dict, photons_per_chunk: int, max_chunks: int, round_photons: int) -> dict:
    """``{entry: estimate}`` (the rule estimate's JSON) -> ``{entry: allocation}`` (module docstring)."""
    out, requests = {}, []
    for key, est in estimates.items():
        head = est["headline"]
        n = int(est["chunks"])
        needed_chunks = math.ceil(head["photons_needed"] / photons_per_chunk)
        want = n if head["answered"] else min(max_chunks, max(n + 1, needed_chunks))
        reachable = head["answered"] or needed_chunks <= max_chunks
        lobe = est["grids"][head["grid"]]["lobes"][f"{head['fraction']:g}"]
        out[key] = {"chunks": n, "next_chunks": n, "requested_chunks": want, "answered": head["answered"],
                    "at_cap": n >= max_chunks, "reachable_within_cap": reachable, "photons_needed": head["photons_needed"],
                    **{f"{q}_status": lobe[q]["status"] for q in ("adm", "mdm") if q in lobe},
                    **{f"{q}_interval": [lobe[q]["value"], lobe[q]["low"], lobe[q]["high"]] for q in ("adm", "mdm") if q in lobe}}
        if want > n:
            requests.append((head["photons_needed"], key, want - n))
    left = int(round_photons) // int(photons_per_chunk)  # chunks this round may add in all
    for _, key, extra in sorted(requests):
        grant = min(extra, left)
        out[key]["next_chunks"] += grant
        left -= grant
    return out


if "snakemake" in globals():
    sm = snakemake  # noqa: F821  (injected by Snakemake)
    estimates = {key: wfcommon.read_json(path) for key, path in zip(sm.params.entries, sm.input)}
    out = allocate(estimates, int(sm.params.photons_per_chunk), int(sm.params.max_chunks), int(sm.params.round_photons))
    with open(sm.log[0], "w") as log:
        for key, e in out.items():
            print(f"{key}: {e['chunks']} -> {e['next_chunks']} chunks (asked {e['requested_chunks']}; "
                  f"{'answered' if e['answered'] else 'open'}; needs {e['photons_needed']:.3g} photons)", file=log)
        n_open = sum(not v["answered"] for v in out.values())
        print(f"round {sm.params.round}: {len(out) - n_open} of {len(out)} answered; "
              f"{sum(v['next_chunks'] - v['chunks'] for v in out.values())} chunks scheduled", file=log)
    wfcommon.write_text_atomic(sm.output[0], json.dumps(out, indent=1))
