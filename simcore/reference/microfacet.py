"""Analytic single-scattering micro-facet model (Beckmann NDF, Smith masking-shadowing).

The reference the tracer's *single-scattering* channel is checked against: exactly one facet
interaction on a Smith micro-surface with a Beckmann distribution of normals.

References
----------
* [W07] B. Walter, S. R. Marschner, H. Li, K. E. Torrance, "Microfacet models for refraction
  through rough surfaces", EGSR 2007.  Beckmann D eq. 25, Smith G1 eqs. 7 and 27, reflection
  BRDF eq. 20, transmission BTDF eq. 21, half-vector Jacobians eqs. 14 and 17.
* [H14] E. Heitz, "Understanding the masking-shadowing function in microfacet-based BRDFs",
  JCGT 3(2), 2014.  Sec. 2-3: normalisation of D and the masking identity
  (``integral G1 <wo, h> D dw_h = cos t_o``); sec. 5: the Smith ``Lambda`` of the Beckmann
  distribution and, for anisotropy, the projected roughness; sec. 6: separable and
  height-correlated masking-shadowing ``G2``.  (Equation numbers are quoted for [W07] only.)
  The height-correlated *transmission* form used here follows the same construction (the
  light reaches a point at height-CDF value ``C`` with probability ``C^Lambda(wi)``, the
  transmitted ray escapes below with ``(1 - C)^Lambda(wo)``; integrating over ``C`` gives
  ``G2 = B(1 + Lambda(wi), 1 + Lambda(wo))``, the Beta function).

Conventions
-----------
* Directions, the roughness ``alpha`` (``(alpha_x, alpha_y)`` along the world axes), ``eta``
  (the medium below relative to the one above; :data:`simcore.materials.MIRROR_ETA` for the
  100 % mirror) and the frames: docs/conventions.md.  For transmission ``t_o`` is measured from
  the downward normal.
* Fresnel factors come from :mod:`simcore.optics.mueller` / :mod:`simcore.optics.fresnel` (never
  re-derived here), evaluated at the half-vector angle ``cos t_d = w_i . h``.
* BRDF/BTDF values are per steradian for unit incident flux, exactly what the sensor images
  hold (``f = sum of weights / (N * pixel area)``), so ``integral f |cos t_o| dw_o`` is the
  energy fraction ``R_single`` / ``T_single`` of the simulator's summary.

Only numpy and the standard library are used (``math.erfc`` / ``math.lgamma`` are applied
element-wise; their accuracy is the C library's, ~1 ulp).
"""

from __future__ import annotations

import math

import numpy as np

from ..frames import frame_axis
from ..optics.fresnel import fresnel_reflectance, refract
from ..optics.mueller import (
    fresnel_mueller_matrix,
    frame_rotation,
    mueller_reflect,
    plane_of_incidence_axis,
    rotation_mueller,
)

__all__ = [
    "beckmann_ndf",
    "beckmann_ndf_aniso",
    "beckmann_slope_pdf",
    "smith_lambda_beckmann",
    "smith_g1",
    "g2_height_correlated",
    "g2_separable",
    "g2_transmission",
    "incident_directions",
    "exit_directions",
    "mueller_brdf_directions",
    "single_scatter_mueller_brdf",
    "single_scatter_brdf",
    "btdf_directions",
    "single_scatter_btdf",
    "directional_albedo",
    "sensor_mueller_image",
]

_SQRT_PI = math.sqrt(math.pi)
_erfc = np.frompyfunc(math.erfc, 1, 1)
_lgamma = np.frompyfunc(math.lgamma, 1, 1)
#: Radius (in units of the scaled slope ``r``, ``P22 ~ exp(-r^2)``) beyond which the Beckmann
#: slope density is dropped by the quadrature: ``exp(-R_CAP^2) < 1e-17``.
R_CAP = 6.3


def _alphas(alpha_x, alpha_y):
    ax = np.asarray(alpha_x, dtype=float)
    ay = ax if alpha_y is None else np.asarray(alpha_y, dtype=float)
    return ax, ay


def _dot(a, b):
    return np.sum(a * b, axis=-1)


def _normalise(v):
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0.0, n, 1.0)


# ----------------------------------------------------------------------------- distribution
def beckmann_ndf(cos_h, alpha):
    """Isotropic Beckmann NDF ``D(h) = exp(-tan^2 t_h / a^2) / (pi a^2 cos^4 t_h)`` ([W07] eq. 25).

    ``cos_h`` = ``h . n``; 0 for ``cos_h <= 0``.  Normalised as ``integral D(h) cos t_h dw_h = 1``
    ([H14] sec. 2).
    """
    c = np.asarray(cos_h, dtype=float)
    a = np.asarray(alpha, dtype=float)
    pos = c > 0.0
    cs = np.where(pos, c, 1.0)
    c2 = cs * cs
    tan2 = (1.0 - c2) / c2
    d = np.exp(-tan2 / (a * a)) / (np.pi * a * a * c2 * c2)
    return np.where(pos, d, 0.0)


def beckmann_ndf_aniso(h, alpha_x, alpha_y=None):
    """Anisotropic Beckmann NDF for unit normals ``h`` (..., 3) ([W07] eq. 25 generalised to two axes; [H14] sec. 5):

    ``D(h) = exp(-(h_x^2/a_x^2 + h_y^2/a_y^2) / h_z^2) / (pi a_x a_y h_z^4)``, 0 for ``h_z <= 0``.
    """
    ax, ay = _alphas(alpha_x, alpha_y)
    h = np.asarray(h, dtype=float)
    hz = h[..., 2]
    pos = hz > 0.0
    hzs = np.where(pos, hz, 1.0)
    e = (h[..., 0] ** 2 / (ax * ax) + h[..., 1] ** 2 / (ay * ay)) / (hzs * hzs)
    d = np.exp(-e) / (np.pi * ax * ay * hzs**4)
    return np.where(pos, d, 0.0)


def beckmann_slope_pdf(x_slope, y_slope, alpha_x, alpha_y=None):
    """Slope density ``P22(x~, y~) = exp(-(x~^2/a_x^2 + y~^2/a_y^2)) / (pi a_x a_y)``.

    ``D(h) cos t_h dw_h = P22 dx~ dy~`` with ``h ~ (-x~, -y~, 1)`` ([H14] sec. 5).
    """
    ax, ay = _alphas(alpha_x, alpha_y)
    return np.exp(-(np.asarray(x_slope) ** 2 / (ax * ax) + np.asarray(y_slope) ** 2 / (ay * ay))) / (np.pi * ax * ay)


# ----------------------------------------------------------------------------- Smith masking
def smith_lambda_beckmann(w, alpha_x, alpha_y=None):
    """Smith ``Lambda`` of the Beckmann distribution for directions ``w`` (..., 3).

    ``Lambda(a) = (erf(a) - 1)/2 + exp(-a^2) / (2 a sqrt(pi))`` ([H14] sec. 5; [W07] eq. 27 is ``G1 = 1/(1 + Lambda)``),
    ``a = 1 / (alpha_o tan t)`` with the projected roughness
    ``alpha_o = sqrt(cos^2 p a_x^2 + sin^2 p a_y^2)`` ([H14] sec. 5, anisotropic distributions), i.e.
    ``a = |w_z| / sqrt(w_x^2 a_x^2 + w_y^2 a_y^2)``.  Evaluated as
    ``(exp(-a^2)/(a sqrt pi) - erfc(a)) / 2`` (no cancellation for small ``a``).  ``|w_z|`` is
    used, so a downward direction is masked by the surface seen from below (the symmetric
    lower micro-surface, needed for transmission).  ``Lambda = 0`` along the normal and
    ``+inf`` at the horizon.
    """
    ax, ay = _alphas(alpha_x, alpha_y)
    w = np.asarray(w, dtype=float)
    wz = np.abs(w[..., 2])
    proj = np.sqrt(w[..., 0] ** 2 * ax * ax + w[..., 1] ** 2 * ay * ay)
    normal = proj <= 0.0
    horizon = (wz <= 0.0) & ~normal
    a = np.where(horizon, 1.0, wz) / np.where(normal | horizon, 1.0, proj)
    lam = 0.5 * (np.exp(-a * a) / (a * _SQRT_PI) - np.asarray(_erfc(a), dtype=float))
    lam = np.maximum(lam, 0.0)
    lam = np.where(normal, 0.0, lam)
    return np.where(horizon, np.inf, lam)


def smith_g1(w, h, alpha_x, alpha_y=None):
    """Smith masking ``G1(w, h) = chi+(w.h / w.n) / (1 + Lambda(w))`` ([H14] sec. 5; [W07] eq. 7 and 27)."""
    w = np.asarray(w, dtype=float)
    ok = _dot(w, np.asarray(h, float)) * w[..., 2] > 0.0
    return np.where(ok, 1.0 / (1.0 + smith_lambda_beckmann(w, alpha_x, alpha_y)), 0.0)


def g2_height_correlated(wi, wo, alpha_x, alpha_y=None, h=None):
    """Height-correlated masking-shadowing for reflection ([H14] sec. 6):

    ``G2 = chi+(wi.h) chi+(wo.h) / (1 + Lambda(wi) + Lambda(wo))``; without ``h`` the
    ``chi+`` factors are omitted (``h`` = the half vector makes them 1 for reflection).
    """
    g = 1.0 / (1.0 + smith_lambda_beckmann(wi, alpha_x, alpha_y) + smith_lambda_beckmann(wo, alpha_x, alpha_y))
    if h is not None:
        g = np.where((_dot(wi, h) > 0.0) & (_dot(wo, h) > 0.0), g, 0.0)
    return g


def g2_separable(wi, wo, alpha_x, alpha_y=None, h=None):
    """Separable (uncorrelated) masking-shadowing ``G2 = G1(wi) G1(wo)`` ([H14] sec. 6)."""
    g = 1.0 / ((1.0 + smith_lambda_beckmann(wi, alpha_x, alpha_y)) * (1.0 + smith_lambda_beckmann(wo, alpha_x, alpha_y)))
    if h is not None:
        g = np.where((_dot(wi, h) > 0.0) & (_dot(wo, h) > 0.0), g, 0.0)
    return g


def g2_transmission(wi, wo, alpha_x, alpha_y=None, model="height_correlated"):
    """Masking-shadowing for transmission (``wi`` above, ``wo`` below the surface).

    Height-correlated (construction of [H14] sec. 6): the light is unshadowed at a height with
    probability ``C^Lambda(wi)`` and the transmitted ray escapes below with ``(1 - C)^Lambda(wo)``
    (``C`` = height CDF); integrating over heights gives the Beta function
    ``G2 = B(1 + Lambda(wi), 1 + Lambda(wo))``.  Separable: ``G1(wi) G1(wo)``.
    """
    li = smith_lambda_beckmann(wi, alpha_x, alpha_y)
    lo = smith_lambda_beckmann(wo, alpha_x, alpha_y)
    if model == "separable":
        return 1.0 / ((1.0 + li) * (1.0 + lo))
    if model != "height_correlated":
        raise ValueError(f"unknown G2 model {model!r} (height_correlated, separable)")
    fin = np.isfinite(li) & np.isfinite(lo)
    a, b = np.where(fin, 1.0 + li, 1.0), np.where(fin, 1.0 + lo, 1.0)
    beta = np.exp(np.asarray(_lgamma(a) + _lgamma(b) - _lgamma(a + b), dtype=float))
    return np.where(fin, beta, 0.0)


def _g2(model):
    if model == "height_correlated":
        return g2_height_correlated
    if model == "separable":
        return g2_separable
    raise ValueError(f"unknown G2 model {model!r} (height_correlated, separable)")


# ----------------------------------------------------------------------------- directions
def incident_directions(theta_deg):
    """Propagation directions ``d_i = (sin t_i, 0, -cos t_i)`` (vectorised :func:`simcore.frames.incident_direction`)."""
    t = np.radians(np.asarray(theta_deg, dtype=float))
    return np.stack([np.sin(t), np.zeros_like(t), -np.cos(t)], axis=-1)


def exit_directions(theta_o_deg, phi_o_deg, down=False):
    """``(sin t cos p, sin t sin p, +-cos t)``; ``down=True`` for the lower hemisphere."""
    t, p = np.radians(np.asarray(theta_o_deg, float)), np.radians(np.asarray(phi_o_deg, float))
    t, p = np.broadcast_arrays(t, p)
    z = -np.cos(t) if down else np.cos(t)
    return np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), z], axis=-1)


# ----------------------------------------------------------------------------- reflection
def mueller_brdf_directions(d_in, w_out, eta, alpha_x, alpha_y=None, e_in=None, e_out=None, g2="height_correlated"):
    """Mueller-matrix BRDF (..., 4, 4) of single reflection for propagation directions.

    ``d_in`` (..., 3): incident propagation direction (``d_z < 0``); ``w_out`` (..., 3): exit
    direction (``w_z > 0``); ``e_in`` / ``e_out``: Stokes reference axes (``e_x``, perpendicular
    to ``d_in`` / ``w_out``) of the input and output Stokes vectors (default: the ``xy`` frame).

    ``f = R(e_out <- s) . M_F(cos t_d) . R(s <- e_in) . D(h) G2 / (4 cos t_i cos t_o)``
    ([W07] eq. 20 with the scalar Fresnel factor replaced by the Mueller matrix), with
    ``h = normalise(w_i + w_o)``, ``cos t_d = w_i . h``, the facet's s axis
    ``s = normalise(d_in x h)`` (the incoming *and* outgoing wave's ``e_x`` in the basis of
    :mod:`simcore.optics.mueller`; where ``d_in`` is parallel to ``h`` -- exact backscatter --
    the input axis is kept, as the tracer does), rotations from
    :func:`simcore.optics.mueller.frame_rotation` / :func:`rotation_mueller` and the Fresnel
    matrix from :func:`mueller_reflect` / :func:`fresnel_mueller_matrix`.  ``m00`` is the
    scalar model ``F_unpol D G2 / (4 cos cos)``.  Zero where either direction is not in its
    hemisphere.
    """
    d_in = np.asarray(d_in, dtype=float)
    w_out = np.asarray(w_out, dtype=float)
    d_in, w_out = np.broadcast_arrays(d_in, w_out)
    if e_in is None:
        e_in = frame_axis(d_in, "xy")
    if e_out is None:
        e_out = frame_axis(w_out, "xy")
    e_in = np.broadcast_to(e_in, d_in.shape)
    e_out = np.broadcast_to(e_out, w_out.shape)
    wi = -d_in
    ci, co = wi[..., 2], w_out[..., 2]
    valid = (ci > 0.0) & (co > 0.0)
    h = _normalise(wi + w_out)
    cos_d = np.clip(_dot(wi, h), 0.0, 1.0)
    d = beckmann_ndf_aniso(h, alpha_x, alpha_y)
    g = _g2(g2)(wi, w_out, alpha_x, alpha_y)
    scale = np.where(valid, d * g / (4.0 * np.where(valid, ci * co, 1.0)), 0.0)
    s_axis = plane_of_incidence_axis(d_in, h, e_in)
    r_in = rotation_mueller(*frame_rotation(e_in, s_axis, d_in))
    r_out = rotation_mueller(*frame_rotation(s_axis, e_out, w_out))
    m_f = fresnel_mueller_matrix(mueller_reflect(cos_d, np.asarray(eta)))
    m = r_out @ m_f @ r_in
    return m * np.asarray(scale)[..., None, None]


def single_scatter_mueller_brdf(theta_deg, theta_o_deg, phi_o_deg, eta, alpha_x, alpha_y=None, frame="xy", g2="height_correlated"):
    """Single-scattering Mueller-matrix BRDF (..., 4, 4) per steradian, for reflection.

    Angles in degrees, broadcast together (and with ``eta``, ``alpha_x``, ``alpha_y``);
    ``frame`` (``"xy"`` | ``"ps"``, :mod:`simcore.frames`) is used for both the incident beam
    (columns) and the exit direction (rows); ``g2`` = ``"height_correlated"`` (default) or
    ``"separable"``.  See :func:`mueller_brdf_directions` for the formula.
    """
    ti, to, po = np.broadcast_arrays(*(np.asarray(v, float) for v in (theta_deg, theta_o_deg, phi_o_deg)))
    d_in = incident_directions(ti)
    w_out = exit_directions(to, po)
    return mueller_brdf_directions(d_in, w_out, eta, alpha_x, alpha_y,
                                   e_in=frame_axis(d_in, frame), e_out=frame_axis(w_out, frame), g2=g2)


def single_scatter_brdf(theta_deg, theta_o_deg, phi_o_deg, eta, alpha_x, alpha_y=None, g2="height_correlated"):
    """Scalar single-scattering BRDF ``F_unpol(cos t_d) D(h) G2 / (4 cos t_i cos t_o)`` ([W07] eq. 20)."""
    ti, to, po = np.broadcast_arrays(*(np.asarray(v, float) for v in (theta_deg, theta_o_deg, phi_o_deg)))
    wi = -incident_directions(ti)
    wo = exit_directions(to, po)
    ci, co = wi[..., 2], wo[..., 2]
    valid = (ci > 0.0) & (co > 0.0)
    h = _normalise(wi + wo)
    f_s, f_p = fresnel_reflectance(np.clip(_dot(wi, h), 0.0, 1.0), np.asarray(eta))
    f = 0.5 * (f_s + f_p) * beckmann_ndf_aniso(h, alpha_x, alpha_y) * _g2(g2)(wi, wo, alpha_x, alpha_y)
    return np.where(valid, f / (4.0 * np.where(valid, ci * co, 1.0)), 0.0)


# ----------------------------------------------------------------------------- transmission
def btdf_directions(d_in, w_out, eta, alpha_x, alpha_y=None, g2="height_correlated"):
    """Scalar single-scattering BTDF for propagation directions ``d_in`` (down) and ``w_out`` (down).

    [W07] eq. 21 with ``eta_i = 1`` (the medium above), ``eta_o = eta`` (real):
    ``f_t = |wi.h| |wo.h| / (|wi.n| |wo.n|) * eta^2 (1 - F(wi.h)) D(h) G2 / (wi.h + eta wo.h)^2``,
    ``h = -normalise(wi + eta wo)`` oriented up ([W07] eq. 16).  ``1 - F`` with
    ``F = (F_s + F_p)/2`` is the *flux* transmittance (what the tracer's photons carry); the
    ``eta^2`` in the formula is the half-vector Jacobian of refraction ([W07] eq. 17), not a
    radiance factor, so ``integral f_t |cos t_o| dw_o`` is the transmitted energy fraction
    (``T_single``); no extra ``(eta_i/eta_o)^2`` radiance scaling is applied.  ``G2`` is the
    Beta-function height-correlated form (:func:`g2_transmission`) or separable.
    Zero for conductors (complex ``eta``), for ``wi.h <= 0`` or ``wo.h >= 0`` and under total
    internal reflection.
    """
    eta_c = np.asarray(eta)
    if np.iscomplexobj(eta_c) and np.any(np.imag(eta_c) != 0.0):
        return np.zeros(np.broadcast_shapes(np.shape(d_in)[:-1], np.shape(w_out)[:-1], eta_c.shape))
    eta_r = np.real(eta_c).astype(float)
    d_in = np.asarray(d_in, float)
    wo = np.asarray(w_out, float)
    wi = -d_in
    ci, co = wi[..., 2], wo[..., 2]
    ht = -(wi + eta_r[..., None] * wo)
    ht = _normalise(ht * np.where(ht[..., 2:3] < 0.0, -1.0, 1.0))
    ih, oh = _dot(wi, ht), _dot(wo, ht)
    valid = (ci > 0.0) & (co < 0.0) & (ih > 0.0) & (oh < 0.0)
    f_s, f_p = fresnel_reflectance(np.clip(ih, 0.0, 1.0), eta_r)
    # total internal reflection (eta < 1): no transmitted wave
    valid &= (1.0 - ih * ih) < eta_r * eta_r
    t = 1.0 - 0.5 * (f_s + f_p)
    g = g2_transmission(wi, wo, alpha_x, alpha_y, model=g2)
    denom = (ih + eta_r * oh) ** 2
    f = np.abs(ih * oh) / np.where(valid, np.abs(ci * co), 1.0) * eta_r**2 * t * beckmann_ndf_aniso(ht, alpha_x, alpha_y) * g
    return np.where(valid, f / np.where(valid & (denom > 0), denom, 1.0), 0.0)


def single_scatter_btdf(theta_deg, theta_o_deg, phi_o_deg, eta, alpha_x, alpha_y=None, g2="height_correlated"):
    """Scalar BTDF per steradian; ``theta_o_deg`` is measured from the *downward* normal.

    See :func:`btdf_directions` ([W07] eq. 21, flux transmittance ``1 - F``).
    """
    ti, to, po = np.broadcast_arrays(*(np.asarray(v, float) for v in (theta_deg, theta_o_deg, phi_o_deg)))
    return btdf_directions(incident_directions(ti), exit_directions(to, po, down=True), eta, alpha_x, alpha_y, g2=g2)


# ----------------------------------------------------------------------------- albedo
def _gauss_legendre(n, a, b):
    x, w = np.polynomial.legendre.leggauss(int(n))
    a, b = np.asarray(a, float), np.asarray(b, float)
    half = 0.5 * (b - a)
    return (0.5 * (a + b))[..., None] + half[..., None] * x, half[..., None] * w


def directional_albedo(theta_deg, eta, alpha_x, alpha_y=None, kind="reflect", g2="height_correlated",
                       n_r=96, n_psi=256, phi_i_deg=0.0):
    """Single-scattering energy fraction ``integral f |cos t_o| dw_o`` by deterministic quadrature.

    The integral is taken over the micro-facet normals (slope space), where the integrand is
    smooth even for tiny ``alpha``.  With the reflection Jacobian ``dw_h/dw_o = 1/(4 |wo.h|)``
    ([W07] eq. 14) and the refraction one ([W07] eq. 17):

    ``R = integral F(wi.h) G2(wi, wo(h)) (wi.h / wi.n) D(h) dw_h`` and
    ``T = integral (1 - F(wi.h)) G2_T(wi, wo(h)) (wi.h / wi.n) D(h) dw_h``,

    with ``wo(h)`` the mirror / refracted direction.  Using ``D(h) dw_h = P22 dx~ dy~ / cos t_h``
    and ``(wi.h) / cos t_h = wi . (-x~, -y~, 1)``, and scaled polar slopes
    ``x~ = a_x r cos psi``, ``y~ = a_y r sin psi`` (``P22 dx~ dy~ = exp(-r^2) r dr dpsi / pi``):

    ``R = 1/pi integral_0^2pi dpsi integral_0^r_max(psi) F G2 (wi.m~ / wi_z) exp(-r^2) r dr``.

    The domain is exact: for reflection ``wo_z > 0`` is the ellipse
    ``wi_z A r^2 + 2 B r - wi_z < 0`` (``A = a_x^2 cos^2 + a_y^2 sin^2``,
    ``B = wi_x a_x cos + wi_y a_y sin``), whose boundary is ``r_max = wi_z / (B + sqrt(B^2 + wi_z^2 A))``
    (and the integrand vanishes continuously there, ``G2 -> 0``); for transmission with
    ``eta >= 1`` every front-facing facet (``wi.m~ > 0``: ``r < wi_z / B`` where ``B > 0``)
    refracts downward.  ``r`` is cut at :data:`R_CAP`.  Gauss-Legendre with ``n_r`` nodes in
    ``r``, the periodic trapezoid rule with ``n_psi`` nodes in ``psi`` (spectrally accurate for
    the smooth periodic integrand).  Converges to < 1e-6 for ``alpha`` in [0.05, 1.5] and
    ``theta_i`` up to 1.5 rad with the defaults (see tests).

    ``theta_deg`` scalar; ``phi_i_deg`` rotates the incidence plane (anisotropic surfaces;
    the incident propagation direction is ``(sin t cos p, sin t sin p, -cos t)``).
    """
    ax, ay = (float(v) for v in _alphas(alpha_x, alpha_y))
    t, p = math.radians(float(theta_deg)), math.radians(float(phi_i_deg))
    wi = np.array([-math.sin(t) * math.cos(p), -math.sin(t) * math.sin(p), math.cos(t)])
    if wi[2] <= 0.0:
        return 0.0
    psi = (np.arange(int(n_psi)) + 0.5) * (2.0 * np.pi / int(n_psi))
    cp, sp = np.cos(psi), np.sin(psi)
    a_coef = (ax * cp) ** 2 + (ay * sp) ** 2
    b_coef = wi[0] * ax * cp + wi[1] * ay * sp
    if kind == "reflect":
        r_max = wi[2] / (b_coef + np.sqrt(b_coef * b_coef + wi[2] ** 2 * a_coef))
    elif kind == "transmit":
        eta_c = complex(np.asarray(eta).item())
        if eta_c.imag != 0.0:
            return 0.0
        if eta_c.real < 1.0:
            raise ValueError("transmission albedo implemented for eta >= 1 (light entering the denser medium)")
        r_max = np.where(b_coef > 0.0, wi[2] / np.where(b_coef > 0.0, b_coef, 1.0), np.inf)
    else:
        raise ValueError(f"unknown kind {kind!r} (reflect, transmit)")
    r_hi = np.minimum(r_max, R_CAP)
    r, w_r = _gauss_legendre(n_r, np.zeros_like(r_hi), r_hi)  # (n_psi, n_r)
    xs = ax * r * cp[:, None]
    ys = ay * r * sp[:, None]
    m = np.stack([-xs, -ys, np.ones_like(xs)], axis=-1)
    proj = np.maximum(m @ wi, 0.0)  # wi . m~
    h = m / np.linalg.norm(m, axis=-1, keepdims=True)
    cos_d = np.clip(h @ wi, 0.0, 1.0)
    if kind == "reflect":
        wo = 2.0 * cos_d[..., None] * h - wi
        f_s, f_p = fresnel_reflectance(cos_d, np.asarray(eta))
        fac = 0.5 * (f_s + f_p) * _g2(g2)(wi, wo, ax, ay)
        fac = np.where(wo[..., 2] > 0.0, fac, 0.0)
    else:
        eta_r = float(np.real(eta_c))
        wo, ok = refract(-wi * np.ones_like(h), h, np.full(h.shape[:-1], eta_r))
        f_s, f_p = fresnel_reflectance(cos_d, eta_r)
        fac = (1.0 - 0.5 * (f_s + f_p)) * g2_transmission(wi, wo, ax, ay, model=g2)
        fac = np.where(ok & (wo[..., 2] < 0.0), fac, 0.0)
    integrand = fac * proj / wi[2] * np.exp(-r * r) * r
    return float(np.sum(integrand * w_r) * (2.0 * np.pi / int(n_psi)) / np.pi)


# ----------------------------------------------------------------------------- sensor images
def sensor_mueller_image(theta_deg, eta, alpha_x, alpha_y=None, resolution=64, n_sub=4, frame="xy",
                         g2="height_correlated"):
    """Pixel-averaged Mueller BRDF on the upper sensor layout of :mod:`simcore.sensor`.

    Returns ``(R, R, 4, 4)``: the mean of the single-scattering Mueller BRDF over each pixel's
    area in the projected ``(x, y)`` disk (points outside the unit disk count as 0), which is
    what the tracer's pixel estimate ``sum of weights / (N (2/R)^2)`` converges to.  Rows:
    pixel row 0 at ``y = +1``; columns: column 0 at ``x = -1``; ``n_sub^2`` sub-samples per pixel.
    """
    r = int(resolution)
    step = 2.0 / r
    sub = (np.arange(int(n_sub)) + 0.5) / int(n_sub)
    xc = -1.0 + (np.arange(r)[:, None] + sub[None, :]) * step  # (R, n_sub) along x, column order
    yc = 1.0 - (np.arange(r)[:, None] + sub[None, :]) * step  # row order, from +1 down
    x = xc[None, :, None, :]  # (1, R, 1, n_sub)
    y = yc[:, None, :, None]  # (R, 1, n_sub, 1)
    x, y = np.broadcast_arrays(x, y)  # (R, R, n_sub, n_sub)
    rho2 = x * x + y * y
    inside = rho2 < 1.0
    z = np.sqrt(np.clip(1.0 - rho2, 0.0, 1.0))
    w = np.stack([x, y, z], axis=-1)
    w = np.where(inside[..., None], w, np.array([0.0, 0.0, 1.0]))
    d_in = incident_directions(theta_deg)
    m = mueller_brdf_directions(np.broadcast_to(d_in, w.shape), w, eta,
                                alpha_x, alpha_y, e_in=np.broadcast_to(frame_axis(d_in, frame), w.shape),
                                e_out=frame_axis(w, frame), g2=g2)
    m = np.where(inside[..., None, None], m, 0.0)
    return m.mean(axis=(2, 3))
