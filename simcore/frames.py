"""Fixed polarisation reference frames over the hemisphere (world frame: z = mean normal).

Directions use the world convention of the package: incident light propagates along
``d_i = (sin t_i, 0, -cos t_i)`` (it arrives from azimuth 180 deg, so the specular direction
has ``phi_o = 0``), and an exit direction is ``w_o = (sin t cos p, sin t sin p, cos t)``.

* ``xy`` frame = SCATMECH's "xyxy" (the sensor's storage frame; see
  ``docs/scatmech_conventions.md``): at the normal ``e_x = -y, e_y = +x``, carried to ``w``
  by the minimal rotation about ``z x w``:
  ``e_x = (s_p c_p (1 - c_t), -(c_p^2 + c_t s_p^2), s_t s_p)``.  For the incident beam
  (arriving from azimuth 180 deg) it is ``+-y`` like psps.  Downward directions use the
  mirror image (z -> -z) of the upward construction.  Continuous except at the nadir.
* ``ps`` frame = SCATMECH's "psps": ``e_x = s = normalise(z x w)``; at the normal ``+y``.

Stokes vectors do not change when ``e_x`` flips sign, so both frames are fixed up to that
irrelevant sign.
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
