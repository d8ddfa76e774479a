"""Array plumbing shared by the optics modules' array wrappers around their per-element kernels."""

from __future__ import annotations

import numpy as np


def broadcast_rows(*vectors):
    """Broadcast 3-vector arrays together; return them as contiguous ``(N, 3)`` and the common shape."""
    arrays = np.broadcast_arrays(*[np.asarray(v, dtype=np.float64) for v in vectors])
    return [np.ascontiguousarray(a).reshape(-1, 3) for a in arrays], arrays[0].shape
