"""Adapter to NIST SCATMECH (through pySCATMECH) in the project's world conventions.

Everything numerical here is computed by SCATMECH itself (pySCATMECH 0.1.10, which bundles
SCATMECH 7.23); this module only converts units, angles and frames.  simcore's own conventions
are in docs/conventions.md; how SCATMECH's (time and index, Stokes signs, angles, the psps /
xyxy / plane bases, the BRDF normalisation) map onto them, with sources and the numerical
checks, is in docs/scatmech_conventions.md.  In short: the angle mapping is the identity (in
radians for pySCATMECH, the wavelength in micrometres), the Gaussian slope parameter is
``sdf.s = alpha`` and the Smith shadow parameter is ``shadow.w = alpha / sqrt 2``.
"""

from __future__ import annotations

import importlib.metadata
import math

import numpy as np

__all__ = [
    "scatmech_available",
    "scatmech_versions",
    "scatmech_basis",
    "scatmech_frame",
    "scatmech_roughness_parameters",
    "facet_mueller_brdf",
    "facet_jones_brdf",
    "fresnel_coefficients",
    "fresnel_mueller_reflection",
    "SHADOW_FUNCTIONS",
]

#: Documentation pages the conventions above were taken from.
SOURCES = {
    "conventions": "https://pages.nist.gov/SCATMECH/docs/convent.htm",
    "brdf_model": "https://pages.nist.gov/SCATMECH/docs/BRDF_Model.htm",
    "facet": "https://pages.nist.gov/SCATMECH/docs/facet.htm",
    "shadowed_facet": "https://pages.nist.gov/SCATMECH/docs/torrspar.htm",
    "slope_distribution": "https://pages.nist.gov/SCATMECH/docs/sdf.htm",
    "source_code": "https://github.com/usnistgov/SCATMECH (code/facet.cpp, torrspar.cpp, brdf.cpp, mueller.cpp)",
}

#: Shadow functions accepted by :func:`facet_mueller_brdf` (``shadow=``).
SHADOW_FUNCTIONS = {
    "smith": "Smith_Shadow_Function",
    "torrance_sparrow": "Torrance_Sparrow_Shadow_Function",
    "none": "Unit_Shadow_Function",
}

_FRAMES = ("psps", "xyxy", "plane")
_EPS_AXIS = 1e-10  # SCATMECH's own threshold for "k along z" in GetBasisVectorsSP/XY


def scatmech_available() -> bool:
    """True if pySCATMECH (and its compiled SCATPY module) can be imported."""
    try:
        import pySCATMECH.brdf  # noqa: F401
        import pySCATMECH.fresnel  # noqa: F401
    except ImportError:  # not installed, or a broken binary (its loader raises ImportError)
        return False
    return True


def scatmech_versions() -> dict:
    """Versions to record with any comparison (pySCATMECH package; bundled SCATMECH 7.23 in 0.1.10)."""
    try:
        version = importlib.metadata.version("pyscatmech")
    except importlib.metadata.PackageNotFoundError:
        version = None
    return {"pyscatmech": version, "available": scatmech_available()}


def _require():
    if not scatmech_available():
        raise ImportError(
            "pySCATMECH is not installed (pip install pyscatmech; it compiles SCATMECH from source)"
        )


# --------------------------------------------------------------------------- geometry helpers
def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _direction(theta_deg, phi_deg):
    t = np.radians(np.asarray(theta_deg, float))
    p = np.radians(np.asarray(phi_deg, float))
    t, p = np.broadcast_arrays(t, p)
    return np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], axis=-1)


def _basis_sp(k):
    """SCATMECH ``GetBasisVectorsSP``: ``s = unit(z x k)``, ``p = unit(k x s)``; ``s = y`` on axis."""
    k = np.asarray(k, float)
    on_axis = (np.abs(k[..., 0]) <= _EPS_AXIS) & (np.abs(k[..., 1]) <= _EPS_AXIS)
    zxk = np.stack([-k[..., 1], k[..., 0], np.zeros_like(k[..., 0])], axis=-1)
    norm = np.linalg.norm(zxk, axis=-1, keepdims=True)
    s = np.where(on_axis[..., None], np.array([0.0, 1.0, 0.0]), zxk / np.where(norm > 0, norm, 1.0))
    p = _unit(np.cross(k, s))
    return s, p


def _basis_xy(k):
    """SCATMECH ``GetBasisVectorsXY``: returns its ``(x, y)``; ``{y, x, k}`` is right-handed."""
    k = np.asarray(k, float)
    s, p = _basis_sp(k)
    on_axis = (np.abs(k[..., 0]) <= _EPS_AXIS) & (np.abs(k[..., 1]) <= _EPS_AXIS)
    rho = np.hypot(k[..., 0], k[..., 1])
    rho = np.where(rho > 0, rho, 1.0)
    kx = (k[..., 0] / rho)[..., None]
    ky = (k[..., 1] / rho)[..., None]
    up = (k[..., 2] > 0)[..., None]
    x = np.where(up, -p * kx - s * ky, p * kx - s * ky)
    x = np.where(on_axis[..., None], np.array([1.0, 0.0, 0.0]), x)
    y = _unit(np.cross(x, k))
    return x, y


def scatmech_frame(theta_deg, phi_deg, frame: str = "xyxy", role: str = "scattered"):
    """SCATMECH's Stokes frame ``(e_x, e_y, k)`` in our world coordinates, each (..., 3).

    ``role="scattered"``: ``(theta_deg, phi_deg)`` are the exit direction's polar angle and azimuth,
    ``k = w_o``.  ``role="incident"``: they are the polar angle and azimuth of the direction *towards
    the source* (our incident beam: ``phi_deg = 180``), ``k`` = minus that direction (for
    ``phi_deg = 180`` this is ``d_i = (sin ti, 0, -cos ti)``).  SCATMECH itself only ever places the
    source at azimuth 180 deg (it rotates the sample instead); other azimuths apply SCATMECH's
    basis construction to the rotated ``k``.  ``e_x`` is SCATMECH's first Jones component (the one
    with ``S1 = +1``), ``e_y = k x e_x``.  ``frame`` is ``"psps"`` or ``"xyxy"``.
    """
    if frame not in ("psps", "xyxy"):
        raise ValueError(f"frame must be 'psps' or 'xyxy', got {frame!r}")
    if role not in ("incident", "scattered"):
        raise ValueError(f"role must be 'incident' or 'scattered', got {role!r}")
    w = _direction(theta_deg, phi_deg)
    k = -w if role == "incident" else w
    if frame == "psps":
        e1, e2 = _basis_sp(k)
    else:
        x, y = _basis_xy(k)
        e1, e2 = y, x
    return e1, e2, k


def scatmech_basis(theta_deg, phi_deg, frame: str = "xyxy", role: str = "scattered"):
    """The ``e_x`` unit vectors (..., 3), in our world frame, of SCATMECH's ``frame`` for a direction.

    See :func:`scatmech_frame` for the meaning of the angles per ``role``.  Closed forms:
    ``psps``: ``e_x = unit(z x k)`` (``+y`` for our incident beam, ``(-sin po, cos po, 0)`` for an
    exit direction); ``xyxy``: incident ``+y``, exit
    ``(sin po cos po (1 - cos to), -(cos^2 po + cos to sin^2 po), sin to sin po)``.
    """
    return scatmech_frame(theta_deg, phi_deg, frame, role)[0]


# --------------------------------------------------------------------------- model construction
def _nk_string(n_complex) -> str:
    n = complex(n_complex)
    return "(%.17g,%.17g)" % (n.real, n.imag)


def _check_material(n_complex):
    n = complex(n_complex)
    if not (math.isfinite(n.real) and math.isfinite(n.imag)) or n.real <= 0 or n.imag < 0:
        raise ValueError(
            f"n_complex must be n + ik with n > 0 and k >= 0 (SCATMECH's exp(-iwt) convention), got {n}"
        )
    return n


def scatmech_roughness_parameters(alpha: float) -> dict:
    """SCATMECH parameters equivalent to Beckmann roughness ``alpha``.

    ``Gaussian_Slope_Distribution_Function.s = alpha`` (2-D RMS slope) and
    ``Smith_Shadow_Function.w = alpha / sqrt(2)`` (per-axis RMS slope).
    """
    alpha = float(alpha)
    if not (alpha > 0 and math.isfinite(alpha)):
        raise ValueError(f"alpha must be a positive finite Beckmann roughness, got {alpha}")
    return {"sdf.s": alpha, "shadow.w": alpha / math.sqrt(2.0)}


def _facet_model(n_complex, alpha, wavelength_nm, shadowed, shadow):
    _require()
    from pySCATMECH.brdf import BRDF_Model

    _check_material(n_complex)
    pars = scatmech_roughness_parameters(alpha)
    wavelength_nm = float(wavelength_nm)
    if not (wavelength_nm > 0 and math.isfinite(wavelength_nm)):
        raise ValueError(f"wavelength_nm must be positive, got {wavelength_nm}")
    name = "Shadowed_Facet_BRDF_Model" if shadowed else "Facet_BRDF_Model"
    model = BRDF_Model(name)
    # Parameters are passed as strings so that no precision is lost in formatting.
    model.setParameter("lambda", repr(wavelength_nm / 1000.0))  # SCATMECH works in micrometres
    model.setParameter("substrate", _nk_string(n_complex))
    model.setParameter("type", "0")  # incident from above (vacuum), evaluated in reflection
    model.setParameter("sdf", "Gaussian_Slope_Distribution_Function")
    model.setParameter("sdf.s", repr(pars["sdf.s"]))
    if shadowed:
        if shadow not in SHADOW_FUNCTIONS:
            raise ValueError(f"shadow must be one of {sorted(SHADOW_FUNCTIONS)}, got {shadow!r}")
        model.setParameter("shadow", SHADOW_FUNCTIONS[shadow])
        if shadow == "smith":
            model.setParameter("shadow.w", repr(pars["shadow.w"]))
    return model


def _broadcast_angles(theta_deg, theta_o_deg, phi_o_deg):
    ti, to, po = np.broadcast_arrays(
        np.asarray(theta_deg, float), np.asarray(theta_o_deg, float), np.asarray(phi_o_deg, float)
    )
    if not (np.all(np.isfinite(ti)) and np.all(np.isfinite(to)) and np.all(np.isfinite(po))):
        raise ValueError("angles must be finite")
    return ti, to, po


def facet_mueller_brdf(
    n_complex,
    alpha,
    theta_deg,
    theta_o_deg,
    phi_o_deg,
    wavelength_nm,
    shadowed: bool = True,
    frame: str = "xyxy",
    shadow: str = "smith",
):
    """SCATMECH's single-scattering Mueller-matrix BRDF (..., 4, 4), in sr^-1, at our angles.

    A substrate of complex index ``n_complex`` (``n + ik``, ``k >= 0``) under vacuum, with
    Gaussian (Beckmann) facet slopes of roughness ``alpha`` (``sdf.s = alpha``, see module
    docstring).  ``shadowed=False`` -> ``Facet_BRDF_Model`` (no shadowing/masking: exactly
    ``m00 = F D / (4 cos ti cos to)``); ``shadowed=True`` -> ``Shadowed_Facet_BRDF_Model`` with
    ``shadow`` = ``"smith"`` (``Smith_Shadow_Function``, ``w = alpha/sqrt2``, the match for Gaussian
    surfaces; default), ``"torrance_sparrow"`` (SCATMECH's own default, V-groove) or ``"none"``.
    Angles broadcast against each other; they are our world angles (incident from azimuth 180,
    specular at ``phi_o = 0``), which coincide with SCATMECH's ``thetai, thetas, phis``.
    ``frame`` is ``"xyxy"`` (default, matches the sensor table), ``"psps"`` or ``"plane"``:
    the same frame is used for the incident and the exit Stokes vector
    (``S_out = M @ S_in``).  Exit directions at or below the horizon give zeros.
    SCATMECH evaluates point by point (about 6 us per direction).
    """
    if frame not in _FRAMES:
        raise ValueError(f"frame must be one of {_FRAMES}, got {frame!r}")
    ti, to, po = _broadcast_angles(theta_deg, theta_o_deg, phi_o_deg)
    model = _facet_model(n_complex, alpha, wavelength_nm, shadowed, shadow)
    out = np.zeros(ti.shape + (4, 4))
    deg = math.pi / 180.0
    for idx in np.ndindex(ti.shape):
        out[idx] = np.asarray(
            model.MuellerBRDF(ti[idx] * deg, to[idx] * deg, po[idx] * deg, 0.0, frame), float
        )
    return out


def facet_jones_brdf(
    n_complex,
    alpha,
    theta_deg,
    theta_o_deg,
    phi_o_deg,
    wavelength_nm,
    shadowed: bool = True,
    frame: str = "xyxy",
    shadow: str = "smith",
):
    """SCATMECH's Jones-matrix BRDF (..., 2, 2) complex: ``E_out = J @ E_in`` in ``frame``'s bases.

    Same arguments as :func:`facet_mueller_brdf`; ``JonesMueller(J)`` equals the Mueller BRDF.
    Components are ordered ``(e_x, e_y)`` as returned by :func:`scatmech_frame`.
    """
    if frame not in _FRAMES:
        raise ValueError(f"frame must be one of {_FRAMES}, got {frame!r}")
    ti, to, po = _broadcast_angles(theta_deg, theta_o_deg, phi_o_deg)
    model = _facet_model(n_complex, alpha, wavelength_nm, shadowed, shadow)
    out = np.zeros(ti.shape + (2, 2), complex)
    deg = math.pi / 180.0
    for idx in np.ndindex(ti.shape):
        out[idx] = np.asarray(
            model.JonesBRDF(ti[idx] * deg, to[idx] * deg, po[idx] * deg, 0.0, frame), complex
        )
    return out


# --------------------------------------------------------------------------- flat interface
def _stack_type(n_incident) -> str:
    # "12": angle given as if in vacuum (exact for n0 = 1); "12i": angle inside the incident
    # medium (needed for n0 != 1, but adds ~1e-10 spurious imaginary parts for real indices).
    return "12" if float(n_incident) == 1.0 else "12i"


def fresnel_coefficients(n_complex, theta_deg, n_incident: float = 1.0, wavelength_nm: float = 550.0):
    """SCATMECH's amplitude reflection coefficients ``(r_s, r_p)`` (complex arrays) of a flat interface.

    ``theta_deg`` is the angle of incidence in the incident medium of real index ``n_incident``.
    Convention (psps bases, ``(s, p, k)`` right-handed for both beams, ``exp(-iwt)``):
    ``r_s = (n0 cos t - n1 cos t1)/(n0 cos t + n1 cos t1)``,
    ``r_p = (n1 cos t - n0 cos t1)/(n1 cos t + n0 cos t1)``, so ``r_p = -r_s`` at normal incidence
    (1.5: ``r_s = -0.2``, ``r_p = +0.2``).
    """
    _require()
    from pySCATMECH.fresnel import FilmStack, OpticalFunction

    _check_material(n_complex)
    n0 = float(n_incident)
    if not n0 > 0:
        raise ValueError(f"n_incident must be positive, got {n_incident}")
    theta = np.asarray(theta_deg, float)
    stack = FilmStack()  # no films: a bare interface
    no = OpticalFunction(_nk_string(n0))
    nt = OpticalFunction(_nk_string(n_complex))
    rs = np.zeros(theta.shape, complex)
    rp = np.zeros(theta.shape, complex)
    wl_um = float(wavelength_nm) / 1000.0
    kind = _stack_type(n0)
    for idx in np.ndindex(theta.shape):
        c = stack.reflectionCoefficient(math.radians(theta[idx]), wl_um, no, nt, kind)
        rs[idx] = c[0][0]
        rp[idx] = c[1][1]
    return rs, rp


def fresnel_mueller_reflection(
    n_complex, theta_deg, frame: str = "psps", n_incident: float = 1.0, wavelength_nm: float = 550.0
):
    """SCATMECH's Mueller matrix (..., 4, 4) for specular reflection off a flat interface.

    It is ``JonesMueller(diag(r_s, r_p))`` (pySCATMECH ``FilmStack.R``), i.e.
    ``1/2 [[A, B, 0, 0], [B, A, 0, 0], [0, 0, C, -S], [0, 0, S, C]]`` with
    ``A = |r_s|^2 + |r_p|^2``, ``B = |r_s|^2 - |r_p|^2``, ``C = 2 Re(r_s* r_p)`` and
    ``S = 2 Im(r_s* r_p)`` (so ``m23 = -Im(r_s* r_p) = Im(r_s r_p*)``).  The specular
    direction lies in the plane of incidence, where the ``psps``, ``xyxy`` and ``plane`` exit bases
    differ only by an overall sign, so the Mueller matrix is the same in all three frames.
    """
    if frame not in _FRAMES:
        raise ValueError(f"frame must be one of {_FRAMES}, got {frame!r}")
    _require()
    from pySCATMECH.fresnel import FilmStack, OpticalFunction

    _check_material(n_complex)
    theta = np.asarray(theta_deg, float)
    stack = FilmStack()
    no = OpticalFunction(_nk_string(float(n_incident)))
    nt = OpticalFunction(_nk_string(n_complex))
    out = np.zeros(theta.shape + (4, 4))
    wl_um = float(wavelength_nm) / 1000.0
    for idx in np.ndindex(theta.shape):
        out[idx] = np.asarray(stack.R(math.radians(theta[idx]), wl_um, no, nt, _stack_type(n_incident)), float)
    return out
