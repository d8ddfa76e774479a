"""Quantitative comparison of the simulator's single-scattering channel with NIST SCATMECH.

SCATMECH (through :mod:`simcore.reference.scatmech`) has no multiple scattering, so the
simulator's *single-scattering* channel (``pol.single.S{c}``, exactly one facet interaction) is
compared with ``Shadowed_Facet_BRDF_Model`` (Gaussian slopes ``sdf.s = alpha``, Smith shadowing
``w = alpha/sqrt 2``), and the multiple-scattering remainder is reported on its own (``s3``).

Everything is done on the sensor's pixel grid (:mod:`simcore.sensor`): pixel ``(row, col)``
holds the BRDF per steradian averaged over the pixel's area in the projected ``(x, y)`` disk,
Stokes vectors for unpolarised input in SCATMECH's ``xyxy`` frame (that is what the sensor
stores, see :mod:`simcore.frames`).  The reference image is SCATMECH's Mueller BRDF averaged in
the same way (``n_sub^2`` sub-samples per pixel, points outside the unit disk count as 0), so a
pixel's reference is the exact expectation of the tracer's pixel estimate under SCATMECH's model
(no pixel-centre bias).  ``rebin`` sums ``b x b`` pixel blocks first (coarser grid, less noise).

Lobe metrics (pure functions, :func:`lobe_metrics`), over the lobe ``L`` = pixels where the
reference ``m00`` exceeds ``fraction`` (5 %) of its maximum:

* ``rel_l2_s0 = ||s0_sim - s0_ref||_L / ||s0_ref||_L`` (Euclidean norms over the pixels of ``L``);
* ``rms_s1``, ``rms_s2``, ``rms_dolp``, ``rms_s3``: root-mean-square over ``L`` (pixels weighted
  equally) of the difference of ``s1/s0``, ``s2/s0``, ``DOLP = sqrt(s1^2 + s2^2)/s0`` and
  ``s3/s0`` between simulation and reference (each normalised by its own ``s0``).

Monte Carlo errors (:func:`metrics_over_runs`), from ``n >= 2`` runs that differ only in the
photon seed (same mesh):

* ``value``: the metric of the mean image of the runs;
* ``se``: its standard error, ``std(metric of each run, ddof=1) / sqrt(n)``;
* ``floor``: the value the metric would take from photon noise alone (the noise floor), from
  the per-pixel scatter between the runs: ``sqrt(sum var_mean(s0)) / ||s0_ref||`` for the L2
  metric, ``sqrt(mean var_mean(ratio))`` for the RMS metrics (``var_mean`` = sample variance
  over runs / n).  A metric well above its floor is a systematic difference, not noise.

Surface realisations: one heightfield of 1000 waves over 50 correlation lengths realises the
Beckmann facet distribution only to a few per cent (its unshadowed lobe deviates 4-6 % in the L2
metric above), so :func:`compare_runs` averages runs on several meshes (``mesh.seed``) and reports
the error from their scatter; ``photon_floor`` isolates photon noise (two photon seeds on one mesh).

Decomposition of the s0 difference (same lobe, same metric): against SCATMECH's unshadowed
``Facet_BRDF_Model``, against the analytic height-correlated Beckmann-Smith model
(:mod:`simcore.reference.microfacet`) and against SCATMECH's facet Mueller matrices times that model's
``G2`` (``single_vs_scatmech_facet_x_g2hc``), which swaps only the shadowing function.

Shadowing near grazing (:func:`shadowing_by_exit_angle`): the effective shadowing-masking
factor ``G_eff(theta_o) = sum s0 / sum m00_unshadowed`` over lobe pixels in ``theta_o`` bands,
for the tracer (its heightfield's true masking), for SCATMECH's Smith function (uncorrelated
``S(ti) S(to)`` with the extra numerator ``1 - erfc(cot t / alpha)/2``), and for the separable and
height-correlated Beckmann-Smith ``G2`` of :mod:`simcore.reference.microfacet`.
"""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import asdict, dataclass
from typing import NamedTuple

import numpy as np

from .. import io
from ..engine import heightfield_specs
from ..optics.fresnel import fresnel_reflectance
from ..reference import microfacet
from ..reference.scatmech import facet_mueller_brdf, scatmech_versions
from ..sensor import pixel_directions, stokes_from_channels
from ..surfaces.stack import LayerStack
from ..tracer import TraceSetup, sensor_pixel
from .table import load_run

__all__ = [
    "ScatmechCase",
    "case_from_scene",
    "pixel_subsamples",
    "reference_mueller_image",
    "analytic_mueller_image",
    "rebin_image",
    "lobe_mask",
    "stokes_ratios",
    "lobe_metrics",
    "metrics_over_runs",
    "s3_statistics",
    "shadowing_by_exit_angle",
    "unshadowed_m00_image",
    "mesh_unshadowed_image",
    "photon_noise_floor",
    "stokes_images_from_summary",
    "stokes_images_from_run",
    "compare_runs",
    "table_row",
    "write_json",
    "TOLERANCES",
    "METRICS",
]

#: Acceptance limits of the issue ("done when"): s0 relative L2 and RMS of s1/s0, s2/s0.
TOLERANCES = {"rel_l2_s0": 0.05, "rms_s1": 0.03, "rms_s2": 0.03}
#: Metrics reported by :func:`lobe_metrics` (in this order).
METRICS = ("rel_l2_s0", "rms_s1", "rms_s2", "rms_dolp", "rms_s3")
_RATIO_METRICS = {"rms_s1": 1, "rms_s2": 2, "rms_s3": 3, "rms_dolp": None}


# ----------------------------------------------------------------------------- the case
@dataclass(frozen=True)
class ScatmechCase:
    """What SCATMECH needs: a single interface under vacuum, one wavelength, one angle."""

    name: str
    n_complex: complex
    alpha: float
    theta_deg: float
    wavelength_nm: float
    material: str = ""

    def to_dict(self):
        d = asdict(self)
        d["n"] = self.n_complex.real
        d["k"] = self.n_complex.imag
        del d["n_complex"]
        return d


def case_from_scene(scene, theta_deg: float, wavelength_nm: float | None = None, name: str | None = None) -> ScatmechCase:
    """The SCATMECH case of a one-interface isotropic scene at incidence ``theta_deg``."""
    if len(scene.layers) != 1:
        raise ValueError(f"SCATMECH's facet model has one interface; scene {scene.name!r} has {len(scene.layers)}")
    layer = scene.layers[0]
    if not layer.isotropic:
        raise ValueError(f"scene {scene.name!r}: the comparison needs isotropic roughness")
    if layer.material.kind == "mirror":
        raise ValueError("a mirror has no finite SCATMECH index")
    wl = float(scene.wavelengths_nm[0] if wavelength_nm is None else wavelength_nm)
    n = complex(layer.material.index([wl])[0])
    return ScatmechCase(name or scene.name, n, float(layer.alpha_x), float(theta_deg), wl, layer.material.describe())


# ----------------------------------------------------------------------------- reference images
def pixel_subsamples(resolution: int, n_sub: int = 3):
    """Sub-sample directions of every pixel: ``(w (R, R, n, n, 3), inside (R, R, n, n))``.

    Same layout as :mod:`simcore.sensor` (row 0 at ``y = +1``, column 0 at ``x = -1``).
    """
    r, n = int(resolution), int(n_sub)
    step = 2.0 / r
    sub = (np.arange(n) + 0.5) / n
    xc = -1.0 + (np.arange(r)[:, None] + sub[None, :]) * step
    yc = 1.0 - (np.arange(r)[:, None] + sub[None, :]) * step
    x, y = np.broadcast_arrays(xc[None, :, None, :], yc[:, None, :, None])
    rho2 = x * x + y * y
    inside = rho2 < 1.0
    z = np.sqrt(np.clip(1.0 - rho2, 0.0, 1.0))
    return np.stack([x, y, z], axis=-1), inside


def _quiet(func, *args, **kw):
    """Call a numpy nan-reduction without its all-NaN / dof warnings (NaN results are expected)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return func(*args, **kw)


def _angles(w):
    theta = np.degrees(np.arccos(np.clip(w[..., 2], -1.0, 1.0)))
    phi = np.degrees(np.arctan2(w[..., 1], w[..., 0]))
    return theta, phi


def reference_mueller_image(case: ScatmechCase, resolution: int, n_sub: int = 3, shadowed: bool = True,
                            shadow: str = "smith", frame: str = "xyxy"):
    """SCATMECH's Mueller BRDF ``(R, R, 4, 4)`` averaged over each sensor pixel (xyxy frame)."""
    w, inside = pixel_subsamples(resolution, n_sub)
    theta, phi = _angles(w)
    out = np.zeros(inside.shape + (4, 4))
    sel = inside & (theta < 90.0)
    out[sel] = facet_mueller_brdf(case.n_complex, case.alpha, case.theta_deg, theta[sel], phi[sel],
                                  case.wavelength_nm, shadowed=shadowed, frame=frame, shadow=shadow)
    return out.mean(axis=(2, 3))


def analytic_mueller_image(case: ScatmechCase, resolution: int, n_sub: int = 3, g2: str = "height_correlated"):
    """The Beckmann-Smith single-scattering Mueller BRDF of :mod:`simcore.reference.microfacet`,
    pixel-averaged like :func:`reference_mueller_image`."""
    w, inside = pixel_subsamples(resolution, n_sub)
    w = np.where(inside[..., None], w, np.array([0.0, 0.0, 1.0]))
    d_in = microfacet.incident_directions(case.theta_deg)
    m = microfacet.mueller_brdf_directions(np.broadcast_to(d_in, w.shape), w, case.n_complex, case.alpha, g2=g2)
    m = np.where(inside[..., None, None], m, 0.0)
    return m.mean(axis=(2, 3))


def unshadowed_m00_image(case: ScatmechCase, resolution: int, n_sub: int = 3):
    """SCATMECH's ``Facet_BRDF_Model`` m00 (no shadowing: ``F D / (4 cos ti cos to)``), pixel-averaged."""
    return reference_mueller_image(case, resolution, n_sub, shadowed=False)[..., 0, 0]


def rebin_image(img, b: int):
    """Average ``b x b`` pixel blocks of an image ``(R, R, ...)`` (BRDF stays per steradian)."""
    b = int(b)
    if b == 1:
        return img
    r = img.shape[0]
    if r % b:
        raise ValueError(f"rebin factor {b} does not divide the resolution {r}")
    return img.reshape((r // b, b, r // b, b) + img.shape[2:]).mean(axis=(1, 3))


# ----------------------------------------------------------------------------- lobe metrics
def lobe_mask(ref_m00, fraction: float = 0.05):
    """Pixels where the reference ``m00`` exceeds ``fraction`` of its maximum."""
    ref_m00 = np.asarray(ref_m00, float)
    if not 0.0 < fraction < 1.0:
        raise ValueError(f"fraction must lie in (0, 1), got {fraction}")
    top = np.nanmax(ref_m00)
    if not top > 0:
        raise ValueError("reference m00 has no positive value")
    return ref_m00 > fraction * top


def stokes_ratios(stokes):
    """``{"s1": s1/s0, "s2": s2/s0, "s3": s3/s0, "dolp": sqrt(s1^2+s2^2)/s0}`` for ``(..., 4)``; NaN where s0 <= 0."""
    s = np.asarray(stokes, float)
    s0 = s[..., 0]
    ok = s0 > 0
    inv = np.where(ok, 1.0 / np.where(ok, s0, 1.0), np.nan)
    return {
        "s1": s[..., 1] * inv,
        "s2": s[..., 2] * inv,
        "s3": s[..., 3] * inv,
        "dolp": np.hypot(s[..., 1], s[..., 2]) * inv,
    }


def lobe_metrics(sim, ref, mask) -> dict:
    """Lobe metrics (see module docstring) of Stokes images ``sim``, ``ref`` ``(..., 4)`` over ``mask``."""
    sim = np.asarray(sim, float)
    ref = np.asarray(ref, float)
    mask = np.asarray(mask, bool)
    if sim.shape != ref.shape or sim.shape[:-1] != mask.shape:
        raise ValueError(f"shapes differ: sim {sim.shape}, ref {ref.shape}, mask {mask.shape}")
    if not mask.any():
        raise ValueError("empty lobe")
    s, r = sim[mask], ref[mask]
    out = {"rel_l2_s0": float(np.linalg.norm(s[:, 0] - r[:, 0]) / np.linalg.norm(r[:, 0]))}
    rs, rr = stokes_ratios(s), stokes_ratios(r)
    for key in ("s1", "s2", "dolp", "s3"):
        d = rs[key] - rr[key]
        out[f"rms_{key}"] = float(np.sqrt(_quiet(np.nanmean, d * d))) if np.isfinite(d).any() else float("nan")
    out["n_pixels"] = int(mask.sum())
    out["bias_s0"] = float(np.sum(s[:, 0] - r[:, 0]) / np.sum(r[:, 0]))  # relative mean offset
    return {k: out[k] for k in METRICS + ("bias_s0", "n_pixels")}


def metrics_over_runs(sims, ref, mask) -> dict:
    """Metrics of the mean of ``sims`` (list of ``(..., 4)``, >= 2 independent runs) with MC errors.

    Returns ``{metric: {"value", "se", "floor", "per_run": [...]}}`` plus ``n_pixels`` and
    ``n_runs``; see the module docstring for the definitions.
    """
    sims = [np.asarray(s, float) for s in sims]
    n = len(sims)
    if n < 2:
        raise ValueError("need at least two independent runs for a standard error")
    stack = np.stack(sims)
    mean = stack.mean(axis=0)
    per_run = [lobe_metrics(s, ref, mask) for s in sims]
    central = lobe_metrics(mean, ref, mask)
    ref_l = np.asarray(ref, float)[mask]
    var_mean_s0 = stack[:, mask, 0].var(axis=0, ddof=1) / n
    floors = {"rel_l2_s0": float(np.sqrt(var_mean_s0.sum()) / np.linalg.norm(ref_l[:, 0]))}
    ratios = [stokes_ratios(s[mask]) for s in sims]
    for metric, comp in _RATIO_METRICS.items():
        key = "dolp" if comp is None else f"s{comp}"
        vals = np.stack([r[key] for r in ratios])
        v = _quiet(np.nanvar, vals, axis=0, ddof=1) / n
        floors[metric] = float(np.sqrt(_quiet(np.nanmean, v)))
    out = {}
    for metric in METRICS:
        vals = np.array([p[metric] for p in per_run])
        out[metric] = {
            "value": central[metric],
            "se": float(vals.std(ddof=1) / math.sqrt(n)),
            "floor": floors[metric],
            "per_run": vals.tolist(),
        }
    out["bias_s0"] = {"value": central["bias_s0"],
                      "se": float(np.std([p["bias_s0"] for p in per_run], ddof=1) / math.sqrt(n))}
    out["n_pixels"] = central["n_pixels"]
    out["n_runs"] = n
    return out


def s3_statistics(channels: dict, mask, phi_sign) -> dict:
    """Circular polarisation from unpolarised input, per channel, with standard errors.

    ``channels``: ``{name: [Stokes image (R, R, 4) of each independent estimate]}`` on the grid
    of ``mask``; ``phi_sign`` = sign of the exit azimuth per pixel (+1 for ``y > 0``).  Per channel:

    * ``max_abs_s3_over_s0``: ``max |s3|/s0`` over the lobe of the mean image, the SE of that
      maximum (spread of the per-estimate maxima) and the SE of its pixel (``max_z`` = max / that SE;
      the maximum of many noisy pixels is biased up, so read it with ``odd_s3_over_s0``);
    * ``odd_s3_over_s0``: ``sum(sign(phi) s3) / sum(s0)`` over the lobe with its SE: the part of
      ``s3`` that is odd under the mirror ``y -> -y`` (which flips handedness; the lobe is
      symmetric, so ``s3`` can only be odd).  Many SE away from 0 = circular polarisation detected.
    """
    out = {}
    for name, runs in channels.items():
        stack = np.stack([np.asarray(r, float) for r in runs])
        n = len(stack)
        mean = stack.mean(axis=0)
        ratio = stokes_ratios(mean[mask])["s3"]
        per = np.stack([stokes_ratios(s[mask])["s3"] for s in stack])
        pix_se = _quiet(np.nanstd, per, axis=0, ddof=1) / math.sqrt(n)
        finite = np.isfinite(ratio)
        if not finite.any():
            out[name] = {"max_abs_s3_over_s0": float("nan"), "max_abs_s3_over_s0_se": float("nan"),
                         "max_pixel_se": float("nan"), "max_z": float("nan"),
                         "odd_s3_over_s0": float("nan"), "odd_s3_over_s0_se": float("nan")}
            continue
        i = int(np.nanargmax(np.abs(ratio)))
        maxes = _quiet(np.nanmax, np.abs(per), axis=1)
        odd_each = np.array([np.sum(phi_sign[mask] * s[mask][:, 3]) / np.sum(s[mask][:, 0]) for s in stack])
        out[name] = {
            "max_abs_s3_over_s0": float(abs(ratio[i])),
            "max_abs_s3_over_s0_se": float(np.std(maxes, ddof=1) / math.sqrt(n)),
            "max_pixel_se": float(pix_se[i]),
            "max_z": float(abs(ratio[i]) / pix_se[i]) if pix_se[i] > 0 else float("inf"),
            "odd_s3_over_s0": float(odd_each.mean()),
            "odd_s3_over_s0_se": float(odd_each.std(ddof=1) / math.sqrt(n)),
        }
    return out


def shadowing_by_exit_angle(sim_s0, tracer_unshadowed, models: dict, unshadowed_m00, theta_o_deg, mask,
                            bands_deg) -> list[dict]:
    """Effective shadowing-masking factors per exit-angle band (and over all bands, ``"all"``).

    * tracer: ``G_true = sum s0_sim / sum s0_unshadowed`` per run, where ``tracer_unshadowed`` is
      the unshadowed single-reflection image of *that run's own mesh* (its facet normals, see
      :func:`mesh_unshadowed_image`; a list parallel to ``sim_s0``) -- so the heightfield's
      departures from the Beckmann D cancel and only its true shadowing-masking remains -- or
      ``None`` to divide by the Beckmann ``unshadowed_m00`` instead;  mean and SE over runs;
    * models: ``sum model_s0 / sum unshadowed_m00`` (``models = {name: s0 image}``).

    ``theta_o_deg``: per-pixel exit polar angle; ``mask``: pixels used; ``bands_deg``: edges.
    """
    runs = [np.asarray(s, float) for s in (sim_s0 if isinstance(sim_s0, (list, tuple)) else [sim_s0])]
    if tracer_unshadowed is None:
        dens = [np.asarray(unshadowed_m00, float)] * len(runs)
    else:
        dens = [np.asarray(d, float) for d in (tracer_unshadowed if isinstance(tracer_unshadowed, (list, tuple)) else [tracer_unshadowed])]
        if len(dens) != len(runs):
            raise ValueError("one unshadowed mesh image per run is needed")
    edges = list(bands_deg)
    rows = []
    for lo, hi, label in [(a, b, f"{a:g}-{b:g}") for a, b in zip(edges[:-1], edges[1:])] + [(edges[0], edges[-1], "all")]:
        sel = mask & (theta_o_deg >= lo) & (theta_o_deg < hi)
        if not sel.any():
            continue
        den_ref = float(np.asarray(unshadowed_m00)[sel].sum())
        if den_ref <= 0:
            continue
        g = np.array([r[sel].sum() / d[sel].sum() for r, d in zip(runs, dens) if d[sel].sum() > 0])
        row = {"band": label, "theta_lo": float(lo), "theta_hi": float(hi), "n_pixels": int(sel.sum()),
               "tracer": float(g.mean()) if len(g) else float("nan"),
               "tracer_se": float(g.std(ddof=1) / math.sqrt(len(g))) if len(g) > 1 else float("nan")}
        for name, img in models.items():
            row[name] = float(np.asarray(img)[sel].sum() / den_ref)
        rows.append(row)
    return rows


def mesh_unshadowed_image(scene, case: ScatmechCase, resolution: int, n_azimuth: int = 64, seed: int = 0,
                          start_fraction: float | None = None):
    """Unshadowed single-reflection s0 image of the scene's *actual* mesh (its facet normals).

    What the tracer's single-scattering channel would record if no facet were ever shadowed or
    masked: every facet in the region where photons land (the central ``start_fraction`` of the
    patch, :class:`simcore.tracer.TraceSetup`) is lit with weight ``(w_i . n)/(n_z cos t_i)``
    (its share of the incident flux per unit projected area), reflects ``F_unpol`` into the
    mirror direction, and the exit direction is binned like the tracer bins it, averaged over
    ``n_azimuth`` incidence azimuths (the tracer's random azimuth; stratified, seeded).
    Dividing the tracer's image by this one isolates the heightfield's true shadowing-masking
    from its realised facet-normal distribution.  Returns ``(R, R)`` in sr^-1.
    """
    if start_fraction is None:
        start_fraction = TraceSetup.__dataclass_fields__["start_fraction"].default
    specs = heightfield_specs(scene)
    stack = LayerStack(specs[:1])
    itf = stack.interfaces[0]
    centre = itf.vertices[itf.faces].mean(axis=1)
    half = 0.5 * stack.size * start_fraction
    sel = (np.abs(centre[:, 0]) < half) & (np.abs(centre[:, 1]) < half)
    n = itf.face_normals[sel]
    t = math.radians(case.theta_deg)
    r = int(resolution)
    img = np.zeros(r * r)
    rng = np.random.default_rng(seed)
    offset = rng.uniform(0.0, 2.0 * np.pi / n_azimuth)
    for j in range(int(n_azimuth)):
        phi = offset + 2.0 * np.pi * j / n_azimuth
        ca, sa = math.cos(phi), math.sin(phi)
        d = np.array([math.sin(t) * ca, math.sin(t) * sa, -math.cos(t)])
        c = -(n @ d)
        wo = d[None, :] - 2.0 * (n @ d)[:, None] * n
        ok = (c > 0.0) & (wo[:, 2] > 0.0)
        f_s, f_p = fresnel_reflectance(np.clip(c[ok], 0.0, 1.0), case.n_complex)
        w = 0.5 * (f_s + f_p) * c[ok] / (n[ok, 2] * math.cos(t))
        wx = ca * wo[ok, 0] + sa * wo[ok, 1]  # undo the azimuth (canonical incidence from 180 deg)
        wy = -sa * wo[ok, 0] + ca * wo[ok, 1]
        pix = sensor_pixel(np.stack([wx, wy, wo[ok, 2]], axis=-1), r)
        img += np.bincount(pix, weights=w, minlength=r * r)
    return img.reshape(r, r) / (len(n) * n_azimuth * (2.0 / r) ** 2)


# ----------------------------------------------------------------------------- loading runs
def _pick(images_pol, order: str, wl_index: int):
    pol = images_pol[..., wl_index, :, 0]  # (2, R, R, 4): first column = unpolarised input
    if order == "single":
        return np.array(pol[0])
    if order == "multi":
        return np.array(pol[1])
    if order == "all":
        return np.array(pol[0] + pol[1])
    raise ValueError(f"order must be single, multi or all, got {order!r}")


def stokes_images_from_summary(summary: dict, wl_index: int = 0) -> dict:
    """``{"single"|"multi"|"all": (R, R, 4)}`` from an in-memory summary (``run_scene``'s return)."""
    pol = summary["_images"]["up"]["pol"]
    if pol is None:
        raise ValueError("the run has no polarised images (polarisation: unpolarised)")
    return {o: _pick(pol, o, wl_index) for o in ("single", "multi", "all")}


def stokes_images_from_run(run_dir, wl_index: int = 0):
    """``(summary, {"single"|"multi"|"all": (R, R, 4)})`` from a run directory (EXR channels)."""
    summary, channels = load_run(run_dir)
    wl = summary["wavelengths_nm"]
    images = {o: stokes_from_channels(channels, wl, "pol", o)[:, :, wl_index, :].astype(float)
              for o in ("single", "multi", "all")}
    return summary, images


def _load(run):
    if isinstance(run, dict):
        return run, stokes_images_from_summary(run)
    return stokes_images_from_run(run)


def _mesh_key(summary):
    m = summary.get("mesh") or {}
    return json.dumps({k: m.get(k) for k in ("size", "resolutions", "waves", "seeds")}, sort_keys=True)


def photon_noise_floor(groups, ref, mask) -> dict:
    """Noise floors of the metrics from photon noise alone.

    ``groups``: per mesh, the list of Stokes images of its runs (photon seeds); the final
    estimate is the mean over meshes of the per-mesh means.  The per-pixel variance of one run
    is estimated from the meshes that have >= 2 runs (pooled); returns ``{metric: floor}`` or
    ``{}`` when no mesh has two runs.
    """
    pooled_s0, pooled_ratio, dof = 0.0, {}, 0
    for runs in groups:
        if len(runs) < 2:
            continue
        st = np.stack(runs)[:, mask]
        pooled_s0 = pooled_s0 + st[..., 0].var(axis=0, ddof=1) * (len(runs) - 1)
        rat = [stokes_ratios(s) for s in st]
        for key in ("s1", "s2", "s3", "dolp"):
            v = _quiet(np.nanvar, np.stack([r[key] for r in rat]), axis=0, ddof=1) * (len(runs) - 1)
            pooled_ratio[key] = pooled_ratio.get(key, 0.0) + v
        dof += len(runs) - 1
    if dof == 0:
        return {}
    m = len(groups)
    # variance of the mean over meshes of per-mesh means: (1/m^2) sum_g var_run / n_g
    factor = sum(1.0 / len(g) for g in groups) / m**2
    ref_l = np.asarray(ref, float)[mask]
    out = {"rel_l2_s0": float(np.sqrt(np.sum(pooled_s0 / dof * factor)) / np.linalg.norm(ref_l[:, 0]))}
    for metric, comp in _RATIO_METRICS.items():
        key = "dolp" if comp is None else f"s{comp}"
        out[metric] = float(np.sqrt(_quiet(np.nanmean, pooled_ratio[key] / dof * factor)))
    return out


# ----------------------------------------------------------------------------- the comparison
DEFAULT_BANDS_DEG = (0, 30, 50, 60, 65, 70, 75, 80, 85, 90)


def compare_runs(case: ScatmechCase, runs, scenes=None, fraction: float = 0.05, n_sub: int = 3, rebin: int = 1,
                 bands_deg=DEFAULT_BANDS_DEG, n_azimuth: int = 64) -> dict:
    """Compare independent runs (run directories or in-memory summaries) of one case with SCATMECH.

    ``runs`` may use several meshes (surface realisations: different ``mesh.seed``) and several
    photon seeds per mesh.  The simulated image is the mean over meshes of the per-mesh mean
    images; metric errors (``se``, ``floor``) come from the scatter between meshes (photon noise
    and surface realisation together), and ``photon_floor`` from the scatter between photon
    seeds on the same mesh (present when some mesh has >= 2 runs).  ``scenes`` (optional, parallel
    to ``runs``: the :class:`simcore.scene.Scene` each run used) enables the heightfield's
    true-masking diagnostic (:func:`mesh_unshadowed_image`).

    Returns a JSON-serialisable dict: the case, the lobe metrics of the single-scattering channel
    against SCATMECH (``Shadowed_Facet_BRDF_Model``, Smith shadowing) with errors and pass/fail,
    the same against SCATMECH's unshadowed ``Facet_BRDF_Model`` and against the analytic
    height-correlated Beckmann-Smith model (for scale), the circular-polarisation statistics
    (``s3``) and the shadowing-by-exit-angle table.  The mean images are under ``"_images"``
    (not serialised by :func:`write_json`).
    """
    runs = _group_runs(case, runs, scenes, int(rebin))
    refs = _reference_images(case, runs.resolution, n_sub, runs.rebin, fraction)
    result = {
        "case": case.to_dict(),
        "runs": [{"seed": s["seed"], "photons": s["photons"], "hit": s["counters"]["hit"],
                  "R_single": s["energy"]["pol"]["R_single"][0], "R_multi": s["energy"]["pol"]["R_multi"][0],
                  "mesh_seeds": (s.get("mesh") or {}).get("seeds")} for s in runs.summaries],
        "n_meshes": len(runs.order),
        "grid": {"sensor_resolution": runs.resolution, "rebin": runs.rebin, "resolution": runs.resolution // runs.rebin,
                 "n_sub": n_sub, "lobe_fraction": fraction},
        "scatmech": scatmech_versions(),
    }
    result.update(_lobe_comparison(runs, refs))
    result["s3"] = _circular_polarisation(runs, refs.mask)
    mesh_imgs = _mesh_unshadowed_images(case, runs, n_azimuth)
    if mesh_imgs is not None:
        result["mesh_vs_beckmann_unshadowed"] = {
            "rel_l2_s0": [float(np.linalg.norm((mi - refs.unsh[..., 0])[refs.mask]) / np.linalg.norm(refs.unsh[..., 0][refs.mask]))
                          for mi in mesh_imgs]}
    result["shadowing"] = _shadowing(runs, refs, mesh_imgs, bands_deg)
    result["shadowing_reference"] = "own mesh (facet normals)" if mesh_imgs else "Beckmann D (SCATMECH Facet_BRDF_Model)"
    per_mesh = runs.per_mesh
    result["_images"] = {
        "single": np.mean(per_mesh["single"], axis=0), "multi": np.mean(per_mesh["multi"], axis=0),
        "all": np.mean(per_mesh["all"], axis=0), "scatmech": refs.ref, "unshadowed": refs.unsh, "mask": refs.mask,
        "analytic": refs.ana, "mesh_unshadowed": None if mesh_imgs is None else np.mean(mesh_imgs, axis=0),
    }
    result["_images_full"] = dict(runs.full_mean, scatmech=refs.ref_m[..., :, 0],
                                  analytic=refs.ana_m[..., :, 0])
    return result


class _RunGroups(NamedTuple):
    """The runs of one comparison grouped by mesh (:func:`_group_runs`)."""

    summaries: list  # the runs' summaries, in input order
    resolution: int  # sensor resolution R
    rebin: int  # pixel-block factor of the compared images
    groups: dict  # mesh key -> [(rebinned {order: (R/b, R/b, 4)}, scene | None)] per photon seed
    order: list  # mesh keys in first-seen order
    per_mesh: dict  # order ("single", "multi", "all") -> per-mesh mean rebinned images
    full_mean: dict  # order -> mean over meshes of the full-resolution images


class _ReferenceImages(NamedTuple):
    """The model images of one case on the comparison grid (:func:`_reference_images`)."""

    ref_m: np.ndarray  # SCATMECH shadowed facet Mueller BRDF (R, R, 4, 4), full resolution
    ana_m: np.ndarray  # height-correlated Beckmann-Smith Mueller BRDF (R, R, 4, 4)
    sep_m: np.ndarray  # separable Beckmann-Smith Mueller BRDF (R, R, 4, 4)
    ref: np.ndarray  # rebinned first Mueller column of ref_m (unpolarised input): (R/b, R/b, 4)
    unsh: np.ndarray  # the same of SCATMECH's unshadowed facet model
    ana: np.ndarray  # the same of ana_m
    mask: np.ndarray  # the lobe: cells where ref's s0 >= fraction of its maximum


def _group_runs(case: ScatmechCase, runs, scenes, b: int) -> _RunGroups:
    """Load the runs, check that they are independent runs of ``case``, group them by mesh."""
    loaded = [_load(r) for r in runs]
    scenes = list(scenes) if scenes is not None else [None] * len(loaded)
    if len(scenes) != len(loaded):
        raise ValueError("scenes must be parallel to runs")
    summaries = [s for s, _ in loaded]
    res = summaries[0]["sensor"]["resolution"]
    for s in summaries:
        if s["sensor"]["resolution"] != res or abs(s["theta_deg"] - case.theta_deg) > 1e-9:
            raise ValueError("runs differ in sensor resolution or incidence angle")
    keys = [(_mesh_key(s), s["seed"]) for s in summaries]
    if len(set(keys)) != len(keys):
        raise ValueError("two runs share both mesh and photon seed: they are not independent")
    groups: dict = {}
    full: dict = {}
    for (s, im), sc in zip(loaded, scenes):
        groups.setdefault(_mesh_key(s), []).append(({o: rebin_image(im[o], b) for o in im}, sc))
        full.setdefault(_mesh_key(s), []).append(im)
    order = list(groups)
    full_mean = {o: np.mean([np.mean([im[o] for im in full[k]], axis=0) for k in order], axis=0)
                 for o in ("single", "multi", "all")}
    if len(order) < 2 and all(len(groups[k]) < 2 for k in order):
        raise ValueError("need at least two independent runs")
    per_mesh = {o: [np.mean([im[o] for im, _ in groups[k]], axis=0) for k in order] for o in ("single", "multi", "all")}
    return _RunGroups(summaries, res, b, groups, order, per_mesh, full_mean)


def _reference_images(case: ScatmechCase, res: int, n_sub: int, b: int, fraction: float) -> _ReferenceImages:
    """SCATMECH's shadowed and unshadowed facet models and the analytic Beckmann-Smith models."""
    ref_m = reference_mueller_image(case, res, n_sub)
    unsh_m = reference_mueller_image(case, res, n_sub, shadowed=False)
    ana_m = analytic_mueller_image(case, res, n_sub, "height_correlated")
    sep_m = analytic_mueller_image(case, res, n_sub, "separable")
    ref = rebin_image(ref_m[..., :, 0], b)
    unsh = rebin_image(unsh_m[..., :, 0], b)
    ana = rebin_image(ana_m[..., :, 0], b)
    return _ReferenceImages(ref_m, ana_m, sep_m, ref, unsh, ana, lobe_mask(ref[..., 0], fraction))


def _independent(runs: _RunGroups, order: str) -> list:
    """The independent estimates of one scattering order: the per-mesh means, or with one mesh
    only the photon seeds' images."""
    if len(runs.order) >= 2:
        return runs.per_mesh[order]
    return [im[order] for im, _ in runs.groups[runs.order[0]]]


def _lobe_comparison(runs: _RunGroups, refs: _ReferenceImages) -> dict:
    """The lobe metrics of the single-scattering channel against each model, with pass/fail."""
    estimates = _independent(runs, "single")
    mask = refs.mask
    m = metrics_over_runs(estimates, refs.ref, mask)
    photon = photon_noise_floor([[im["single"] for im, _ in runs.groups[k]] for k in runs.order], refs.ref, mask)
    for metric in METRICS:
        m[metric]["photon_floor"] = photon.get(metric, float("nan"))
        v, f = m[metric]["value"], m[metric]["floor"]
        m[metric]["debiased"] = float(math.sqrt(max(v * v - f * f, 0.0)))
    out = {"single_vs_scatmech": m}
    out["pass"] = {k: bool(m[k]["value"] <= tol) for k, tol in TOLERANCES.items()}
    out["passed"] = all(out["pass"].values())
    out["single_vs_unshadowed"] = metrics_over_runs(estimates, refs.unsh, mask)
    out["single_vs_smith_height_correlated"] = metrics_over_runs(estimates, refs.ana, mask)
    out["scatmech_vs_smith_height_correlated"] = lobe_metrics(refs.ref, refs.ana, mask)
    # SCATMECH's own facet Mueller matrices with the height-correlated Smith G2 instead of
    # its shadow function: isolates the shadowing model from everything else
    unsh, ana = refs.unsh, refs.ana
    g2 = np.where(unsh[..., :1] > 0, ana[..., :1] / np.where(unsh[..., :1] > 0, unsh[..., :1], 1.0), 0.0)
    out["single_vs_scatmech_facet_x_g2hc"] = metrics_over_runs(estimates, unsh * g2, mask)
    return out


def _circular_polarisation(runs: _RunGroups, mask) -> dict:
    """``s3`` statistics: only multiple scattering produces circular polarisation from unpolarised light."""
    _, y, _, _ = pixel_directions(runs.resolution // runs.rebin)
    s3_all, s3_single, s3_multi = (_independent(runs, o) for o in ("all", "single", "multi"))
    s3 = s3_statistics({"all": s3_all, "multi": s3_multi, "single": s3_single}, mask, np.sign(y))
    s3["multi_energy_fraction_in_lobe"] = float(
        np.mean([mu[mask][:, 0].sum() / a[mask][:, 0].sum() for mu, a in zip(s3_multi, s3_all)]))
    return s3


def _mesh_unshadowed_images(case: ScatmechCase, runs: _RunGroups, n_azimuth: int):
    """Per mesh the unshadowed single-reflection image of its own facets (rebinned), or None
    when some run came without its scene."""
    if any(sc is None for k in runs.order for _, sc in runs.groups[k]):
        return None
    return [rebin_image(mesh_unshadowed_image(runs.groups[k][0][1], case, runs.resolution, n_azimuth), runs.rebin)
            for k in runs.order]


def _shadowing(runs: _RunGroups, refs: _ReferenceImages, mesh_imgs, bands_deg) -> dict:
    """Shadowing-masking by exit angle, over the lobe at 1 % of the unshadowed maximum."""
    x, y, inside, _ = pixel_directions(runs.resolution // runs.rebin)
    theta_o = np.degrees(np.arcsin(np.clip(np.hypot(x, y), 0.0, 1.0)))
    shade_mask = lobe_mask(refs.unsh[..., 0], 0.01) & inside
    models = {"scatmech_smith": refs.ref[..., 0]}
    models["smith_height_correlated"] = refs.ana[..., 0]
    models["smith_separable"] = rebin_image(refs.sep_m[..., 0, 0], runs.rebin)
    return shadowing_by_exit_angle([im[..., 0] for im in runs.per_mesh["single"]], mesh_imgs,
                                   models, refs.unsh[..., 0], theta_o, shade_mask, list(bands_deg))


def table_row(result: dict) -> dict:
    """One flat row of the comparison table from a :func:`compare_runs` result."""
    c = result["case"]
    m = result["single_vs_scatmech"]
    row = {
        "case": c["name"], "material": c["material"], "n": c["n"], "k": c["k"], "alpha": c["alpha"],
        "theta_i_deg": c["theta_deg"], "wavelength_nm": c["wavelength_nm"],
        "photons_per_run": result["runs"][0]["photons"], "runs": len(result["runs"]), "meshes": result["n_meshes"],
        "grid": result["grid"]["resolution"], "lobe_pixels": m["n_pixels"],
    }
    for k in METRICS:
        row[k] = m[k]["value"]
        row[f"{k}_se"] = m[k]["se"]
        row[f"{k}_floor"] = m[k]["floor"]
        row[f"{k}_photon_floor"] = m[k]["photon_floor"]
    row["rel_l2_s0_debiased"] = m["rel_l2_s0"]["debiased"]
    row["bias_s0"] = m["bias_s0"]["value"]
    for k in TOLERANCES:
        row[f"pass_{k}"] = result["pass"][k]
    row["pass"] = result["passed"]
    for key, col in (("single_vs_smith_height_correlated", "rel_l2_s0_vs_smith_hc"),
                     ("single_vs_scatmech_facet_x_g2hc", "rel_l2_s0_vs_scatmech_facet_x_g2hc"),
                     ("single_vs_unshadowed", "rel_l2_s0_vs_unshadowed")):
        if key in result:
            row[col] = result[key]["rel_l2_s0"]["value"]
            row[col + "_se"] = result[key]["rel_l2_s0"]["se"]
            row[col + "_floor"] = result[key]["rel_l2_s0"]["floor"]
    if "single_vs_scatmech_facet_x_g2hc" in result:
        alt = result["single_vs_scatmech_facet_x_g2hc"]
        row["pass_vs_scatmech_facet_x_g2hc"] = bool(all(alt[k]["value"] <= tol for k, tol in TOLERANCES.items()))
    if "scatmech_vs_smith_height_correlated" in result:
        row["rel_l2_s0_scatmech_vs_smith_hc"] = result["scatmech_vs_smith_height_correlated"]["rel_l2_s0"]
    for ch in ("all", "multi", "single"):
        s3 = result["s3"][ch]
        row[f"s3_{ch}_max_over_s0"] = s3["max_abs_s3_over_s0"]
        row[f"s3_{ch}_max_over_s0_se"] = s3["max_abs_s3_over_s0_se"]
        row[f"s3_{ch}_odd"] = s3["odd_s3_over_s0"]
        row[f"s3_{ch}_odd_se"] = s3["odd_s3_over_s0_se"]
    return row


def write_json(path, result: dict):
    """Write a :func:`compare_runs` result (without images) atomically."""
    io.write_json(path, {k: v for k, v in result.items() if not k.startswith("_")})
