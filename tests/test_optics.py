"""Fresnel and Mueller calculus against closed forms and physical constraints."""

import numpy as np
import pytest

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
    rotate_stokes,
    rotation_mueller,
    stokes_is_physical,
)


@pytest.mark.parametrize("n", [1.3, 1.5, 2.4, 0.5])
def test_normal_incidence_reflectance(n):
    f_s, f_p = fresnel_reflectance(1.0, n)
    expected = ((n - 1) / (n + 1)) ** 2
    assert f_s == pytest.approx(expected, abs=1e-14)
    assert f_p == pytest.approx(expected, abs=1e-14)


@pytest.mark.parametrize("eta", [1.5, 2.4, 1.0 / 1.5, 1.6])
def test_brewster_p_reflectance_vanishes(eta):
    theta = brewster_angle_rad(eta)
    f_s, f_p = fresnel_reflectance(np.cos(theta), eta)
    assert f_p < 1e-28
    a, b, c, s = mueller_reflect(np.cos(theta), eta)
    assert abs(c) < 1e-13 and abs(s) < 1e-13 and a == pytest.approx(b)


def test_total_internal_reflection():
    eta = 1.0 / 1.5
    theta = np.linspace(critical_angle_rad(eta) + 1e-9, np.pi / 2, 50)
    f_s, f_p = fresnel_reflectance(np.cos(theta), eta)
    np.testing.assert_allclose(f_s, 1.0, atol=1e-12)
    np.testing.assert_allclose(f_p, 1.0, atol=1e-12)
    d = np.column_stack([np.sin(theta), np.zeros_like(theta), -np.cos(theta)])
    n = np.tile([0.0, 0.0, 1.0], (len(theta), 1))
    _, ok = refract(d, n, np.full(len(theta), eta))
    assert not ok.any()


def test_conductor_value_and_ab_form():
    # gold, Johnson & Christy at 670 nm: 0.1377 + 3.7917i; closed form of the paper (eqs. 1-2, 5-6)
    n, k = 0.1377, 3.7917
    theta = np.radians(np.linspace(0.0, 89.0, 90))
    f_s, f_p = fresnel_reflectance(np.cos(theta), complex(n, k))
    a_s, a_p = fresnel_reflectance_ab(theta, 1.0, n, k)
    np.testing.assert_allclose(f_s, a_s, rtol=1e-10)
    np.testing.assert_allclose(f_p, a_p, rtol=1e-10)
    expected_normal = ((n - 1) ** 2 + k**2) / ((n + 1) ** 2 + k**2)
    assert f_s[0] == pytest.approx(expected_normal, rel=1e-12)


@pytest.mark.parametrize("n0,n1,k", [(1.0, 1.5, 0.0), (1.5, 1.0, 0.0), (1.5, 0.5, 2.1), (1.0, 1.37, 7.6)])
def test_amplitudes_match_ab_form(n0, n1, k):
    theta = np.radians(np.linspace(0.0, 89.5, 200))
    f_s, f_p = fresnel_reflectance(np.cos(theta), complex(n1, k) / n0)
    a_s, a_p = fresnel_reflectance_ab(theta, n0, n1, k)
    np.testing.assert_allclose(f_s, a_s, atol=1e-12)
    np.testing.assert_allclose(f_p, a_p, atol=1e-12)


def test_grazing_and_index_matched_are_finite():
    r_s, r_p, t_s, t_p, _ = fresnel_amplitudes(0.0, 1.5)
    assert r_s == pytest.approx(-1) and r_p == pytest.approx(-1) and t_s == 0 and t_p == 0
    r_s, r_p, t_s, t_p, _ = fresnel_amplitudes(np.linspace(0, 1, 11), 1.0)
    assert np.all(r_s == 0) and np.all(r_p == 0)
    np.testing.assert_allclose(t_s, 1.0)


def _random_stokes(rng, n):
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    dop = rng.random(n)
    return np.column_stack([np.ones(n), v * dop[:, None]])


@pytest.mark.parametrize("eta", [1.5, 1.0 / 1.5, 2.4, 0.5 + 2.1j, 0.14 + 3.8j, 1e12j])
def test_reflection_mueller_is_a_pure_physical_matrix(eta):
    rng = np.random.default_rng(1)
    cos_i = np.cos(np.radians(np.linspace(0, 89.99, 64)))
    a, b, c, s = mueller_reflect(cos_i, eta)
    # non-depolarising: A^2 = B^2 + C^2 + S^2 (a pure Jones matrix diag(r_s, r_p))
    np.testing.assert_allclose(a * a, b * b + c * c + s * s, atol=1e-12)
    m = fresnel_mueller_matrix((a, b, c, s))
    stokes = _random_stokes(rng, 64)
    out = np.einsum("nij,nj->ni", m, stokes)
    assert stokes_is_physical(out).all()
    assert np.all(out[:, 0] <= stokes[:, 0] + 1e-12)  # passive: no gain


def test_refraction_mueller_energy_and_physicality():
    rng = np.random.default_rng(2)
    cos_i = np.cos(np.radians(np.linspace(0, 89.99, 64)))
    f_s, f_p = fresnel_reflectance(cos_i, 1.5)
    coeffs_t = mueller_refract(f_s, f_p)
    coeffs_r = mueller_reflect(cos_i, 1.5)
    np.testing.assert_allclose(coeffs_t[0] + coeffs_r[0], 2.0, atol=1e-12)  # R + T = 1 (unpolarised)
    a, b, c, s = coeffs_t
    np.testing.assert_allclose(a * a, b * b + c * c + s * s, atol=1e-12)
    out = np.einsum("nij,nj->ni", fresnel_mueller_matrix(coeffs_t), _random_stokes(rng, 64))
    assert stokes_is_physical(out).all()


def test_apply_event_matches_dense_product():
    rng = np.random.default_rng(3)
    coeffs = mueller_reflect(rng.random(10), 0.5 + 2.1j)
    state = rng.normal(size=(10, 4, 4))
    dense = np.einsum("nij,njk->nik", fresnel_mueller_matrix(coeffs), state)
    np.testing.assert_allclose(apply_event(state, coeffs), dense, atol=1e-14)


def test_frame_rotation_is_orthogonal_and_inverts():
    rng = np.random.default_rng(4)
    k = rng.normal(size=(100, 3))
    k /= np.linalg.norm(k, axis=1, keepdims=True)
    u = np.cross(k, rng.normal(size=(100, 3)))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(k, rng.normal(size=(100, 3)))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    c2, s2 = frame_rotation(u, v, k)
    r = rotation_mueller(c2, s2)
    np.testing.assert_allclose(np.einsum("nij,nkj->nik", r, r), np.broadcast_to(np.eye(4), r.shape), atol=1e-12)
    stokes = _random_stokes(rng, 100)[:, :, None]
    there = rotate_stokes(stokes, c2, s2)
    back = rotate_stokes(there, *frame_rotation(v, u, k))
    np.testing.assert_allclose(back, stokes, atol=1e-12)
    # linear polarisation along u, re-expressed in v's frame, points along +-u: s1' = cos(2 phi)
    lin = np.zeros((100, 4, 1))
    lin[:, 0] = lin[:, 1] = 1.0
    out = rotate_stokes(lin, c2, s2)
    np.testing.assert_allclose(out[:, 1, 0], np.sum(u * v, axis=1) ** 2 * 2 - 1, atol=1e-12)


def test_reflect_and_refract_directions():
    rng = np.random.default_rng(5)
    n = np.tile([0.0, 0.0, 1.0], (50, 1))
    d = rng.normal(size=(50, 3))
    d[:, 2] = -np.abs(d[:, 2])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    r = reflect(d, n)
    np.testing.assert_allclose(r[:, 2], -d[:, 2])
    t, ok = refract(d, n, np.full(50, 1.5))
    assert ok.all()
    sin_i = np.linalg.norm(np.cross(d, n), axis=1)
    sin_t = np.linalg.norm(np.cross(t, n), axis=1)
    np.testing.assert_allclose(sin_i, 1.5 * sin_t, atol=1e-12)  # Snell
    assert np.all(t[:, 2] < 0)
