"""World directions and the fixed polarisation frames over the sphere (xyxy and psps).

Definitions, closed forms and signs: docs/conventions.md, sections 1 and 5.
"""

from __future__ import annotations

import numpy as np

_Y = np.array([0.0, 1.0, 0.0])
_Z = np.array([0.0, 0.0, 1.0])


def xy_axis(w):
    """``e_x`` of SCATMECH's xyxy frame for directions ``w`` (..., 3)."""
    w = np.asarray(w, float)
    down = w[..., 2] < 0
    wz = np.abs(w[..., 2])
    rho = np.hypot(w[..., 0], w[..., 1])
    safe = rho > 1e-15
    cp = np.where(safe, w[..., 0] / np.where(safe, rho, 1.0), 1.0)
    sp = np.where(safe, w[..., 1] / np.where(safe, rho, 1.0), 0.0)
    ex = np.stack([sp * cp * (1.0 - wz), -(cp * cp + wz * sp * sp), rho * sp], axis=-1)
    ex[..., 2] = np.where(down, -ex[..., 2], ex[..., 2])
    return ex / np.linalg.norm(ex, axis=-1, keepdims=True)



def ps_axis(w):
    """``e_x = s`` of SCATMECH's psps frame for directions ``w`` (..., 3); ``+y`` at the normal."""
    w = np.asarray(w, float)
    s = np.cross(_Z, w)
    norm = np.linalg.norm(s, axis=-1, keepdims=True)
    bad = norm[..., 0] < 1e-10
    return np.where(bad[..., None], _Y, s / np.where(bad[..., None], 1.0, norm))


def frame_axis(w, frame: str):
    if frame in ("xy", "xyxy"):
        return xy_axis(w)
    if frame in ("ps", "psps"):
        return ps_axis(w)
    raise ValueError(f"unknown frame {frame!r} (xyxy, psps)")


def direction_from_angles(theta_deg, phi_deg):
    t, p = np.radians(theta_deg), np.radians(phi_deg)
    return np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], axis=-1)


def incident_direction(theta_deg):
    """Propagation direction of the incident beam, ``(sin t, 0, -cos t)``."""
    t = np.radians(theta_deg)
    return np.array([np.sin(t), 0.0, -np.cos(t)])
