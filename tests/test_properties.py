"""Property-based checks of the optics (conventions: docs/conventions.md).

Over random relative indices ``eta = n + ik`` with ``n`` in [0.1, 4] and ``k`` in [0, 10]
(exactly 0 and tiny values included) and angles that include exactly 0, Brewster's angle,
the critical angle, 89.99 deg and exactly grazing incidence:

* Fresnel reflectances lie in [0, 1] and agree with the paper's independent a, b form;
* reflection and refraction Mueller matrices are physically realisable (Cloude coherency
  matrix positive semi-definite, pure: non-depolarising) and passive (no input state gains
  flux; reflection + refraction conserve flux for every input state);
* frame rotations are orthogonal, proper, invertible and compose;
* nothing is NaN or Inf;
* everything is continuous across the critical angle (Hölder-1/2, the square-root onset of
  total internal reflection) and across Brewster's angle (Lipschitz).

Deterministic: every test uses ``derandomize=True``.
"""

import math

import numpy as np
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from simcore.optics.fresnel import (
    brewster_angle_rad,
    critical_angle_rad,
    fresnel_amplitudes,
    fresnel_reflectance,
    fresnel_reflectance_ab,
    reflect,
    refract,
)
from simcore.optics.mueller import (
    apply_event,
    frame_rotation,
    fresnel_mueller_matrix,
    mueller_reflect,
    mueller_refract,
    plane_of_incidence_axis,
    rotate_stokes,
    rotation_mueller,
)

SETTINGS = settings(max_examples=100, derandomize=True, database=None, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])

# ------------------------------------------------------------------------ strategies

N_RANGE = (0.1, 4.0)
K_RANGE = (0.0, 10.0)
GRAZING_NEAR = math.radians(89.99)

ior = st.floats(*N_RANGE, allow_nan=False)
ext = st.one_of(st.just(0.0), st.floats(1e-12, 1e-6), st.floats(*K_RANGE, allow_nan=False))


@st.composite
def eta_and_angle(draw, absorbing=True, grazing=False):
    """``(eta, theta)``: theta includes 0, Brewster, critical, 89.99 deg (and 90 deg if ``grazing``)."""
    n = draw(ior)
    k = draw(ext) if absorbing else 0.0
    special = ["zero", "brewster", "critical", "89.99", "random", "random"] + (["90"] if grazing else [])
    kind = draw(st.sampled_from(special))
    if kind == "zero":
        theta = 0.0
    elif kind == "brewster":
        theta = float(brewster_angle_rad(n))  # Brewster for k = 0, pseudo-Brewster region otherwise
    elif kind == "critical" and n < 1.0:
        theta = float(critical_angle_rad(n))
    elif kind == "89.99":
        theta = GRAZING_NEAR
    elif kind == "90":
        theta = math.pi / 2
    else:
        theta = draw(st.floats(0.0, GRAZING_NEAR))
    return complex(n, k), theta


def physical_stokes(rng, n):
    """Random physical Stokes vectors (s0 = 1, degree of polarisation in [0, 1]), shape (n, 4)."""
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    return np.column_stack([np.ones(n), v * rng.random(n)[:, None]])


# ------------------------------------------------------------------------ helpers

_PAULI = [np.eye(2), np.diag([1.0, -1.0]), np.array([[0.0, 1.0], [1.0, 0.0]]), np.array([[0.0, -1j], [1j, 0.0]])]
_BASIS = np.array([np.kron(a, b.conj()) for a in _PAULI for b in _PAULI]).reshape(4, 4, 4, 4)


def coherency_eigenvalues(m):
    """Eigenvalues of Cloude's coherency matrix ``H = 1/4 sum m_ij (sigma_i x sigma_j*)``.

    ``m`` is physically realisable (a sum of non-depolarising Jones systems) iff all are >= 0;
    a pure (non-depolarising) matrix has exactly one non-zero eigenvalue.
    """
    h = np.einsum("ij,ijab->ab", m, _BASIS) / 4.0
    return np.linalg.eigvalsh(h)


def max_gain(m):
    """Largest output ``s0`` over all physical inputs with ``s0 = 1``: m00 + |(m01, m02, m03)|."""
    return m[0, 0] + np.linalg.norm(m[0, 1:])


def assert_physical_mueller(m, pure=True, scale=1.0):
    ev = coherency_eigenvalues(m)
    tol = 1e-12 * max(scale, 1.0)
    assert ev.min() >= -tol, ev
    if pure:
        assert np.sort(ev)[-2] <= tol, ev  # rank one: a Jones matrix, no depolarisation
    assert max_gain(m) <= 1.0 + 1e-12


def test_coherency_helper_separates_physical_from_unphysical():
    assert_physical_mueller(np.eye(4))
    assert coherency_eigenvalues(np.diag([1.0, 0.0, 0.0, 0.0])).min() >= 0  # ideal depolariser
    assert coherency_eigenvalues(np.diag([1.0, 1.0, 1.0, -1.0])).min() < -0.1  # not realisable
    assert coherency_eigenvalues(np.diag([1.0, 1.1, 0.0, 0.0])).min() < 0  # degree of polarisation > 1
    assert max_gain(np.array([[1.0, 0.2, 0, 0], [0.2, 1.0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])) > 1.0


# ------------------------------------------------------------------------ Fresnel


@SETTINGS
@given(eta_and_angle(grazing=True))
def test_fresnel_finite_and_in_unit_interval(case):
    eta, theta = case
    cos_i = math.cos(theta) if theta < math.pi / 2 else 0.0
    r_s, r_p, t_s, t_p, cos_t = fresnel_amplitudes(cos_i, eta)
    for x in (r_s, r_p, t_s, t_p, cos_t):
        assert np.isfinite(x), (eta, theta, x)
    assert np.imag(cos_t) >= -1e-15  # principal branch: evanescent / absorbed, never growing
    f_s, f_p = fresnel_reflectance(cos_i, eta)
    for f in (f_s, f_p):
        assert np.isfinite(f) and 0.0 <= f <= 1.0, (eta, theta, f_s, f_p)
    # |r| <= 1 before the clamp of fresnel_reflectance, too (passive interface)
    assert abs(r_s) <= 1.0 + 1e-12 and abs(r_p) <= 1.0 + 1e-12, (eta, theta, abs(r_s), abs(r_p))


@SETTINGS
@given(eta_and_angle())
@example(case=(0.5 + 1e-9j, 1.0))  # total internal reflection with a trace of absorption
def test_fresnel_agrees_with_the_papers_ab_form(case):
    eta, theta = case
    f_s, f_p = fresnel_reflectance(math.cos(theta), eta)
    a_s, a_p = fresnel_reflectance_ab(theta, 1.0, eta.real, eta.imag)
    # both formulations are accurate to rounding; near grazing incidence F depends on cos(theta)
    # with a slope ~ 1/cos(theta), so the rounding of cos(theta) itself is amplified by that much
    tol = 1e-12 / math.cos(theta)
    if eta.real < 1.0 and abs(theta - critical_angle_rad(eta.real)) < 1e-6:
        # at the onset of TIR, 1 - F ~ sqrt(theta - theta_c): a rounding of sin^2 (1e-16)
        # moves F by ~1e-8 in either formulation (ill-conditioned, not inaccurate)
        tol = 1e-9 + 25.0 * math.sqrt(1e-15 * math.tan(theta)) / eta.real**2
    assert abs(f_s - a_s) <= tol and abs(f_p - a_p) <= tol, (eta, theta, f_s, a_s, f_p, a_p)


@SETTINGS
@given(ior)
def test_index_matching_and_normal_incidence(n):
    # normal incidence: F_s = F_p = ((n-1)/(n+1))^2, for any n (no plane of incidence needed)
    f_s, f_p = fresnel_reflectance(1.0, n)
    expected = ((n - 1.0) / (n + 1.0)) ** 2
    assert abs(f_s - expected) <= 1e-14 and abs(f_p - expected) <= 1e-14
    # eta = 1 at every angle, grazing included: no reflection at all
    cos_i = np.array([0.0, 1e-300, 1e-8, 0.5, 1.0])
    r_s, r_p, t_s, t_p, _ = fresnel_amplitudes(cos_i, 1.0)
    assert np.all(r_s == 0) and np.all(r_p == 0)
    np.testing.assert_allclose(t_s, 1.0, rtol=1e-15)
    np.testing.assert_allclose(t_p, 1.0, rtol=1e-15)


@SETTINGS
@given(st.floats(0.1, 0.999999), st.floats(0.0, 1.0))
def test_refract_tir_agrees_with_fresnel(n, u):
    """Where refract() reports total internal reflection the Fresnel reflectance is 1 (so the
    photon's weight and direction agree), and below the critical angle F < 1."""
    theta_c = float(critical_angle_rad(n))
    theta = u * GRAZING_NEAR
    d = np.array([[math.sin(theta), 0.0, -math.cos(theta)]])
    normal = np.array([[0.0, 0.0, 1.0]])
    t, ok = refract(d, normal, np.array([n]))
    assert np.all(np.isfinite(t)) and abs(np.linalg.norm(t) - 1.0) < 1e-12
    f_s, f_p = fresnel_reflectance(math.cos(theta), n)
    if not ok[0]:
        assert theta >= theta_c - 1e-12
        assert f_s >= 1.0 - 1e-6 and f_p >= 1.0 - 1e-6, (n, theta, f_s, f_p)
    else:
        assert theta <= theta_c + 1e-12
        assert t[0, 2] <= 0.0  # it really goes through


# ------------------------------------------------------------------------ Mueller matrices


@SETTINGS
@given(eta_and_angle(grazing=True), st.integers(0, 2**32 - 1))
def test_reflection_mueller_realisable_and_passive(case, seed):
    eta, theta = case
    cos_i = math.cos(theta) if theta < math.pi / 2 else 0.0
    coeffs = mueller_reflect(cos_i, eta)
    assert all(np.isfinite(c) for c in coeffs), (eta, theta, coeffs)
    a, b, c, s = (float(x) for x in coeffs)
    assert 0.0 <= a <= 2.0 + 1e-12 and abs(b) <= a + 1e-12
    # non-depolarising (a diagonal Jones matrix): A^2 = B^2 + C^2 + S^2
    assert abs(a * a - (b * b + c * c + s * s)) <= 1e-12, (eta, theta, coeffs)
    m = fresnel_mueller_matrix(coeffs)
    assert_physical_mueller(m)
    out = physical_stokes(np.random.default_rng(seed), 32) @ m.T
    assert np.all(out[:, 0] + 1e-12 >= np.linalg.norm(out[:, 1:], axis=1))
    assert np.all(out[:, 0] <= 1.0 + 1e-12)


@SETTINGS
@given(eta_and_angle(absorbing=False, grazing=True))
def test_refraction_mueller_realisable_and_flux_conserving(case):
    eta, theta = case
    n = eta.real
    cos_i = math.cos(theta) if theta < math.pi / 2 else 0.0
    f_s, f_p = fresnel_reflectance(cos_i, n)
    coeffs_t = mueller_refract(f_s, f_p)
    assert all(np.isfinite(c) for c in coeffs_t)
    m_t = fresnel_mueller_matrix(coeffs_t)
    m_r = fresnel_mueller_matrix(mueller_reflect(cos_i, n))
    assert_physical_mueller(m_t)
    # reflected + refracted flux = incident flux, for every input state (top rows add to e0)
    np.testing.assert_allclose((m_r + m_t)[0], [1.0, 0.0, 0.0, 0.0], atol=1e-12)
    if n < 1.0 and theta > critical_angle_rad(n) + 1e-9:
        assert np.all(np.abs(m_t) <= 1e-6)  # total internal reflection: nothing is transmitted


@SETTINGS
@given(st.lists(st.tuples(st.sampled_from(["reflect", "refract", "rotate"]), eta_and_angle(grazing=True),
                          st.floats(0.0, 2 * math.pi)), min_size=1, max_size=40),
       st.integers(0, 2**32 - 1))
def test_chains_of_facet_events_stay_physical_and_passive(events, seed):
    """A photon's state after many rotations, reflections and refractions (unit weights):
    Stokes vectors stay physical and their flux never grows."""
    rng = np.random.default_rng(seed)
    state = np.concatenate([[[1.0, 0.0, 0.0, 0.0]], physical_stokes(rng, 7)])[:, :, None]  # (8, 4, 1)
    m_state = np.broadcast_to(np.eye(4), (1, 4, 4)).copy()  # the accumulated Mueller matrix
    start = state[:, 0, 0].copy()
    for kind, (eta, theta), phi in events:
        cos_i = math.cos(theta) if theta < math.pi / 2 else 0.0
        if kind == "rotate":
            state = rotate_stokes(state, math.cos(2 * phi), math.sin(2 * phi))
            m_state = rotate_stokes(m_state, math.cos(2 * phi), math.sin(2 * phi))
            continue
        if kind == "reflect":
            coeffs = mueller_reflect(cos_i, eta)
        else:
            coeffs = mueller_refract(*fresnel_reflectance(cos_i, eta.real))
        state = apply_event(state, coeffs)
        m_state = apply_event(m_state, coeffs)
    s = state[:, :, 0]
    assert np.all(np.isfinite(s))
    assert np.all(s[:, 0] <= start + 1e-12)
    assert np.all(s[:, 0] * (1 + 1e-9) + 1e-300 >= np.linalg.norm(s[:, 1:], axis=1)), s
    m = m_state[0]
    assert np.all(np.isfinite(m))
    ev = coherency_eigenvalues(m)
    assert ev.min() >= -1e-12 and max_gain(m) <= 1.0 + 1e-12, (ev, m)


# ------------------------------------------------------------------------ frames


def _unit(v):
    return v / np.linalg.norm(v)


vec3 = st.tuples(*[st.floats(-1.0, 1.0)] * 3).map(np.array).filter(lambda v: np.linalg.norm(v) > 1e-3)


@st.composite
def frame_triple(draw):
    """``(k, u, v, w)``: unit propagation direction and three unit axes perpendicular to it;
    ``v`` may be exactly ``u``, ``-u``, or within 1e-9 of either."""
    k = _unit(draw(vec3))

    def perp(x):
        p = x - np.dot(x, k) * k
        assume(np.linalg.norm(p) > 1e-3)
        return _unit(p)

    u = perp(draw(vec3))
    kind = draw(st.sampled_from(["random", "same", "opposite", "near", "near_opposite"]))
    if kind == "random":
        v = perp(draw(vec3))
    else:
        v = u if kind in ("same", "near") else -u
        if kind.startswith("near"):
            v = _unit(v + 1e-9 * np.cross(k, u))
    w = perp(draw(vec3))
    return k, u, v, w


@SETTINGS
@given(frame_triple(), st.integers(0, 2**32 - 1))
def test_frame_rotation_orthogonal_invertible_composable(frames, seed):
    k, u, v, w = frames
    c2, s2 = frame_rotation(u, v, k)
    assert np.isfinite(c2) and np.isfinite(s2)
    assert abs(c2 * c2 + s2 * s2 - 1.0) <= 1e-12
    r = rotation_mueller(c2, s2)
    np.testing.assert_allclose(r @ r.T, np.eye(4), atol=1e-12)
    assert abs(np.linalg.det(r) - 1.0) <= 1e-12
    # invertible: the rotation back is the inverse
    r_back = rotation_mueller(*frame_rotation(v, u, k))
    np.testing.assert_allclose(r_back @ r, np.eye(4), atol=1e-12)
    # composable: u -> v -> w equals u -> w
    r_vw = rotation_mueller(*frame_rotation(v, w, k))
    r_uw = rotation_mueller(*frame_rotation(u, w, k))
    np.testing.assert_allclose(r_vw @ r, r_uw, atol=1e-9)
    # rotate_stokes applies exactly that matrix and keeps s0, s3 and the degree of polarisation
    stokes = physical_stokes(np.random.default_rng(seed), 16)
    out = rotate_stokes(stokes[:, :, None], c2, s2)[:, :, 0]
    np.testing.assert_allclose(out, stokes @ r.T, atol=1e-12)
    np.testing.assert_allclose(out[:, [0, 3]], stokes[:, [0, 3]], atol=0)
    np.testing.assert_allclose(np.linalg.norm(out[:, 1:], axis=1), np.linalg.norm(stokes[:, 1:], axis=1), atol=1e-12)


@SETTINGS
@given(vec3, vec3, st.sampled_from([0.0, 1e-12, 1e-10, 1e-6, 1e-3]))
def test_plane_of_incidence_axis_at_and_near_normal_incidence(nv, fb, tilt):
    """Normal incidence leaves the frame undefined: the axis falls back to the photon's own
    ``e_x`` and is a unit vector perpendicular to the direction, never NaN."""
    n = _unit(nv)
    helper = np.cross(n, _unit(fb))
    assume(np.linalg.norm(helper) > 1e-3)
    helper = _unit(helper)
    d = _unit(-n + tilt * helper)
    fallback = _unit(np.cross(d, _unit(np.cross(helper, d))))
    s = plane_of_incidence_axis(d[None], n[None], fallback[None])[0]
    assert np.all(np.isfinite(s))
    assert abs(np.linalg.norm(s) - 1.0) <= 1e-9
    assert abs(np.dot(s, d)) <= 1e-6
    assert abs(np.dot(s, n)) <= 1e-6 or tilt < 1e-9
    # the rotation into it is finite and orthogonal too
    c2, s2 = frame_rotation(fallback, s, d)
    assert np.isfinite(c2) and np.isfinite(s2) and abs(c2 * c2 + s2 * s2 - 1.0) <= 1e-9


@SETTINGS
@given(vec3, vec3, st.floats(0.1, 4.0))
def test_reflect_refract_finite_unit_and_on_the_right_side(dv, nv, eta):
    n = _unit(nv)
    d = _unit(dv)
    if np.dot(d, n) > 0:
        d = -d
    assume(np.dot(d, n) < -1e-9)
    r = reflect(d[None], n[None])[0]
    assert abs(np.linalg.norm(r) - 1.0) <= 1e-12 and np.dot(r, n) >= 0.0
    t, ok = refract(d[None], n[None], np.array([eta]))
    t = t[0]
    assert np.all(np.isfinite(t)) and abs(np.linalg.norm(t) - 1.0) <= 1e-12
    if ok[0]:
        assert np.dot(t, n) <= 1e-12
        sin_i = np.linalg.norm(np.cross(d, n))
        sin_t = np.linalg.norm(np.cross(t, n))
        assert abs(sin_i - eta * sin_t) <= 1e-9  # Snell
    else:
        assert eta < 1.0


# ------------------------------------------------------------------------ continuity


def _all_coefficients(theta, eta):
    """Every quantity the tracer takes from an interface: F_s, F_p, the reflection and
    (for dielectrics) refraction Mueller coefficients."""
    cos_i = math.cos(theta)
    f_s, f_p = fresnel_reflectance(cos_i, eta)
    out = [f_s, f_p, *mueller_reflect(cos_i, eta)]
    if eta.imag == 0:
        out += list(mueller_refract(f_s, f_p))
    return np.array([float(x) for x in out])


@SETTINGS
@given(st.floats(0.1, 0.99999), st.sampled_from([1e-6, 1e-8, 1e-10, 1e-12]))
def test_continuous_across_the_critical_angle(n, delta):
    """Onset of total internal reflection: every coefficient is continuous; the jump over
    [theta_c - delta, theta_c + delta] shrinks like sqrt(delta) (1 - F ~ sqrt(theta - theta_c))."""
    eta = complex(n, 0.0)
    theta_c = float(critical_angle_rad(n))
    delta = min(delta, 0.25 * (math.pi / 2 - theta_c))
    below, at, above = (_all_coefficients(t, eta) for t in (theta_c - delta, theta_c, theta_c + delta))
    for x in (below, at, above):
        assert np.all(np.isfinite(x))
    bound = 25.0 * math.sqrt(delta * math.tan(theta_c)) / (n * n) + 1e-12
    assert np.max(np.abs(above - below)) <= bound, (n, delta, below, above)
    assert np.max(np.abs(at - below)) <= bound and np.max(np.abs(at - above)) <= bound
    # beyond the critical angle: exactly total reflection, nothing transmitted
    assert above[0] >= 1.0 - 1e-12 and above[1] >= 1.0 - 1e-12


@SETTINGS
@given(st.floats(0.1, 4.0), st.sampled_from([1e-5, 1e-7, 1e-9]))
def test_continuous_across_brewster(n, delta):
    """At Brewster's angle F_p = 0 and sqrt(F_s F_p) = C = 0; nothing jumps around it."""
    assume(n != 1.0)  # index matched: no Brewster angle (nothing is reflected at all)
    eta = complex(n, 0.0)
    theta_b = float(brewster_angle_rad(n))
    lipschitz = 100.0
    if n < 1.0:  # for n < 1 the critical angle follows close behind Brewster's (within 2e-4 rad at n = 0.1)
        gap = float(critical_angle_rad(n)) - theta_b
        delta = min(delta, 0.25 * gap)
        lipschitz += 10.0 / gap
    f_s, f_p = fresnel_reflectance(math.cos(theta_b), eta)
    assert f_p <= 1e-24 and f_s > 0.0
    a, b, c, s = mueller_reflect(math.cos(theta_b), eta)
    assert abs(c) <= 1e-11 and abs(s) <= 1e-11 and abs(a - b) <= 1e-12
    below, at, above = (_all_coefficients(t, eta) for t in (theta_b - delta, theta_b, theta_b + delta))
    for x in (below, at, above):
        assert np.all(np.isfinite(x))
    assert np.max(np.abs(above - below)) <= 2.0 * lipschitz * delta + 1e-12, (n, delta, below, above)
    # the p reflectance touches zero quadratically
    assert below[1] <= (lipschitz * delta) ** 2 + 1e-24 and above[1] <= (lipschitz * delta) ** 2 + 1e-24


@SETTINGS
@given(eta_and_angle())
def test_continuous_everywhere_away_from_the_critical_angle(case):
    """A generic Lipschitz check on [0, 89.99 deg] for any eta (conductors included)."""
    eta, theta = case
    delta = 1e-9
    if eta.imag < 0.1 and eta.real < 1.0:  # (tiny k only rounds off the square-root onset of TIR)
        assume(abs(theta - critical_angle_rad(eta.real)) > 1e-3)
    t0, t1 = max(theta - delta, 0.0), min(theta + delta, math.pi / 2)
    x0, x1 = _all_coefficients(t0, eta), _all_coefficients(t1, eta)
    assert np.all(np.isfinite(x0)) and np.all(np.isfinite(x1))
    assert np.max(np.abs(x1 - x0)) <= 1e-4, (eta, theta, x0, x1)
