"""Fresnel equations and specular directions at a smooth facet.

Conventions (the angle ``cos_i``, the relative index ``eta = n2 / n1 = n + ik`` under
``exp(-i w t)``, Born & Wolf's ``(s, p, k)`` basis, the branch of ``cos_t``):
docs/conventions.md, sections 2 and 4.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .vectors import broadcast_rows


@njit(cache=True, inline="always")
def fresnel_reflection_scalar(cos_i, eta):
    """The reflection half of :func:`fresnel_amplitudes_scalar`: ``(r_s, r_p, den_s, den_p, cos_t)``
    with the denominators ``den_s = cos_i + eta cos_t``, ``den_p = eta cos_i + cos_t`` of all four
    amplitudes (both 0 where the interface is invisible: index matched, or ``eta = 1`` at grazing
    incidence).  Reflection alone (the tracer's events) needs no transmission amplitudes.
    """
    cos_i = min(max(cos_i, 0.0), 1.0)
    if eta == 1.0:  # index matched: exactly no reflection
        return 0j, 0j, 0j, 0j, cos_i + 0j
    sin2_i = 1.0 - cos_i * cos_i
    cos_t = np.sqrt(1.0 - sin2_i / (eta * eta))
    eta_cos_t = eta * cos_t
    eta_cos_i = eta * cos_i
    den_s = cos_i + eta_cos_t
    den_p = eta_cos_i + cos_t
    if den_s == 0.0 or den_p == 0.0:  # eta = 1 at grazing incidence: an invisible interface
        return 0j, 0j, 0j, 0j, cos_t
    return (cos_i - eta_cos_t) / den_s, (eta_cos_i - cos_t) / den_p, den_s, den_p, cos_t


@njit(cache=True, inline="always")
def fresnel_amplitudes_scalar(cos_i, eta):
    """Born & Wolf amplitudes ``(r_s, r_p, t_s, t_p, cos_t)`` for one ``cos_i`` and complex ``eta``.

    The one implementation of the Fresnel equations in the package (with
    :func:`fresnel_reflection_scalar`, its reflection half, which the tracer's kernel calls
    directly; :func:`fresnel_amplitudes` broadcasts it over arrays).
    """
    r_s, r_p, den_s, den_p, cos_t = fresnel_reflection_scalar(cos_i, eta)
    if den_s == 0.0:  # an invisible interface
        return r_s, r_p, 1.0 + 0j, 1.0 + 0j, cos_t
    cos_i = min(max(cos_i, 0.0), 1.0)
    return r_s, r_p, 2.0 * cos_i / den_s, 2.0 * cos_i / den_p, cos_t


@njit(cache=True)
def _fresnel_amplitudes_loop(cos_i, eta, out):
    for i in range(cos_i.shape[0]):
        out[0, i], out[1, i], out[2, i], out[3, i], out[4, i] = fresnel_amplitudes_scalar(cos_i[i], eta[i])


def fresnel_amplitudes(cos_i, eta):
    """Complex Fresnel amplitude coefficients (Born & Wolf, Principles of Optics, eq. 1.5.20-21).

    Returns ``(r_s, r_p, t_s, t_p, cos_t)`` broadcast over ``cos_i`` and ``eta``.  Degenerate
    cases are finite: grazing incidence (``cos_i = 0``) gives ``r_s = r_p = -1, t = 0``;
    an index-matched interface (``eta = 1``) gives ``r = 0, t = 1`` exactly.
    """
    c, e = np.broadcast_arrays(np.asarray(cos_i, dtype=np.float64), np.asarray(eta, dtype=np.complex128))
    out = np.empty((5, c.size), np.complex128)
    _fresnel_amplitudes_loop(np.ascontiguousarray(c).ravel(), np.ascontiguousarray(e).ravel(), out)
    return tuple(o.reshape(c.shape) for o in out)


def fresnel_reflectance(cos_i, eta):
    """Power reflectances ``(F_s, F_p)`` = ``|r_s|^2, |r_p|^2``; values lie in [0, 1]."""
    r_s, r_p, *_ = fresnel_amplitudes(cos_i, eta)
    return np.minimum(np.abs(r_s) ** 2, 1.0), np.minimum(np.abs(r_p) ** 2, 1.0)


def fresnel_reflectance_ab(theta_rad, n0, n1, k):
    """Closed-form ``(F_s, F_p)`` via the ``a, b`` parametrisation of the paper (eqs. 1-2, 5-6).

    ``q = n1^2 - k^2 - n0^2 sin^2(theta)``, ``2a^2 = sqrt(q^2 + 4 n1^2 k^2) + q``,
    ``2b^2 = sqrt(q^2 + 4 n1^2 k^2) - q``;
    ``F_s = ((n0 cos - a)^2 + b^2) / ((n0 cos + a)^2 + b^2)`` and
    ``F_p = F_s ((a - n0 sin tan)^2 + b^2) / ((a + n0 sin tan)^2 + b^2)``.
    An independent formulation used to check :func:`fresnel_amplitudes`; singular at
    exactly grazing incidence (``tan`` diverges), so keep ``theta < pi/2``.
    """
    theta = np.asarray(theta_rad, dtype=np.float64)
    s, c = np.sin(theta), np.cos(theta)
    q = n1 * n1 - k * k - (n0 * s) ** 2
    root = np.sqrt(q * q + 4.0 * n1 * n1 * k * k)
    # a^2 and b^2 are (root + q)/2 and (root - q)/2; with a tiny k one of the two sums cancels
    # catastrophically, so take the larger one from its sum and the other from a b = n1 k.
    big = np.sqrt(0.5 * (root + np.abs(q)))
    small = np.divide(n1 * np.abs(k), big, out=np.zeros_like(big), where=big > 0.0)
    a = np.where(q >= 0.0, big, small)
    b = np.where(q >= 0.0, small, big)
    f_s = ((n0 * c - a) ** 2 + b * b) / ((n0 * c + a) ** 2 + b * b)
    st = n0 * s * np.tan(theta)
    f_p = f_s * ((a - st) ** 2 + b * b) / ((a + st) ** 2 + b * b)
    return f_s, f_p


@njit(cache=True, inline="always")
def reflect_scalar(d, n, out):
    """``out = d - 2 (d.n) n`` for 3-vectors (either orientation of the unit normal ``n``)."""
    dn = d[0] * n[0] + d[1] * n[1] + d[2] * n[2]
    for j in range(3):
        out[j] = d[j] - 2.0 * dn * n[j]


@njit(cache=True, inline="always")
def refract_scalar(d, n, eta, out):
    """pbrt's ``Refract``: ``out`` = refracted unit direction; returns False under total
    internal reflection (then ``out`` = the mirror direction).  ``n`` faces the incident side."""
    if eta == 1.0:  # index matched: the ray goes straight on (no TIR even at grazing incidence)
        for j in range(3):
            out[j] = d[j]
        return True
    cos_i = -(d[0] * n[0] + d[1] * n[1] + d[2] * n[2])
    sin2_t = (1.0 - cos_i * cos_i) / (eta * eta)
    if sin2_t >= 1.0:
        reflect_scalar(d, n, out)
        return False
    cos_t = np.sqrt(1.0 - sin2_t)
    norm = 0.0
    for j in range(3):
        out[j] = d[j] / eta + (cos_i / eta - cos_t) * n[j]
        norm += out[j] * out[j]
    norm = np.sqrt(norm)
    for j in range(3):
        out[j] /= norm
    return True


@njit(cache=True)
def _reflect_loop(d, n, out):
    for i in range(d.shape[0]):
        reflect_scalar(d[i], n[i], out[i])


@njit(cache=True)
def _refract_loop(d, n, eta, out, ok):
    for i in range(d.shape[0]):
        ok[i] = refract_scalar(d[i], n[i], eta[i], out[i])


def reflect(d, n):
    """Mirror direction of ``d`` about the unit normal ``n`` (either orientation): d - 2(d.n)n."""
    (d, n), shape = broadcast_rows(d, n)
    out = np.empty_like(d)
    _reflect_loop(d, n, out)
    return out.reshape(shape)


def refract(d, n, eta):
    """Refracted direction (pbrt's ``Refract``) for unit ``d`` and real relative index ``eta``.

    ``n`` must face the incident side (``d.n <= 0``).  Returns ``(t, ok)``; ``ok`` is False
    under total internal reflection, where ``t`` is set to the mirror direction.
    """
    (d, n), shape = broadcast_rows(d, n)
    eta = np.ascontiguousarray(np.broadcast_to(np.asarray(eta, dtype=np.float64), shape[:-1])).ravel()
    out, ok = np.empty_like(d), np.empty(len(d), np.bool_)
    _refract_loop(d, n, eta, out, ok)
    return out.reshape(shape), ok.reshape(shape[:-1])


def brewster_angle_rad(eta):
    """Brewster's angle for a real relative index ``eta``: atan(eta)."""
    return np.arctan(eta)


def critical_angle_rad(eta):
    """Onset of total internal reflection for ``eta < 1``: asin(eta)."""
    return np.arcsin(eta)
