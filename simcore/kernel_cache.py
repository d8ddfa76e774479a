"""Keeps numba's on-disk kernel cache honest across modules.

Numba keys a cached kernel by its own source file only (its timestamp and size), but a kernel
that calls or inlines functions of other modules compiles their code into itself: after an edit
of those modules it would load stale from the cache.  :func:`drop_stale` removes a module's
cached kernels whenever the source of any module it depends on has changed.
"""

from __future__ import annotations

import hashlib
from pathlib import Path


def drop_stale(module_file: str, *dependency_files: str) -> None:
    """Delete ``module_file``'s numba cache files if a dependency's source changed since they were made."""
    source = Path(module_file)
    cache = source.parent / "__pycache__"
    digest = hashlib.sha256(b"".join(Path(f).read_bytes() for f in dependency_files)).hexdigest()
    stamp = cache / f"{source.stem}.deps-sha256"
    try:
        if stamp.read_text() == digest:
            return
    except OSError:
        pass
    for stale in cache.glob(f"{source.stem}.*.nb[ic]"):
        stale.unlink(missing_ok=True)
    try:
        cache.mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError:  # a read-only installation: numba does not cache there either
        pass
