"""Mueller calculus for smooth-facet reflection and refraction, with reference-frame tracking.

The Stokes basis and the sign of ``s3`` (:data:`STOKES_S3_SIGN`), the facet's s/p frame, the
``(A, B, C, S)`` block form of a Fresnel Mueller matrix and the sense of a frame rotation:
docs/conventions.md, sections 3 and 4.  Each array function here broadcasts its ``*_scalar``
twin, which the tracer's compiled kernel calls directly.  States have shape ``(..., 4, m)``:
``m = 1`` for a Stokes vector, ``m = 4`` for an accumulated Mueller matrix.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .fresnel import fresnel_reflection_scalar
from .vectors import broadcast_rows
from ..kernel_cache import drop_stale
from . import fresnel as _fresnel

drop_stale(__file__, _fresnel.__file__)  # the kernels below inline fresnel_reflection_scalar

#: Handedness of ``s3``: ``s3 = STOKES_S3_SIGN * 2 Im(E_x E_y*)`` (docs/conventions.md, section 3).
STOKES_S3_SIGN = -1.0


@njit(cache=True, inline="always")
def mueller_reflect_scalar(cos_i, eta, s3_sign):
    """``(A, B, C, S)`` of reflection for one facet; ``s3_sign`` = :data:`STOKES_S3_SIGN`."""
    r_s, r_p, _, _, _ = fresnel_reflection_scalar(cos_i, eta)
    f_s = min(r_s.real * r_s.real + r_s.imag * r_s.imag, 1.0)
    f_p = min(r_p.real * r_p.real + r_p.imag * r_p.imag, 1.0)
    w = r_s * np.conj(r_p)
    return f_s + f_p, f_s - f_p, 2.0 * w.real, s3_sign * 2.0 * w.imag


@njit(cache=True, inline="always")
def mueller_refract_scalar(f_s, f_p):
    """``(A, B, C, S)`` of refraction from the reflectances of a dielectric interface."""
    t_s = min(max(1.0 - f_s, 0.0), 1.0)
    t_p = min(max(1.0 - f_p, 0.0), 1.0)
    return t_s + t_p, t_s - t_p, 2.0 * np.sqrt(t_s * t_p), 0.0


@njit(cache=True)
def _mueller_reflect_loop(cos_i, eta, s3_sign, out):
    for i in range(cos_i.shape[0]):
        out[0, i], out[1, i], out[2, i], out[3, i] = mueller_reflect_scalar(cos_i[i], eta[i], s3_sign)


@njit(cache=True)
def _mueller_refract_loop(f_s, f_p, out):
    for i in range(f_s.shape[0]):
        out[0, i], out[1, i], out[2, i], out[3, i] = mueller_refract_scalar(f_s[i], f_p[i])


def _flat_call(loop, dtypes, args, extra=()):
    """Broadcast scalar-per-element arguments, run an njit ``loop`` filling 4 outputs, reshape."""
    arrays = np.broadcast_arrays(*[np.asarray(a, dtype=t) for a, t in zip(args, dtypes)])
    out = np.empty((4, arrays[0].size))
    loop(*[np.ascontiguousarray(a).ravel() for a in arrays], *extra, out)
    return tuple(o.reshape(arrays[0].shape) for o in out)


def mueller_reflect(cos_i, eta):
    """Reflection Mueller coefficients ``(A, B, C, S)`` for a smooth interface.

    ``A = F_s + F_p``, ``B = F_s - F_p``, ``C = 2 Re(r_s r_p*)``,
    ``S = STOKES_S3_SIGN * 2 Im(r_s r_p*)``.  Exactly at Brewster's angle ``r_p = 0`` and
    ``C = S = 0``; under total internal reflection ``A = 2``, ``B = 0``.
    """
    return _flat_call(_mueller_reflect_loop, (np.float64, np.complex128), (cos_i, eta), (STOKES_S3_SIGN,))


def mueller_refract(f_s, f_p):
    """Refraction Mueller coefficients from the reflectances of a *dielectric* interface.

    Photons carry flux, so the transmittances are ``T = 1 - F`` (no ``eta^2`` radiance
    factor): ``A = T_s + T_p``, ``B = T_s - T_p``, ``C = 2 sqrt(T_s T_p)``, ``S = 0``
    (``t_s, t_p`` are real and positive in this basis, so there is no retardance).
    """
    return _flat_call(_mueller_refract_loop, (np.float64, np.float64), (f_s, f_p))


def fresnel_mueller_matrix(coeffs):
    """Dense ``(..., 4, 4)`` matrix from ``(A, B, C, S)`` (for tests and small problems)."""
    a, b, c, s = np.broadcast_arrays(*coeffs)
    m = np.zeros(a.shape + (4, 4))
    m[..., 0, 0] = m[..., 1, 1] = a
    m[..., 0, 1] = m[..., 1, 0] = b
    m[..., 2, 2] = m[..., 3, 3] = c
    m[..., 2, 3] = -s
    m[..., 3, 2] = s
    return 0.5 * m


@njit(cache=True, inline="always")
def rotate_stokes_scalar(x, c2, s2, out):
    """``out = R(c2, s2) @ x`` for ``x``: (4, m) (see :func:`rotate_stokes`); ``out`` may be ``x``."""
    for j in range(x.shape[1]):
        x1 = c2 * x[1, j] + s2 * x[2, j]
        x2 = c2 * x[2, j] - s2 * x[1, j]
        out[0, j], out[1, j], out[2, j], out[3, j] = x[0, j], x1, x2, x[3, j]


@njit(cache=True, inline="always")
def apply_event_scalar(x, c2, s2, a, b, c, s, out):
    """``out = 1/2 [[a,b,0,0],[b,a,0,0],[0,0,c,-s],[0,0,s,c]] @ R(c2, s2) @ x`` for ``x``: (4, m).

    ``R`` is the frame rotation of :func:`rotate_stokes`; ``out`` may be ``x``.
    """
    rotate_stokes_scalar(x, c2, s2, out)
    for j in range(x.shape[1]):
        x0, x1, x2, x3 = out[0, j], out[1, j], out[2, j], out[3, j]
        out[0, j] = 0.5 * (a * x0 + b * x1)
        out[1, j] = 0.5 * (b * x0 + a * x1)
        out[2, j] = 0.5 * (c * x2 - s * x3)
        out[3, j] = 0.5 * (s * x2 + c * x3)


@njit(cache=True)
def _apply_event_loop(x, c2, s2, a, b, c, s, out):
    for i in range(x.shape[0]):
        apply_event_scalar(x[i], c2[i], s2[i], a[i], b[i], c[i], s[i], out[i])


def apply_event(state, coeffs, scale=1.0, rotation=None):
    """Return ``scale * M @ R @ state`` for Fresnel coefficients ``(A, B, C, S)``.

    ``state``: ``(..., 4, m)``; each coefficient, ``scale`` and the optional
    ``rotation = (cos 2phi, sin 2phi)`` (applied first, see :func:`rotate_stokes`)
    broadcast against ``state``'s leading axes ``(...)``.  ``scale`` folds in the importance
    weight ``1/p`` of a sampled event.
    """
    c2, s2 = (1.0, 0.0) if rotation is None else rotation
    scale = np.asarray(scale, dtype=np.float64)
    a, b, c, s = (np.asarray(x, dtype=np.float64) * scale for x in coeffs)
    state = np.asarray(state, dtype=np.float64)
    lead = np.broadcast_shapes(state.shape[:-2], *(np.shape(x) for x in (c2, s2, a, b, c, s)))
    x = np.ascontiguousarray(np.broadcast_to(state, lead + state.shape[-2:])).reshape((-1,) + state.shape[-2:])
    flat = [np.ascontiguousarray(np.broadcast_to(np.asarray(v, dtype=np.float64), lead)).ravel() for v in (c2, s2, a, b, c, s)]
    out = np.empty_like(x)
    _apply_event_loop(x, *flat, out)
    return out.reshape(lead + state.shape[-2:])


def rotation_mueller(cos_2phi, sin_2phi):
    """Dense rotation Mueller matrix R(phi) (Collett eq. 5.6), rows ``[1,0,0,0], [0,c,s,0], [0,-s,c,0], [0,0,0,1]``."""
    c, s = np.broadcast_arrays(np.asarray(cos_2phi, float), np.asarray(sin_2phi, float))
    m = np.zeros(c.shape + (4, 4))
    m[..., 0, 0] = m[..., 3, 3] = 1.0
    m[..., 1, 1] = m[..., 2, 2] = c
    m[..., 1, 2] = s
    m[..., 2, 1] = -s
    return m


@njit(cache=True, inline="always")
def frame_rotation_scalar(u, v, k):
    """``(cos 2phi, sin 2phi)`` taking unit axis ``u`` to ``v`` about ``k`` (3-vectors)."""
    c = u[0] * v[0] + u[1] * v[1] + u[2] * v[2]
    s = (u[1] * v[2] - u[2] * v[1]) * k[0] + (u[2] * v[0] - u[0] * v[2]) * k[1] + (u[0] * v[1] - u[1] * v[0]) * k[2]
    norm = c * c + s * s  # 1 up to rounding; renormalise so the rotation stays orthogonal
    if norm <= 0.0:
        norm = 1.0
    return (c * c - s * s) / norm, 2.0 * c * s / norm


@njit(cache=True)
def _frame_rotation_loop(u, v, k, c2, s2):
    for i in range(u.shape[0]):
        c2[i], s2[i] = frame_rotation_scalar(u[i], v[i], k[i])


def frame_rotation(e_x_old, e_x_new, k):
    """``(cos 2phi, sin 2phi)`` of the rotation that takes axis ``e_x_old`` to ``e_x_new``.

    Both axes are unit and perpendicular to ``k``; ``phi`` is measured about ``k``
    (``cos phi = old.new``, ``sin phi = (old x new).k``).  No trigonometric calls.
    """
    (u, v, k), shape = broadcast_rows(e_x_old, e_x_new, k)
    c2, s2 = np.empty(len(u)), np.empty(len(u))
    _frame_rotation_loop(u, v, k, c2, s2)
    return c2.reshape(shape[:-1]), s2.reshape(shape[:-1])


def rotate_stokes(state, cos_2phi, sin_2phi):
    """Re-express Stokes vectors / Mueller rows in a frame rotated by ``phi`` about ``k``.

    ``s1' = cos2phi s1 + sin2phi s2``, ``s2' = -sin2phi s1 + cos2phi s2``; ``s0, s3`` unchanged
    (Collett eq. 5.6).  ``state``: ``(..., 4, m)``; the angle arrays have shape ``(...)``
    without the last two axes of ``state`` (extra leading axes such as wavelength broadcast).
    """
    state = np.asarray(state, dtype=np.float64)
    lead = np.broadcast_shapes(state.shape[:-2], np.shape(cos_2phi), np.shape(sin_2phi))
    x = np.ascontiguousarray(np.broadcast_to(state, lead + state.shape[-2:])).reshape((-1,) + state.shape[-2:])
    c2, s2 = (np.ascontiguousarray(np.broadcast_to(np.asarray(v, dtype=np.float64), lead)).ravel() for v in (cos_2phi, sin_2phi))
    out = np.empty_like(x)
    _rotate_stokes_loop(x, c2, s2, out)
    return out.reshape(lead + state.shape[-2:])


@njit(cache=True)
def _rotate_stokes_loop(x, c2, s2, out):
    for i in range(x.shape[0]):
        rotate_stokes_scalar(x[i], c2[i], s2[i], out[i])


@njit(cache=True, inline="always")
def plane_of_incidence_axis_scalar(d, n, fallback, out):
    """``out = normalise(d x n)``; ``fallback`` (already perpendicular to ``d``) where ``d || n``."""
    s0 = d[1] * n[2] - d[2] * n[1]
    s1 = d[2] * n[0] - d[0] * n[2]
    s2 = d[0] * n[1] - d[1] * n[0]
    norm = np.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
    if norm < 1e-9:
        out[0], out[1], out[2] = fallback[0], fallback[1], fallback[2]
    else:
        out[0], out[1], out[2] = s0 / norm, s1 / norm, s2 / norm


@njit(cache=True)
def _plane_of_incidence_axis_loop(d, n, fallback, out):
    for i in range(d.shape[0]):
        plane_of_incidence_axis_scalar(d[i], n[i], fallback[i], out[i])


def plane_of_incidence_axis(d, n, fallback):
    """The s axis ``normalise(d x n)``; where ``d`` is parallel to ``n`` use ``fallback``.

    ``fallback`` must already be perpendicular to ``d`` (the photon's current ``e_x``), so
    normal incidence needs no frame rotation.
    """
    (d, n, fallback), shape = broadcast_rows(d, n, fallback)
    out = np.empty_like(d)
    _plane_of_incidence_axis_loop(d, n, fallback, out)
    return out.reshape(shape)


def stokes_is_physical(stokes, rtol=1e-9):
    """True where ``s0 >= sqrt(s1^2 + s2^2 + s3^2)`` within rounding; ``stokes``: ``(..., 4)``."""
    s0 = stokes[..., 0]
    pol = np.sqrt(np.sum(stokes[..., 1:] ** 2, axis=-1))
    return s0 + rtol * np.maximum(np.abs(s0), 1e-300) >= pol
