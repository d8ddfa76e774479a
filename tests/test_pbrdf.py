"""The measured_polarized exporter without Mitsuba: the Rusinkiewicz geometry and the plugin's
frames (docs/conventions.md, section 9), the replica of the plugin's lookup, the incidence
interpolation, and the one-line refusals of ``simcore pbrdf``.

The tests that load tables in Mitsuba are tests/test_pbrdf_mitsuba.py.
"""

from __future__ import annotations

import numpy as np
import pytest

from simcore import cli
from simcore.errors import InputError
from simcore.export import pbrdf
from simcore.export.pbrdf_export import PbrdfOptions, check_scene, side_paths, table_wavelengths
from simcore.frames import xy_axis
from simcore.scene import scene_from_dict

RNG_SEED = 20261222


def random_pairs(n, seed=RNG_SEED):
    """Random (direction towards the source, exit direction) pairs, both in the upper hemisphere."""
    rng = np.random.default_rng(seed)
    def upper(m):
        v = rng.normal(size=(m, 3))
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        v[:, 2] = np.abs(v[:, 2]) + 1e-3
        return v / np.linalg.norm(v, axis=1, keepdims=True)
    return upper(n), upper(n)


def test_rusinkiewicz_round_trip():
    w_src, w_out = random_pairs(2000)
    phi_d, theta_h, theta_d = pbrdf.directions_to_rusinkiewicz(w_src, w_out)
    assert np.all((phi_d >= -np.pi) & (phi_d <= np.pi))
    a_src, a_out, e = pbrdf.rusinkiewicz_directions(phi_d, theta_d, theta_h)
    # the round trip fixes phi_h = 0: the pair comes back rotated about z, with the same angles
    assert np.allclose(a_src[:, 2], w_src[:, 2], atol=1e-9) and np.allclose(a_out[:, 2], w_out[:, 2], atol=1e-9)
    assert np.allclose(np.sum(a_src * a_out, 1), np.sum(w_src * w_out, 1), atol=1e-9)
    back = pbrdf.directions_to_rusinkiewicz(a_src, a_out)
    assert np.allclose(back[1], theta_h, atol=1e-9) and np.allclose(back[2], theta_d, atol=1e-9)
    assert np.allclose(np.cos(back[0]), np.cos(phi_d), atol=1e-7) and np.allclose(np.sin(back[0]), np.sin(phi_d), atol=1e-7)


def test_plugin_axis_is_the_normal_of_the_plane_of_reflection():
    """``e_x = u x h`` of the node equals ``normalise(w_src x w_out)``, the axis the plugin builds
    as ``-t`` with ``t = normalise((w_o - w_i) x (-w_o))`` for both beams."""
    rng = np.random.default_rng(RNG_SEED)
    pd, td, th = rng.uniform(-np.pi, np.pi, 500), rng.uniform(0.01, 1.5, 500), rng.uniform(0, 1.5, 500)
    w_src, w_out, e = pbrdf.rusinkiewicz_directions(pd, td, th)
    assert np.allclose(e, pbrdf.plugin_axis(w_src, w_out), atol=1e-9)
    # the plugin's own construction (measured_polarized.cpp, eval): incident z = -w_src, exit z = w_out
    to = np.cross(w_src - w_out, -w_src)
    to /= np.linalg.norm(to, axis=1, keepdims=True)
    xo = np.cross(np.cross(to, -w_src), -w_src)
    ti = np.cross(w_out - w_src, w_out)
    ti /= np.linalg.norm(ti, axis=1, keepdims=True)
    xi = np.cross(np.cross(ti, w_out), w_out)
    assert np.allclose(np.abs(np.sum(xo * e, 1)), 1, atol=1e-9) and np.allclose(np.abs(np.sum(xi * e, 1)), 1, atol=1e-9)


def test_sensor_to_plugin_rotation_is_a_frame_change():
    """Rotating a Stokes vector into the plugin's frames and back is the identity, and the
    rotation takes simcore's axes onto the plugin's (docs/conventions.md, sections 3 and 9)."""
    w_src, w_out = random_pairs(300)
    e = pbrdf.plugin_axis(w_src, w_out)
    c_out, s_out, c_in, s_in = pbrdf.sensor_to_plugin_rotations(w_src, w_out, e)
    # the exit rotation angle phi: cos phi = xy.e, and cos 2 phi = 2 cos^2 phi - 1
    cos_phi = np.sum(xy_axis(w_out) * e, 1)
    assert np.allclose(c_out, 2 * cos_phi**2 - 1, atol=1e-9)
    m = np.random.default_rng(1).normal(size=(300, 4, 4))
    there = pbrdf.rotate_mueller(m, c_out, s_out, c_in, s_in)
    back = pbrdf.rotate_mueller(there, c_out, -s_out, c_in, -s_in)
    assert np.allclose(back, m, atol=1e-12)
    assert np.allclose(there[:, 0, 0], m[:, 0, 0]) and np.allclose(there[:, 3, 3], m[:, 3, 3])


def test_table_lookup_is_multilinear():
    """The replica of the plugin's lookup reproduces a function linear in each angle exactly and
    clamps at the table's ends."""
    axes = pbrdf.table_grid(7, 5, 6)
    pd, td, th = np.meshgrid(*axes, indexing="ij")
    table = (1.0 + 2.0 * pd - 3.0 * td + 0.5 * th + 0.7 * pd * td)[..., None]
    rng = np.random.default_rng(RNG_SEED)
    q = rng.uniform(-np.pi, np.pi, 200), rng.uniform(0, np.pi / 2, 200), rng.uniform(0, np.pi / 2, 200)
    got = pbrdf.table_lookup(axes, table, *q)[:, 0]
    want = 1.0 + 2.0 * q[0] - 3.0 * q[1] + 0.5 * q[2] + 0.7 * q[0] * q[1]
    assert np.allclose(got, want, atol=1e-9)
    beyond = pbrdf.table_lookup(axes, table, np.array([4.0]), np.array([0.0]), np.array([0.0]))
    assert np.allclose(beyond, table[-1, 0, 0])


def test_grid_and_incidence_angles():
    assert cli._PBRDF_GRID == pbrdf.DEFAULT_GRID  # the CLI's help names the default without importing it
    phi_d, theta_d, theta_h = pbrdf.table_grid(*pbrdf.DEFAULT_GRID)
    assert phi_d[0] == -np.pi and phi_d[-1] == np.pi and 0.0 in phi_d
    assert theta_d[0] == 0 and np.isclose(theta_d[-1], np.pi / 2) and np.all(np.diff(theta_h) > 0)
    assert pbrdf.table_bytes(pbrdf.DEFAULT_GRID) < pbrdf.MAX_TABLE_BYTES
    k = 6
    angles = pbrdf.incidence_angles_deg(k)
    assert np.allclose(np.diff(angles), 90.0 / k) and np.isclose(angles[0], 45.0 / k) and angles[-1] < 90.0
    lo, hi, w = pbrdf.incidence_weights(np.array([0.0, angles[2], (angles[2] + angles[3]) / 2, 89.9]), angles)
    assert list(lo) == [0, 2, 2, k - 2] and np.allclose(w, [0.0, 0.0, 0.5, 1.0])


def test_reciprocal_node_adds_pi():
    phi_d = pbrdf.table_grid(61, 3, 3)[0]
    j = pbrdf.reciprocal_node(61)
    d = np.angle(np.exp(1j * (phi_d[j] - phi_d - np.pi)))
    assert np.allclose(d, 0.0, atol=1e-12)


def test_half_vector_alignment_keeps_the_half_vector():
    rng = np.random.default_rng(RNG_SEED)
    w_src, w_out, _ = pbrdf.rusinkiewicz_directions(rng.uniform(-np.pi, np.pi, 400), rng.uniform(0, 0.6, 400),
                                                    rng.uniform(0, 0.3, 400))
    h = (w_src + w_out) / np.linalg.norm(w_src + w_out, axis=1, keepdims=True)
    theta_i, _, h2, w_out2 = pbrdf.to_incidence_plane(w_src, h, w_out)
    src_run, out_run, ok = pbrdf.aligned_exit(30.0, h2, w_out2)
    h_run = (src_run + out_run) / np.linalg.norm(src_run + out_run, axis=1, keepdims=True)
    assert ok.mean() > 0.5
    assert np.allclose(h_run[ok], h2[ok], atol=1e-9)
    assert np.allclose(out_run[~ok], w_out2[~ok])
    assert np.allclose(src_run[:, 2], np.cos(np.radians(30.0)))


def test_second_difference_error_vanishes_on_linear_data():
    x = np.arange(5.0)
    lin = x[:, None, None] + 2 * x[None, :, None] - x[None, None, :]
    assert np.allclose(pbrdf.second_difference_error(lin), 0.0)
    quad = (x**2)[:, None, None] + 0 * lin
    assert np.allclose(pbrdf.second_difference_error(quad), 2.0 / 8.0)


SCENE = {"name": "t", "layers": [{"material": "dielectric", "ior": 1.5, "roughness": 0.3}],
         "wavelengths_nm": [380, 460, 500, 540, 580, 620, 700]}


@pytest.mark.parametrize("change, field", [
    ({"wavelengths_nm": [460, 500, 540, 580]}, "wavelengths_nm"),
    ({"wavelengths_nm": [450, 460, 500, 540, 580, 620]}, "wavelengths_nm"),
    ({"wavelengths_nm": [460, 500.5, 540, 580, 620]}, "wavelengths_nm"),
    ({"layers": [{"material": "dielectric", "ior": 1.5, "roughness": [0.1, 0.3]}]}, "layers[0].roughness"),
    ({"layers": [{"material": "dielectric", "ior": 1.0, "roughness": 0.3}]}, "layers"),
])
def test_refused_scenes(change, field):
    with pytest.raises(InputError) as err:
        check_scene(scene_from_dict({**SCENE, **change}))
    assert err.value.field == field and "\n" not in str(err.value)


def test_accepted_scene_keeps_its_five_wavelengths():
    scene = check_scene(scene_from_dict(SCENE))
    assert scene.wavelengths_nm == (460, 500, 540, 580, 620)
    assert table_wavelengths(scene) == scene.wavelengths_nm


@pytest.mark.parametrize("kw, field", [
    ({"photons": 3}, "--photons"), ({"incidence_angles": 3}, "--incidence-angles"),
    ({"grid": (60, 46, 90)}, "--grid"), ({"grid": (301, 91, 91)}, "--grid"), ({"seed": -1}, "--seed"),
])
def test_bad_options(kw, field):
    with pytest.raises(InputError) as err:
        PbrdfOptions(**kw).validate()
    assert err.value.field == field


@pytest.mark.parametrize("args, field", [
    (["--grid", "3,x"], "--grid"), (["--grid", "5,5"], "--grid"), (["--photons", "1.5"], "--photons"),
    (["--incidence-angles", "100"], "--incidence-angles"),
])
def test_cli_one_line_errors(tmp_path, capsys, args, field):
    scene = tmp_path / "s.yaml"
    scene.write_text("layers: [{material: dielectric, ior: 1.5, roughness: 0.3}]\n"
                     "wavelengths_nm: [460, 500, 540, 580, 620]\n")
    out = tmp_path / "t.pbsdf"
    assert cli.main(["pbrdf", str(scene), "--out", str(out), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"simcore: error: {field}:")
    assert not any(side.exists() for side in side_paths(out).values())


def test_cli_refuses_a_scene_before_any_work(tmp_path, capsys):
    scene = tmp_path / "s.yaml"
    scene.write_text("layers: [{material: dielectric, ior: 1.5, roughness: 0.3}]\nwavelengths_nm: [540]\n")
    assert cli.main(["pbrdf", str(scene), "--out", str(tmp_path / "t.pbsdf")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("simcore: error: wavelengths_nm:")
    assert cli.main(["pbrdf", str(scene), "--out", str(tmp_path / "t.exr")]) == 2
