"""Merge independent runs ("chunks") of one scene and angle into one run.

Every chunk is a complete ``simcore run`` output (``summary.json`` + ``sensor.exr``) with its
own seed.  A BRDF image of a run is ``sum of weights / (N_hit * pixel area)``, so the BRDF of
all chunks together is the **N_hit-weighted average** of the chunk images,
``f = sum_c N_hit,c f_c / sum_c N_hit,c``, which is exactly what one run with all the photons
would have produced.  The energy split (fractions of photons that hit) is averaged with the
same weights; counters, photons and timings are summed.

The merged directory has the layout of a run (so ``simcore table`` works on it) plus:

* ``summary.json`` -> ``chunks``: per chunk ``{dir, seed, photons, hit, energy}`` (the
  per-chunk energy split, for chunk-to-chunk standard errors), ``seeds``;
* ``halves.npz``: the S0 images (all orders) of two independent halves of the chunks
  (even-numbered chunks -> half A, odd -> half B; a single chunk is halved by its batches of
  ``batches.npz``, even batches -> A, odd -> B), each half N_hit-weighted, as arrays
  ``pol`` / ``nonpol`` of shape ``(2, R, R, K)`` plus ``n_hit`` ``(2,)`` -- the input of the
  noise floor in :mod:`simcore.analysis.difference`.  The chunk directories themselves are
  left in place, so per-chunk images stay available.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .. import io
from ..errors import InputError
from ..sensor import read_exr, wavelength_tag, write_exr

#: Summary fields that must agree between chunks of one merge.
MUST_AGREE = ("scene", "theta_deg", "wavelengths_nm", "layers")


def load_chunk(run_dir):
    run_dir = Path(run_dir)
    s, e = run_dir / "summary.json", run_dir / "sensor.exr"
    if not s.exists() or not e.exists():
        raise InputError("chunk", f"{run_dir} holds no finished run (needs summary.json and sensor.exr)")
    return json.loads(s.read_text()), read_exr(e)


def merge_weights(n_hit) -> np.ndarray:
    """Normalised N_hit weights; chunks with no hit get weight 0 (all zero -> equal weights)."""
    n = np.asarray(n_hit, float)
    if n.sum() <= 0:
        return np.full(n.shape, 1.0 / len(n))
    return n / n.sum()


def weighted_images(channel_sets, n_hit) -> dict:
    """N_hit-weighted average of every channel over chunks (all chunks must have the same channels)."""
    names = list(channel_sets[0])
    for i, ch in enumerate(channel_sets[1:], 1):
        if set(ch) != set(names):
            missing = sorted(set(names) ^ set(ch))[:3]
            raise InputError("chunk", f"chunk {i} has different sensor channels ({', '.join(missing)} ...)")
    w = merge_weights(n_hit)
    out = {}
    for name in names:
        acc = np.zeros(channel_sets[0][name].shape, np.float64)
        for wc, ch in zip(w, channel_sets):
            acc += wc * ch[name].astype(np.float64)
        out[name] = acc
    return out


def weighted_energy(energies, n_hit):
    """The ``N_hit``-weighted mean of energy splits (``{mode: {key: [per wavelength]}}``)."""
    w = merge_weights(n_hit)
    out = {}
    for mode in energies[0]:
        out[mode] = {}
        for key in energies[0][mode]:
            vals = np.array([e[mode][key] for e in energies], float)  # (chunks, K)
            out[mode][key] = (w[:, None] * vals).sum(axis=0).tolist()
    return out


def merge_summaries(summaries, chunk_dirs=None) -> dict:
    first = summaries[0]
    for i, s in enumerate(summaries[1:], 1):
        for key in MUST_AGREE:
            if s.get(key) != first.get(key):
                raise InputError("chunk", f"chunk {i} differs in {key!r}: {s.get(key)!r} vs {first.get(key)!r}")
        if s["sensor"]["resolution"] != first["sensor"]["resolution"]:
            raise InputError("chunk", f"chunk {i} has sensor resolution {s['sensor']['resolution']}, not {first['sensor']['resolution']}")
    seeds = [s["seed"] for s in summaries]
    if len(set(seeds)) != len(seeds):
        raise InputError("chunk", f"chunks repeat a seed ({seeds}): they are not independent")
    n_hit = [s["counters"]["hit"] for s in summaries]
    merged = json.loads(json.dumps({k: v for k, v in first.items() if not k.startswith("_")}))
    merged["photons"] = int(sum(s["photons"] for s in summaries))
    merged["seed"] = seeds[0]
    merged["seeds"] = seeds
    merged["counters"] = {k: int(sum(s["counters"].get(k, 0) for s in summaries)) for k in first["counters"]}
    merged["energy"] = weighted_energy([s["energy"] for s in summaries], n_hit)
    timing = {}
    for key in ("total_s", "mesh_s", "trace_s", "setup_s", "photon_trace_s", "cast_s", "casts"):
        timing[key] = sum((s.get("timing", {}).get(key) or 0) for s in summaries)
    timing["workers"] = first.get("timing", {}).get("workers")
    timing["note"] = "sums over chunks (CPU-seconds of the chunk runs)"
    merged["timing"] = timing
    merged["chunks"] = [
        {"dir": str(d) if d is not None else None, "seed": s["seed"], "photons": s["photons"],
         "hit": s["counters"]["hit"], "energy": s["energy"]}
        for d, s in zip(chunk_dirs or [None] * len(summaries), summaries)
    ]
    merged["merge"] = {"method": "N_hit-weighted average of BRDF images and energy split; counters summed",
                       "n_chunks": len(summaries), "halves": "even chunk index -> A, odd -> B"}
    return merged


def half_images(channel_sets, n_hit, wavelengths_nm):
    """S0 (all orders) of the two halves: ``{"pol": (2,R,R,K) | None, "nonpol": ..., "n_hit": (2,)}``."""
    idx = {"A": list(range(0, len(channel_sets), 2)), "B": list(range(1, len(channel_sets), 2))}
    if not idx["B"]:
        raise InputError("chunks", "the noise floor needs at least 2 chunks", ">= 2")
    out = {"n_hit": np.array([sum(n_hit[i] for i in idx[h]) for h in "AB"], float)}
    for mode in ("pol", "nonpol"):
        names = [f"{mode}.S0.{wavelength_tag(w)}" for w in wavelengths_nm]
        if names[0] not in channel_sets[0]:
            out[mode] = None
            continue
        halves = []
        for h in "AB":
            sub = [channel_sets[i] for i in idx[h]]
            w = merge_weights([n_hit[i] for i in idx[h]])
            img = sum(wc * np.stack([c[n].astype(np.float64) for n in names], axis=-1) for wc, c in zip(w, sub))
            halves.append(img)
        out[mode] = np.stack(halves).astype(np.float32)
    return out


def batch_halves(batches) -> dict:
    """The halves of one chunk from its batch images (even batches -> A, odd -> B), in the layout
    of :func:`half_images`.  ``batches``: the arrays of :func:`simcore.sensor.batch_images`, or the
    path of a ``batches.npz`` holding them."""
    if not hasattr(batches, "keys"):
        with np.load(batches) as b:
            return batch_halves({k: b[k] for k in b})
    n_hit = np.asarray(batches["n_hit"], float)
    if len(n_hit) < 2:
        raise InputError("chunks", f"a chunk of {len(n_hit)} batch; the noise floor needs 2 chunks or 2 batches", ">= 2")
    out = {"n_hit": np.array([n_hit[0::2].sum(), n_hit[1::2].sum()])}
    for mode in ("pol", "nonpol"):
        if mode not in batches:
            out[mode] = None
            continue
        imgs = np.asarray(batches[mode])
        k = imgs.shape[-1]
        if k > 1 and imgs.strides[-1] == 0:  # one traced channel broadcast to K wavelengths: halve it once
            imgs = imgs[..., :1]
        imgs = imgs.astype(np.float64)
        halves = np.stack([np.tensordot(merge_weights(n_hit[h::2]), imgs[h::2], axes=1) for h in (0, 1)]).astype(np.float32)
        out[mode] = np.broadcast_to(halves, halves.shape[:-1] + (k,))
    return out


def write_halves(path, halves: dict) -> None:
    """``halves.npz``: the arrays of :func:`half_images` / :func:`batch_halves` (absent modes left out)."""
    io.write_npz(path, **{k: v for k, v in halves.items() if v is not None})


def merge_runs(chunk_dirs, out_dir) -> dict:
    """Merge finished chunk runs into ``out_dir``; return the merged summary."""
    chunk_dirs = [Path(d) for d in chunk_dirs]
    if not chunk_dirs:
        raise InputError("chunks", "nothing to merge", ">= 1 chunk")
    loaded = [load_chunk(d) for d in chunk_dirs]
    summaries = [s for s, _ in loaded]
    channels = [c for _, c in loaded]
    merged = merge_summaries(summaries, chunk_dirs)
    n_hit = [s["counters"]["hit"] for s in summaries]
    images = weighted_images(channels, n_hit)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_exr(out / "sensor.exr", {k: v.astype(np.float32) for k, v in images.items()})
    if len(chunk_dirs) >= 2:
        halves = half_images(channels, n_hit, summaries[0]["wavelengths_nm"])
    elif (chunk_dirs[0] / "halves.npz").exists():  # a campaign chunk halved by its batches as it ran
        with np.load(chunk_dirs[0] / "halves.npz") as h:
            halves = {k: h[k] for k in h}
    elif (chunk_dirs[0] / "batches.npz").exists():
        halves = batch_halves(chunk_dirs[0] / "batches.npz")
    else:
        halves = None
    if halves is not None:
        write_halves(out / "halves.npz", halves)
    io.write_json(out / "summary.json", merged)
    return merged


def energy_standard_errors(summary: dict, mode: str = "nonpol") -> dict:
    """Per energy quantity: mean, binomial SE and chunk-to-chunk SE (first wavelength).

    * binomial: ``sqrt(p (1 - p) / N_hit)`` -- exact when every photon carries weight 0 or 1
      (true for the mirror, and for the dielectric up to the sampling-probability clamp);
    * chunks: from the N_hit-weighted scatter of the chunk values,
      ``sqrt(sum_c w_c (x_c - mean)^2 / (C - 1))`` with ``w_c = N_c / N`` (NaN with fewer than
      2 chunks; with few chunks this estimate is itself noisy).
    """
    n_hit_total = summary["counters"]["hit"]
    chunks = summary.get("chunks") or []
    out = {}
    for key, vals in summary["energy"][mode].items():
        p = float(vals[0])
        se_bin = float(np.sqrt(max(p * (1 - p), 0.0) / max(n_hit_total, 1)))
        se_chunk = float("nan")
        if len(chunks) >= 2:
            x = np.array([c["energy"][mode][key][0] for c in chunks], float)
            w = merge_weights([c["hit"] for c in chunks])
            mean = (w * x).sum()
            # chunk c has variance sigma^2 / N_c: sigma^2 ~ sum N_c (x_c - mean)^2 / (C - 1),
            # and the merged value has variance sigma^2 / N = sum w_c (x_c - mean)^2 / (C - 1)
            se_chunk = float(np.sqrt((w * (x - mean) ** 2).sum() / (len(x) - 1)))
        out[key] = {"value": p, "se_binomial": se_bin, "se_chunks": se_chunk}
    return out
