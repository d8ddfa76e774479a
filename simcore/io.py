"""Atomic file output: the one way the package writes a result file.

Every writer goes through :func:`atomic_path`: the data go to a hidden temporary file in the
destination's folder whose name carries the process id and the thread id, which is then
renamed onto the destination with :func:`os.replace`.  A reader (or Snakemake, or a resumed
run) therefore sees either the old file or the complete new one, never a partial file, and
concurrent writers of the same file never share a temporary name.  If the writer fails, the
temporary file is removed and the destination is left as it was.
"""

from __future__ import annotations

import contextlib
import json
import os
import threading
import zipfile
from pathlib import Path
from typing import Iterator

import numpy as np


def temporary_name(path) -> Path:
    """Hidden name beside ``path`` with the process and thread ids, keeping ``path``'s suffix
    (``np.savez`` and ``Figure.savefig`` choose the format from it)."""
    path = Path(path)
    return path.with_name(f".{path.stem}.{os.getpid()}.{threading.get_ident()}.tmp{path.suffix}")


@contextlib.contextmanager
def atomic_path(path) -> Iterator[Path]:
    """Yield a temporary path to write; on success it replaces ``path``, on failure it is removed."""
    path = Path(path)
    tmp = temporary_name(path)
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def json_default(obj):
    """JSON encoding of numpy scalars and arrays, complex numbers (``[re, im]``) and plain objects."""
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, complex):
        return [obj.real, obj.imag]
    if hasattr(obj, "__dict__"):
        return obj.__dict__
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def write_text(path, text: str) -> None:
    """Write ``text`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def write_json(path, data) -> None:
    """Write ``data`` as indented JSON atomically (numpy values allowed, see :func:`json_default`)."""
    write_text(path, json.dumps(data, indent=1, default=json_default))


def write_npz(path, compress: bool = True, **arrays) -> None:
    """Write an ``.npz`` archive atomically, deflated at zlib level 1 (``compress=False``: stored).

    The archive is what ``np.savez_compressed`` (``np.savez``) writes, and ``np.load`` reads it.
    Level 1 instead of 6: on the float32 batch images of a campaign chunk it is 3 % larger and a
    quarter faster to write, and as fast to read (``benchmarks/analysis_io.py --chunk``).  The
    float64 cell sums of ``cells.npz`` hardly compress, so they are stored."""
    method = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
    with atomic_path(path) as tmp, zipfile.ZipFile(tmp, "w", method, compresslevel=1 if compress else None) as archive:
        for name, array in arrays.items():
            with archive.open(f"{name}.npy", "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(array), allow_pickle=False)


def save_figure(fig, path, **savefig_kw) -> None:
    """Save a matplotlib figure atomically and close it."""
    import matplotlib.pyplot as plt

    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, **savefig_kw)
    finally:
        plt.close(fig)
