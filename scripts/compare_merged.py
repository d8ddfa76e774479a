"""Are two campaign runs of the same commit and preset identical?

    python3 scripts/compare_merged.py OUTDIR_A OUTDIR_B

Compares every file under ``OUTDIR_A/merged`` with its namesake under ``OUTDIR_B/merged``
(``scripts/slurm_smoke.sh``: the SLURM run against a local ``--cores 2`` run): the same seeds must
give the same numbers, bit for bit.

* ``summary.json``: every field, exactly (NaN equals NaN), except the fields named in
  ``IGNORED_KEYS`` at any depth (wall-clock timings, software versions, host names); a string
  that contains its run's own outdir is compared with that outdir replaced by ``{outdir}``.
* ``*.exr``: every channel, exactly (``numpy.array_equal``, NaN equals NaN), same names, shapes
  and dtypes.
* ``*.npz``: every array, the same way.
* Any other file must exist in both trees; its content is not compared (it is listed).

Exits 1 on the first difference, naming the file and the field or channel; exits 2 on bad input
(no merged results, which would make the check vacuous). Prints the number of files and
channels compared.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from pathlib import Path

import numpy as np

#: summary.json fields that legitimately differ between two runs of the same commit
IGNORED_KEYS = frozenset({"timing", "versions", "host", "hostname"})


class Difference(Exception):
    """The first difference between the two trees (message: file and field)."""


def _normalise_paths(value, outdir_patterns):
    if isinstance(value, str):
        for pattern in outdir_patterns:
            value = pattern.sub("{outdir}", value)
        return value
    if isinstance(value, dict):
        return {k: _normalise_paths(v, outdir_patterns) for k, v in value.items() if k not in IGNORED_KEYS}
    if isinstance(value, list):
        return [_normalise_paths(v, outdir_patterns) for v in value]
    return value


def _outdir_patterns(outdir: Path):
    """A run's outdir as written in its files: as given and absolute, as a whole path component."""
    forms = sorted({str(outdir).rstrip("/"), str(outdir.resolve())}, key=len, reverse=True)
    return [re.compile(re.escape(f) + r"(?=/|$)") for f in forms]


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


def _read_npz(path: Path) -> dict:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _read_exr(path: Path) -> dict:
    from simcore.sensor import read_exr

    return read_exr(path)


def compare_trees(outdir_a, outdir_b) -> dict:
    """Compare ``outdir_a/merged`` with ``outdir_b/merged``; return the counts, raise Difference."""
    outdir_a, outdir_b = Path(outdir_a), Path(outdir_b)
    root_a, root_b = outdir_a / "merged", outdir_b / "merged"
    for root in (root_a, root_b):
        if not root.is_dir():
            raise ValueError(f"{root}: no such directory (not a finished campaign run)")
    files_a = {p.relative_to(root_a) for p in root_a.rglob("*") if p.is_file()}
    files_b = {p.relative_to(root_b) for p in root_b.rglob("*") if p.is_file()}
    if files_a != files_b:
        only = sorted(files_a ^ files_b)
        side = {f: str(root_a if f in files_a else root_b) for f in only}
        raise Difference(f"merged/{only[0]}: only in {side[only[0]]} ({len(only)} file(s) in one tree only)")
    patterns_a, patterns_b = _outdir_patterns(outdir_a), _outdir_patterns(outdir_b)
    counts = {"summary_files": 0, "summary_fields": 0, "exr_files": 0, "exr_channels": 0,
              "npz_files": 0, "npz_arrays": 0, "not_compared": []}
    for rel in sorted(files_a):
        where = f"merged/{rel}"
        pa, pb = root_a / rel, root_b / rel
        if rel.name == "summary.json":
            ja = _normalise_paths(json.loads(pa.read_text()), patterns_a)
            jb = _normalise_paths(json.loads(pb.read_text()), patterns_b)
            counts["summary_fields"] += compare_json(ja, jb, where)
            counts["summary_files"] += 1
        elif rel.suffix == ".exr":
            counts["exr_channels"] += compare_arrays(_read_exr(pa), _read_exr(pb), where)
            counts["exr_files"] += 1
        elif rel.suffix == ".npz":
            counts["npz_arrays"] += compare_arrays(_read_npz(pa), _read_npz(pb), where)
            counts["npz_files"] += 1
        else:
            counts["not_compared"].append(str(rel))
    if counts["summary_files"] == 0 or counts["exr_files"] == 0:
        raise ValueError(f"{root_a}: no merged summary.json or sensor.exr to compare")
    return counts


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
    print(
        f"compare_merged: identical: {c['summary_files']} summary.json ({c['summary_fields']} fields), "
        f"{c['exr_files']} EXR files ({c['exr_channels']} channels), "
        f"{c['npz_files']} npz files ({c['npz_arrays']} arrays) under {args.outdir_a}/merged and {args.outdir_b}/merged"
    )
    if c["not_compared"]:
        print(f"compare_merged: present in both, content not compared: {', '.join(c['not_compared'])}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
