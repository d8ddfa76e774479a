"""Are two campaign runs of the same commit and preset identical?

    python3 scripts/compare_merged.py OUTDIR_A OUTDIR_B

Compares the campaign's results under ``OUTDIR_A`` with their namesakes under ``OUTDIR_B``
(``scripts/slurm_smoke.sh``: the SLURM run against a local ``--cores 2`` run): the same seeds must
give the same numbers, bit for bit. Four folders of each outdir, each of which must hold the same
files in both runs:

* ``merged/`` (every merged entry):

  * ``summary.json``: every field, exactly (NaN equals NaN), except the fields named in
    ``IGNORED_KEYS`` at any depth (software versions, host names) and, in ``timing``, the measured
    times named in ``WALL_CLOCK_TIMING_KEYS``; the deterministic counters of ``timing`` are compared
    (``casts``, the ray casts of all chunks, and ``workers``, 1 for every campaign chunk whatever
    runs it: ``workflow/scripts/simulate_chunk.py``). A string that contains either run's outdir
    is compared with that outdir replaced by ``{outdir}`` (so a copy of a run, whose files name the
    outdir it was made in, equals its original).
  * ``*.exr``: every channel, exactly (``numpy.array_equal``, NaN equals NaN), same names, shapes
    and dtypes.
  * ``*.npz``: every array, the same way.

* ``summary/`` (the tables of ``workflow/scripts/summary.py`` and ``stability.py``):

  * ``*.csv``: the same header (columns in the same order) and the same number of rows; every cell
    exactly as written, so a value equals only itself and NaN (an empty cell) equals NaN; except the
    columns named in ``WALL_CLOCK_COLUMNS``.
  * ``*.md``: compared line by line, exactly, after masking the columns of ``WALL_CLOCK_COLUMNS``
    in their markdown tables (``summary.md``'s "CPU s"); the text around the tables is compared too.
  * ``*.json`` (``status_counts.json``): every field, exactly, as above.

* ``estimates/`` (every interval estimate the allocation read, ``*.json``) and ``rounds/`` (every
  allocation, ``*.json``; a preset of one round has none, then both runs must lack the folder):
  every field, exactly, as above; the estimates' ``timing.cpu_s`` is a measured time
  (``WALL_CLOCK_TIMING_KEYS``). The allocation itself uses only the modelled cost of
  ``chunk_features``, which is compared.

* Any other file (the figures) must exist in both trees; its content is not compared (it is
  listed).

Exits 1 on the first difference, naming the file and the field, cell, line or channel; exits 2 on
bad input (no merged results, summary tables or estimates, which would make the check vacuous).
Prints what it compared: the number of files and, per kind, of fields, rows, cells, lines,
channels and arrays.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import re
import sys
from pathlib import Path

import numpy as np

#: fields of every compared JSON that legitimately differ between two runs of the same commit,
#: at any depth: software versions and host names
IGNORED_KEYS = frozenset({"versions", "host", "hostname"})

#: fields of a ``timing`` mapping (at any depth of a compared JSON) that are measured times, so
#: differ from run to run: the chunk runs' ``total_s``, ``mesh_s`` (the mesh build, or its read from
#: the heightfield cache), ``trace_s``, ``setup_s``, ``photon_trace_s``, ``cast_s`` and ``phase_s``
#: (simcore/engine.py, summed over the chunks by simcore/analysis/merge.py), and an estimate's
#: ``cpu_s``, the sum of its chunks' ``total_s`` (workflow/scripts/estimate.py).  Every other field
#: of ``timing`` is compared: ``casts`` (ray casts, a function of the seeds), ``workers`` (fixed to 1
#: by the campaign's rules, not taken from the machine) and the merge's ``note``.
WALL_CLOCK_TIMING_KEYS = frozenset({"total_s", "mesh_s", "trace_s", "setup_s", "photon_trace_s", "cast_s",
                                    "phase_s", "cpu_s"})

#: columns of the summary tables (file name under ``summary/`` -> column names) that derive from
#: measured time and are not compared:
#: * ``summary_by_angle.csv`` ``cpu_s``: an entry's CPU-seconds, the measured ``cpu_time`` of every
#:   job of the entry from its Snakemake benchmark file (workflow/scripts/summary.py, ``entry_cpu_s``);
#: * ``summary.md`` "CPU s": the same ``cpu_s``, in the table "Every entry".
#: No other column of summary/ derives from a time: the rounds an entry took follow from the
#: allocation's modelled cost (workflow/scripts/allocate.py), not from measured times.
WALL_CLOCK_COLUMNS = {
    "summary_by_angle.csv": frozenset({"cpu_s"}),
    "summary.md": frozenset({"CPU s"}),
}

MASK = "(not compared)"


class Difference(Exception):
    """The first difference between the two trees (message: file and field)."""


def _normalise(value, outdir_patterns, in_timing=False):
    """``value`` without the ignored fields, its outdir replaced by ``{outdir}``."""
    if isinstance(value, str):
        for pattern in outdir_patterns:
            value = pattern.sub("{outdir}", value)
        return value
    if isinstance(value, dict):
        return {k: _normalise(v, outdir_patterns, k == "timing") for k, v in value.items()
                if k not in IGNORED_KEYS and not (in_timing and k in WALL_CLOCK_TIMING_KEYS)}
    if isinstance(value, list):
        return [_normalise(v, outdir_patterns) for v in value]
    return value


def _outdir_patterns(*outdirs: Path):
    """The runs' outdirs as written in their files: as given and absolute, as a whole path component."""
    forms = sorted({f for o in outdirs for f in (str(o).rstrip("/"), str(o.resolve()))}, key=len, reverse=True)
    return [re.compile(re.escape(f) + r"(?=/|$)") for f in forms]


def _leaves(value) -> int:
    if isinstance(value, dict):
        return sum(_leaves(v) for v in value.values())
    if isinstance(value, list):
        return sum(_leaves(v) for v in value)
    return 1


def _timing_leaves(value) -> int:
    """The number of fields inside ``timing`` mappings of a normalised JSON value."""
    if isinstance(value, dict):
        return sum(_leaves(v) if k == "timing" else _timing_leaves(v) for k, v in value.items())
    if isinstance(value, list):
        return sum(_timing_leaves(v) for v in value)
    return 0


def compare_json(a, b, where: str) -> int:
    """Raise Difference at the first unequal field; return the number of leaf fields compared."""
    if isinstance(a, dict) and isinstance(b, dict):
        if set(a) != set(b):
            only = sorted(set(a) ^ set(b))
            raise Difference(f"{where}: keys differ ({', '.join(map(str, only[:5]))})")
        return sum(compare_json(a[k], b[k], f"{where}/{k}") for k in sorted(a))
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            raise Difference(f"{where}: lengths differ ({len(a)} != {len(b)})")
        return sum(compare_json(x, y, f"{where}[{i}]") for i, (x, y) in enumerate(zip(a, b)))
    if type(a) is not type(b):
        raise Difference(f"{where}: types differ ({type(a).__name__} {a!r} != {type(b).__name__} {b!r})")
    if isinstance(a, float) and math.isnan(a) and math.isnan(b):
        return 1
    if a != b:
        raise Difference(f"{where}: {a!r} != {b!r}")
    return 1


def compare_arrays(a: dict, b: dict, where: str) -> int:
    """Raise Difference at the first unequal array; return the number of arrays compared."""
    if set(a) != set(b):
        only = sorted(set(a) ^ set(b))
        raise Difference(f"{where}: channels differ ({', '.join(only[:5])})")
    for name in sorted(a):
        x, y = np.asarray(a[name]), np.asarray(b[name])
        if x.shape != y.shape or x.dtype != y.dtype:
            raise Difference(f"{where}: channel {name}: {x.dtype}{list(x.shape)} != {y.dtype}{list(y.shape)}")
        equal = x == y
        if x.dtype.kind in "fc":
            equal |= np.isnan(x) & np.isnan(y)
        if not np.all(equal):
            diff = np.argwhere(~np.atleast_1d(equal))
            x, y = np.atleast_1d(x), np.atleast_1d(y)
            first = tuple(int(i) for i in diff[0])
            raise Difference(
                f"{where}: channel {name}: {len(diff)} element(s) differ, first at {first}: {x[first]!r} != {y[first]!r}"
            )
    return len(a)


def compare_csv(text_a: str, text_b: str, where: str, skip=frozenset()) -> tuple[int, int]:
    """Raise Difference at the first unequal cell (outside the columns ``skip``); return the
    numbers of rows and of cells compared."""
    rows_a, rows_b = list(csv.reader(text_a.splitlines())), list(csv.reader(text_b.splitlines()))
    if not rows_a or not rows_b:
        if rows_a or rows_b:
            raise Difference(f"{where}: empty in one run only")
        return 0, 0
    head_a, head_b = rows_a[0], rows_b[0]
    if head_a != head_b:
        only = [c for c in head_a if c not in head_b] + [c for c in head_b if c not in head_a]
        raise Difference(f"{where}: columns differ ({', '.join(only[:5]) or 'their order'})")
    if len(rows_a) != len(rows_b):
        raise Difference(f"{where}: rows differ ({len(rows_a) - 1} != {len(rows_b) - 1})")
    keep = [j for j, c in enumerate(head_a) if c not in skip]
    for i, (ra, rb) in enumerate(zip(rows_a[1:], rows_b[1:]), 1):
        if len(ra) != len(head_a) or len(rb) != len(head_a):
            raise Difference(f"{where}: row {i}: {len(ra)} and {len(rb)} cells, not {len(head_a)}")
        for j in keep:
            if ra[j] != rb[j]:
                label = ", ".join(f"{head_a[k]}={ra[k]}" for k in range(min(2, len(head_a))))
                raise Difference(f"{where}: row {i} ({label}), column {head_a[j]}: {ra[j]!r} != {rb[j]!r}")
    return len(rows_a) - 1, (len(rows_a) - 1) * len(keep)


def _md_cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def mask_markdown(text: str, columns=frozenset()) -> list[tuple[str, list | None]]:
    """The lines of ``text``, the cells of the columns named ``columns`` in its tables replaced by
    ``MASK``; each with the header of its table (None outside tables)."""
    out, header = [], None
    for line in text.split("\n"):
        if not line.startswith("|"):
            header = None
            out.append((line, None))
            continue
        cells = _md_cells(line)
        if header is None:
            header = cells
        elif columns and len(cells) == len(header) and not all(set(c) <= set("-: ") for c in cells):
            masked = [MASK if h in columns else c for h, c in zip(header, cells)]
            if masked != cells:
                line = "| " + " | ".join(masked) + " |"
        out.append((line, header))
    return out


def compare_markdown(text_a: str, text_b: str, where: str, skip=frozenset()) -> int:
    """Raise Difference at the first unequal line after masking the table columns ``skip``; return
    the number of lines compared."""
    a, b = mask_markdown(text_a, skip), mask_markdown(text_b, skip)
    for n, ((la, header), (lb, _)) in enumerate(zip(a, b), 1):
        if la != lb:
            ca, cb = _md_cells(la), _md_cells(lb)
            j = next((k for k in range(len(ca)) if ca[k] != cb[k]), None)
            if header is not None and len(ca) == len(cb) == len(header) and j is not None:
                raise Difference(f"{where}: line {n}, column {header[j]!r}: {ca[j]!r} != {cb[j]!r}")
            raise Difference(f"{where}: line {n}: {la!r} != {lb!r}")
    if len(a) != len(b):
        raise Difference(f"{where}: lines differ ({len(a)} != {len(b)})")
    return len(a)


def _read_npz(path: Path) -> dict:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _read_exr(path: Path) -> dict:
    from simcore.sensor import read_exr

    return read_exr(path)


#: the compared folders of an outdir: name -> whether a finished campaign run must have it
FOLDERS = {"merged": True, "summary": True, "estimates": True, "rounds": False}


def _files(root: Path) -> set:
    return {p.relative_to(root) for p in root.rglob("*") if p.is_file()}


def new_counts() -> dict:
    return {"summary_files": 0, "summary_fields": 0, "timing_fields": 0, "exr_files": 0, "exr_channels": 0,
            "npz_files": 0, "npz_arrays": 0, "csv_files": 0, "csv_rows": 0, "csv_cells": 0, "md_files": 0,
            "md_lines": 0, "json_files": 0, "json_fields": 0, "estimate_files": 0, "estimate_fields": 0,
            "round_files": 0, "round_fields": 0, "not_compared": []}


def _compare_file(folder: str, rel: Path, pa: Path, pb: Path, patterns, counts: dict):
    where = f"{folder}/{rel}"
    if rel.suffix == ".json":
        ja = _normalise(json.loads(pa.read_text()), patterns)
        jb = _normalise(json.loads(pb.read_text()), patterns)
        n = compare_json(ja, jb, where)
        counts["timing_fields"] += _timing_leaves(ja)
        kind = {"merged": "summary", "summary": "json", "estimates": "estimate", "rounds": "round"}[folder]
        if folder == "merged" and rel.name != "summary.json":
            kind = "json"
        counts[f"{kind}_fields"] += n
        counts[f"{kind}_files"] += 1
    elif rel.suffix == ".exr":
        counts["exr_channels"] += compare_arrays(_read_exr(pa), _read_exr(pb), where)
        counts["exr_files"] += 1
    elif rel.suffix == ".npz":
        counts["npz_arrays"] += compare_arrays(_read_npz(pa), _read_npz(pb), where)
        counts["npz_files"] += 1
    elif rel.suffix == ".csv":
        rows, cells = compare_csv(pa.read_text(), pb.read_text(), where, WALL_CLOCK_COLUMNS.get(rel.name, frozenset()))
        counts["csv_rows"] += rows
        counts["csv_cells"] += cells
        counts["csv_files"] += 1
    elif rel.suffix == ".md":
        counts["md_lines"] += compare_markdown(pa.read_text(), pb.read_text(), where,
                                               WALL_CLOCK_COLUMNS.get(rel.name, frozenset()))
        counts["md_files"] += 1
    else:
        counts["not_compared"].append(where)


def compare_trees(outdir_a, outdir_b) -> dict:
    """Compare the folders ``FOLDERS`` of ``outdir_a`` and ``outdir_b``; return the counts, raise
    Difference (the first difference) or ValueError (nothing to compare)."""
    outdir_a, outdir_b = Path(outdir_a), Path(outdir_b)
    patterns = _outdir_patterns(outdir_a, outdir_b)
    counts = new_counts()
    for folder, required in FOLDERS.items():
        root_a, root_b = outdir_a / folder, outdir_b / folder
        present = [root.is_dir() for root in (root_a, root_b)]
        if required and not all(present):
            root = root_a if not present[0] else root_b
            raise ValueError(f"{root}: no such directory (not a finished campaign run)")
        if not any(present):
            continue
        if not all(present):
            raise Difference(f"{folder}/: only in {root_a if present[0] else root_b}")
        files_a, files_b = _files(root_a), _files(root_b)
        if files_a != files_b:
            only = sorted(files_a ^ files_b)
            side = root_a if only[0] in files_a else root_b
            raise Difference(f"{folder}/{only[0]}: only in {side} ({len(only)} file(s) in one tree only)")
        for rel in sorted(files_a):
            _compare_file(folder, rel, root_a / rel, root_b / rel, patterns, counts)
        if folder == "merged" and (counts["summary_files"] == 0 or counts["exr_files"] == 0):
            raise ValueError(f"{root_a}: no merged summary.json or sensor.exr to compare")
        if folder == "summary" and counts["csv_files"] == 0:
            raise ValueError(f"{root_a}: no summary table (*.csv) to compare")
        if folder == "estimates" and counts["estimate_files"] == 0:
            raise ValueError(f"{root_a}: no interval estimate (*.json) to compare")
    return counts


def describe(c: dict) -> str:
    """One line: what was compared."""
    text = (f"merged: {c['summary_files']} summary.json ({c['summary_fields']} fields, {c['timing_fields']} of them "
            f"in timing), {c['exr_files']} EXR files ({c['exr_channels']} channels), "
            f"{c['npz_files']} npz files ({c['npz_arrays']} arrays); "
            f"summary: {c['csv_files']} CSV tables ({c['csv_rows']} rows, {c['csv_cells']} cells), "
            f"{c['md_files']} markdown files ({c['md_lines']} lines), {c['json_files']} JSON ({c['json_fields']} fields); "
            f"estimates: {c['estimate_files']} JSON ({c['estimate_fields']} fields); "
            f"rounds: {c['round_files']} JSON ({c['round_fields']} fields)")
    return text


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("outdir_a", type=Path)
    ap.add_argument("outdir_b", type=Path)
    args = ap.parse_args(argv)
    try:
        c = compare_trees(args.outdir_a, args.outdir_b)
    except ValueError as exc:
        print(f"compare_merged: {exc}", file=sys.stderr)
        return 2
    except Difference as exc:
        print(f"compare_merged: DIFFERENT ({args.outdir_a} vs {args.outdir_b}): {exc}", file=sys.stderr)
        return 1
    print(f"compare_merged: identical ({args.outdir_a} vs {args.outdir_b}): {describe(c)}")
    if c["not_compared"]:
        print(f"compare_merged: present in both, content not compared: {', '.join(c['not_compared'])}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
