"""The same brute-force job in Mitsuba 3: a photon tracer written with Mitsuba's Python API.

"What a user would pick instead" of simcore: the simcore scene's own heightfield meshes
(:func:`simcore.engine.heightfield_specs` and :class:`simcore.surfaces.stack.LayerStack`, same
vertices and faces) handed to Mitsuba, Mitsuba's smooth BSDFs on every facet (``dielectric``
with ``ext_ior`` / ``int_ior`` of the media above / below each interface, ``conductor`` for a
metal or mirror bottom), and one vectorised loop over all photons of a batch
(``dr.while_loop``): ``scene.ray_intersect``, ``bsdf.sample``, throughput times BSDF weight.

Conventions (those of simcore, see README "Frames and sign conventions"):

* World: z = mean surface normal; the incident beam propagates along
  ``(sin t, 0, -cos t)``; photons aim at uniform points of the central ``START_FRACTION`` of
  the patch (by edge length) from one height unit above the top interface.  On isotropic
  surfaces each photon arrives from a random azimuth and its exit direction is rotated back
  before binning, as simcore does (it averages the lobe over the patch's orientation).
* Photons are traced forwards, from the source (``TransportMode.Importance``): the BSDF
  weight then maps the Stokes vector of the light arriving along ``-si.wi`` to the light
  leaving along ``bs.wo`` (flux, no ``eta^2`` radiance scaling).  In the polarised variant
  it is a Mueller matrix relative to Mitsuba's implicit Stokes bases
  (``mi.mueller.stokes_basis``) of those two directions in the local frame;
  ``si.to_world_mueller(M, -si.wi, bs.wo)`` re-expresses it in the implicit bases of the
  world-space directions, so consecutive events share the basis of the ray between them and
  the throughput is the left product ``T <- M_world @ T``.  For unpolarised input the exit
  Stokes vector is ``T[:, 0]``; its intensity ``s0 = T[0, 0]`` does not depend on the final
  frame.  The non-polarised variant multiplies scalar weights instead.
* Mitsuba's spectral variants carry 4 random wavelengths per ray (uniform in
  ``WAVELENGTH_RANGE_NM``, stratified).  The sensor has one wavelength bin (``K = 1``): an
  exit deposits the mean of ``s0`` over its 4 wavelengths.  Exact for wavelength-independent
  scenes (sim01); a metal (simcore's optical constants, see :func:`_bsdf_dict`) then gives
  the average over the range, where simcore has one image per listed wavelength.
* Russian roulette and the bounce cap are simcore's: a photon whose largest ``s0`` falls
  below ``ROULETTE_WEIGHT`` survives with probability ``max(s0 / ROULETTE_WEIGHT,
  ROULETTE_MIN_SURVIVAL)`` (weight divided by it); ``max_interactions`` facet events at most.
* Sensor: simcore's top-down layout (:func:`simcore.sensor.pixel_directions`, binned with
  :func:`simcore.tracer.sensor_pixel`: ``x = sin t cos p``, ``y = sin t sin p`` of the exit
  direction, row 0 at ``y = +1``) and normalisation (:func:`simcore.sensor.brdf_images`):
  ``f = sum of s0 / (N_hit * (2/R)^2)``, the BRDF per steradian for unit incident flux.
* The patch is not wrapped periodically (Mitsuba has no such notion).  As in simcore's
  non-periodic mode, a photon whose ray meets no surface leaves the stack only if it reaches
  the stack's bounding plane (above the top interface in air, below the bottom one in a
  transmissive substrate) inside the patch; otherwise it is counted ``lost_sideways``.

Every launched photon ends in exactly one of ``TERMINAL``: ``missed`` (its first cast met no
surface; not part of ``N_hit``), ``sensor_up``, ``sensor_down`` (left through the bottom
interface), ``lost_sideways``, ``absorbed`` (Russian roulette), ``bounce_capped``, ``leaked``
(a zero BSDF weight: a metal met from inside, float round-off).

The Mitsuba LLVM backend needs ``libLLVM``; ``DRJIT_LIBLLVM_PATH`` is set (unless already set)
to the first of ``LLVM_CANDIDATES`` that exists, before Mitsuba is imported.

    python benchmarks/mitsuba_tracer.py [--resolution 512] [--photons 200000] [--gold]
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import dataclass, replace

import numpy as np

#: the target: raw photons/s of simcore (2 workers) over Mitsuba (2 threads) on sim01 at 65 deg
TARGET_MITSUBA_RATIO = 0.8
LLVM_CANDIDATES = tuple(
    path
    for version in (19, 20, 18, 17, 16, 15)
    for path in (f"/usr/lib/x86_64-linux-gnu/libLLVM-{version}.so", f"/usr/lib/aarch64-linux-gnu/libLLVM-{version}.so",
                 f"/usr/lib/llvm-{version}/lib/libLLVM.so")
)
for _candidate in LLVM_CANDIDATES:
    if os.path.exists(_candidate):
        os.environ.setdefault("DRJIT_LIBLLVM_PATH", _candidate)
        break

try:
    import drjit as dr
    import mitsuba as mi
except ImportError as _exc:  # the comparison reports itself as skipped
    dr = mi = None
    _IMPORT_ERROR = f"mitsuba not importable ({_exc})"
else:
    _IMPORT_ERROR = None

from simcore.analysis.difference import HEADLINE, analyse_images, rebin, significant_mask
from simcore.engine import RunOptions, heightfield_specs
from simcore.run import run_scene
from simcore.scene import Scene, load_scene
from simcore.sensor import pixel_directions
from simcore.surfaces.stack import LayerStack
from simcore.tracer import ROULETTE_MIN_SURVIVAL, ROULETTE_WEIGHT, sensor_pixel

HERE = os.path.dirname(os.path.abspath(__file__))
SCENES = os.path.join(HERE, "..", "configs", "scenes")

POLARISED_VARIANT = "llvm_ad_spectral_polarized"
UNPOLARISED_VARIANT = "llvm_ad_spectral"
START_FRACTION = 0.5  # as simcore.tracer.TraceSetup.start_fraction
WAVELENGTH_RANGE_NM = (380.0, 700.0)
SPECTRUM_GRID_NM = np.arange(WAVELENGTH_RANGE_NM[0], WAVELENGTH_RANGE_NM[1] + 1.0, 10.0)

TERMINAL = ("missed", "sensor_up", "sensor_down", "lost_sideways", "absorbed", "bounce_capped", "leaked")
_ALIVE = len(TERMINAL)  # status of a photon still being traced
_STATUS = {name: i for i, name in enumerate(TERMINAL)}


def mitsuba_unavailable() -> str | None:
    """Why the Mitsuba tracer cannot run here (None when both LLVM variants load)."""
    if _IMPORT_ERROR:
        return _IMPORT_ERROR
    for variant in (POLARISED_VARIANT, UNPOLARISED_VARIANT):
        try:
            mi.set_variant(variant)
            dr.eval(mi.Float(1.0) + 1.0)  # the LLVM backend initialises on first use
        except Exception as exc:  # noqa: BLE001 - any failure means "cannot run"
            return f"variant {variant} unavailable ({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})"
    return None


# ----------------------------------------------------------------------------- scene
def _spectrum(values) -> dict:
    """A Mitsuba spectrum tabulated on ``SPECTRUM_GRID_NM``."""
    return {"type": "irregular", "wavelengths": ", ".join(f"{w:g}" for w in SPECTRUM_GRID_NM),
            "values": ", ".join(f"{v:.6g}" for v in values)}


def _bsdf_dict(above_ior: float, layer) -> dict:
    """Mitsuba BSDF of the interface between a dielectric of index ``above_ior`` and ``layer``.

    Mitsuba's ``conductor`` takes its index relative to the medium outside, so a metal gets
    simcore's own optical constants (``Material.index``, e.g. McPeak gold) divided by
    ``above_ior``, tabulated on ``SPECTRUM_GRID_NM``.
    """
    material = layer.material
    if material.kind == "dielectric":
        return {"type": "dielectric", "ext_ior": float(above_ior), "int_ior": float(material.ior)}
    if material.kind == "mirror":
        return {"type": "conductor", "material": "none"}
    index = material.index(SPECTRUM_GRID_NM) / above_ior
    return {"type": "conductor", "eta": _spectrum(index.real), "k": _spectrum(index.imag)}


class MitsubaStack:
    """simcore's layer stack as Mitsuba scenes (one per variant, built on first use).

    Interface ``i`` carries the BSDF between medium ``i`` (above, the side its face normals
    point to: Mitsuba's exterior) and medium ``i + 1`` (below).  Faces keep simcore's
    counter-clockwise winding and no vertex normals are given, so Mitsuba shades every
    facet with its geometric (flat) normal, as simcore does.
    """

    def __init__(self, scene: Scene, stack: LayerStack):
        self.scene = scene
        self.stack = stack
        self.size = stack.size
        self.z_top = stack.interfaces[0].z_max
        self.z_bottom = stack.interfaces[-1].z_min
        self.n_interfaces = stack.n_interfaces
        self.transmissive_bottom = scene.layers[-1].material.transmissive
        self.random_azimuth = scene.isotropic  # simcore's plan: random azimuth per photon when isotropic
        self._scenes = {}
        self.build_s = {}

    def mitsuba_scene(self, variant: str):
        """The Mitsuba scene for ``variant`` (also makes ``variant`` the active one)."""
        mi.set_variant(variant)
        if variant not in self._scenes:
            t0 = time.perf_counter()
            shapes = {"type": "scene"}
            above = 1.0
            for i, (itf, layer) in enumerate(zip(self.stack.interfaces, self.scene.layers)):
                props = mi.Properties()
                props["bsdf"] = mi.load_dict(_bsdf_dict(above, layer))
                mesh = mi.Mesh(f"interface{i}", len(itf.vertices), len(itf.faces), props=props)
                params = mi.traverse(mesh)
                params["vertex_positions"] = mi.Float(np.ascontiguousarray(itf.vertices, np.float32).ravel())
                params["faces"] = mi.UInt32(np.ascontiguousarray(itf.faces, np.uint32).ravel())
                params.update()
                shapes[f"interface{i}"] = mesh
                if layer.material.kind == "dielectric":
                    above = layer.material.ior
            self._scenes[variant] = mi.load_dict(shapes)
            self.build_s[variant] = time.perf_counter() - t0
        return self._scenes[variant]


# ----------------------------------------------------------------------------- tracer
@dataclass
class MitsubaRun:
    """Result of :func:`trace`: BRDF image ``(R, R)`` (s0, all orders), counters, timing."""

    image: np.ndarray
    counters: dict
    albedo: float  # energy leaving upwards / N_hit (hemispherical reflectance)
    photons: int
    trace_s: float  # kernel time (JIT compilation excluded by a warm-up), binning included

    @property
    def n_hit(self) -> int:
        return self.counters["launched"] - self.counters["missed"]


def _edge_distance(o, d, half):
    """Ray parameter at which the ray ``o + t d`` leaves the square ``|x|, |y| <= half`` (>= 0)."""
    t = dr.inf
    for a in range(2):
        ta = dr.select(d[a] > 0, (half - o[a]) / d[a], dr.select(d[a] < 0, (-half - o[a]) / d[a], dr.inf))
        t = dr.minimum(t, dr.maximum(ta, 0.0))
    return t


def _trace_batch(ms: MitsubaStack, scene, polarised: bool, theta_deg: float, n: int, seed: int, first_index: int,
                 max_interactions: int, loop_mode: str):
    """One batch of ``n`` photons; returns ``(status, exit direction (3, n), exit s0 (n,))`` as numpy."""
    # per photon a PCG32 seeded from a TEA hash of (seed, global photon index), as Mitsuba's
    # independent sampler does; opaque scalars keep one compiled kernel for every batch
    v0, v1 = mi.sample_tea_32(dr.opaque(mi.UInt32, seed), dr.arange(mi.UInt32, n) + dr.opaque(mi.UInt32, first_index))
    rng = mi.PCG32(n, initstate=mi.UInt64(v0), initseq=mi.UInt64(v1))
    t = np.radians(theta_deg)
    half_start = 0.5 * ms.size * START_FRACTION
    z0 = ms.z_top + 1.0
    target = mi.Point3f((2.0 * rng.next_float32() - 1.0) * half_start, (2.0 * rng.next_float32() - 1.0) * half_start, 0.0)
    sin_phi, cos_phi = dr.sincos(2.0 * dr.pi * rng.next_float32()) if ms.random_azimuth else (mi.Float(0.0), mi.Float(1.0))
    d0 = mi.Vector3f(float(np.sin(t)) * cos_phi, float(np.sin(t)) * sin_phi, float(-np.cos(t)))
    u = rng.next_float32()
    lo, hi = WAVELENGTH_RANGE_NM
    strata = [u + 0.25 * k for k in range(4)]
    wavelengths = mi.UnpolarizedSpectrum(*[lo + (hi - lo) * dr.select(v >= 1.0, v - 1.0, v) for v in strata])
    ray = mi.Ray3f(target - d0 * (z0 / float(np.cos(t))), d0, 0.0, wavelengths)
    throughput = dr.identity(mi.Spectrum, n)  # Mueller identity (polarised), 1 (otherwise)
    medium = dr.zeros(mi.Int32, n)
    passes = dr.zeros(mi.UInt32, n)
    status = dr.full(mi.UInt32, _ALIVE, n)
    ctx = mi.BSDFContext(mi.TransportMode.Importance)
    half = 0.5 * ms.size
    sample2 = mi.Point2f(0.5, 0.5)  # unused by the smooth BSDFs
    code = {name: mi.UInt32(i) for name, i in _STATUS.items()}

    def s0_of(tp):
        return tp[0, 0] if polarised else tp

    def cond(ray, throughput, medium, passes, status, rng):
        return status == _ALIVE

    def body(ray, throughput, medium, passes, status, rng):
        active = status == _ALIVE
        si = scene.ray_intersect(ray, active)
        hit = active & si.is_valid()
        miss = active & ~si.is_valid()
        # ---- a miss: the photon leaves the stack, or the finite patch cannot vouch for it
        up = (medium == 0) & (ray.d.z > 0)
        down = (medium == ms.n_interfaces) & (ray.d.z < 0) & ms.transmissive_bottom
        t_exit = dr.select(up, dr.maximum((ms.z_top - ray.o.z) / ray.d.z, 0.0),
                           dr.select(down, dr.maximum((ms.z_bottom - ray.o.z) / ray.d.z, 0.0), dr.inf))
        leaves = t_exit <= _edge_distance(ray.o, ray.d, half)
        ended = dr.select(passes == 0, code["missed"],
                          dr.select(leaves & up, code["sensor_up"],
                                    dr.select(leaves & down, code["sensor_down"], code["lost_sideways"])))
        status = dr.select(miss, ended, status)
        # ---- a hit: one BSDF event
        bsdf = si.bsdf(ray)
        bs, weight = bsdf.sample(ctx, si, rng.next_float32(), sample2, hit)
        if polarised:
            weight = si.to_world_mueller(weight, -si.wi, bs.wo)
            throughput = dr.select(hit, weight @ throughput, throughput)
        else:
            throughput = dr.select(hit, weight * throughput, throughput)
        transmitted = mi.has_flag(bs.sampled_type, mi.BSDFFlags.Transmission)
        from_above = mi.Frame3f.cos_theta(si.wi) > 0
        medium = dr.select(hit & transmitted, medium + dr.select(from_above, 1, -1), medium)
        ray = dr.select(hit, si.spawn_ray(si.to_world(bs.wo)), ray)
        passes = dr.select(hit, passes + 1, passes)
        # ---- zero weight (leak), Russian roulette, bounce cap
        w = dr.max(s0_of(throughput), axis=0)
        status = dr.select(hit & (w <= 0), code["leaked"], status)
        q = dr.maximum(w / ROULETTE_WEIGHT, ROULETTE_MIN_SURVIVAL)
        low = hit & (w > 0) & (w < ROULETTE_WEIGHT)
        survive = rng.next_float32() < q
        status = dr.select(low & ~survive, code["absorbed"], status)
        throughput = dr.select(low & survive, throughput / q, throughput)
        status = dr.select((status == _ALIVE) & (passes >= max_interactions), code["bounce_capped"], status)
        return ray, throughput, medium, passes, status, rng

    state = dr.while_loop((ray, throughput, medium, passes, status, rng), cond, body, mode=loop_mode,
                          compress=True if loop_mode == "evaluated" else None, label="mitsuba_tracer")
    ray, throughput, _, _, status, _ = state
    s0 = dr.mean(s0_of(throughput), axis=0)  # K = 1: mean over the 4 wavelengths of the ray
    # exit direction in the canonical orientation (the launch azimuth undone)
    exit_d = mi.Vector3f(cos_phi * ray.d.x + sin_phi * ray.d.y, cos_phi * ray.d.y - sin_phi * ray.d.x, ray.d.z)
    dr.eval(status, exit_d, s0)
    return status.numpy(), exit_d.numpy(), s0.numpy()


def trace(ms: MitsubaStack, theta_deg: float, photons: int, polarised: bool = True, seed: int = 1,
          sensor_resolution: int = 256, batch: int = 1 << 20, max_interactions: int = 256,
          loop_mode: str = "symbolic") -> MitsubaRun:
    """Trace ``photons`` photons in batches of ``batch``; return the normalised sensor image.

    ``seed`` (< 2^32) and the global photon index seed every photon's random stream, so the
    result depends on the seed and photon count only (not on ``batch``).  ``loop_mode`` is
    ``dr.while_loop``'s mode: ``"symbolic"`` (one kernel per batch) or ``"evaluated"`` (one
    kernel per bounce, live photons compacted).  Call once with a few photons first to
    exclude JIT compilation from ``trace_s``.
    """
    scene = ms.mitsuba_scene(POLARISED_VARIANT if polarised else UNPOLARISED_VARIANT)
    r = sensor_resolution
    sums = np.zeros(r * r)
    counts = np.zeros(len(TERMINAL), np.int64)
    albedo_sum = 0.0
    t0 = time.perf_counter()
    for first in range(0, photons, batch):
        n = min(batch, photons - first)
        status, d, s0 = _trace_batch(ms, scene, polarised, theta_deg, n, seed, first, max_interactions, loop_mode)
        if (status == _ALIVE).any():
            raise RuntimeError("photon accounting broken: photons left the loop unfinished")
        counts += np.bincount(status, minlength=len(TERMINAL))[: len(TERMINAL)]
        up = status == _STATUS["sensor_up"]
        w = np.asarray(d[:, up].T, np.float64)
        sums += np.bincount(sensor_pixel(w, r), weights=s0[up], minlength=r * r)
        albedo_sum += float(s0[up].sum())
    trace_s = time.perf_counter() - t0
    counters = {"launched": int(photons), **{k: int(c) for k, c in zip(TERMINAL, counts)}}
    n_hit = max(counters["launched"] - counters["missed"], 1)
    image = sums.reshape(r, r) / (n_hit * (2.0 / r) ** 2)
    return MitsubaRun(image=image, counters=counters, albedo=albedo_sum / n_hit, photons=int(photons), trace_s=trace_s)


# ----------------------------------------------------------------------------- comparison
def load_case(name: str, resolution: int, sensor_resolution: int) -> Scene:
    """A scene of ``configs/scenes`` with every layer meshed at ``resolution``^2."""
    scene = load_scene(os.path.join(SCENES, f"{name}.yaml"))
    return replace(scene, mesh=replace(scene.mesh, resolution=(resolution,) * len(scene.layers)),
                   sensor=replace(scene.sensor, resolution=sensor_resolution))


def _simcore_s0(summary):
    """simcore's S0 BRDF images (R, R) of the first wavelength: (pol, nonpol), all orders."""
    up = summary["_images"]["up"]
    return up["pol"][:, :, :, 0, 0, 0].sum(axis=0), up["nonpol"][:, :, :, 0].sum(axis=0)


def _simcore_trace_s(summary):
    """simcore's tracing wall time without its one-off set-up (Embree build, kernel loading)."""
    return summary["timing"]["trace_s"] - summary["timing"]["setup_s"]


def _simcore_albedo(summary, mode, all_wavelengths=False):
    """simcore's hemispherical reflectance (first wavelength, or an array over all)."""
    e = summary["energy"][mode]
    r = np.asarray(e["R_single"]) + np.asarray(e["R_multi"])
    return r if all_wavelengths else float(r[0])


def _paired_floor(pol_halves, nonpol_halves, n_hit, grid, inside):
    """Headline paired noise floor (``noise_paired_adm`` at 5 %) and the merged grid images.

    ``pol_halves``/``nonpol_halves``: two independent (R, R) S0 images each (halves A, B);
    ``n_hit``: their photon counts.  Merged = N_hit-weighted mean, as simcore.analysis.merge.
    """
    w = np.asarray(n_hit, float) / np.sum(n_hit)
    cells = {m: np.stack([rebin(img[..., None], grid, inside)[0] for img in halves])
             for m, halves in (("pol", pol_halves), ("nonpol", nonpol_halves))}
    f_pol = w[0] * cells["pol"][0] + w[1] * cells["pol"][1]
    f_nonpol = w[0] * cells["nonpol"][0] + w[1] * cells["nonpol"][1]
    stats, _ = analyse_images(f_pol, f_nonpol, {"pol": cells["pol"], "nonpol": cells["nonpol"], "n_hit": np.asarray(n_hit, float)})
    return stats["thresholds"][f"{HEADLINE:g}"], f_pol[..., 0], f_nonpol[..., 0]


def _lobe_difference(a, b, mask):
    """Relative L1 difference of two grid images over ``mask``: sum |a - b| / sum b."""
    return float(np.abs(a - b)[mask].sum() / b[mask].sum())


def _warm_up(ms, theta_deg, polarised, sensor_resolution, batch, loop_mode):
    t0 = time.perf_counter()
    trace(ms, theta_deg, 4096, polarised, seed=0, sensor_resolution=sensor_resolution, batch=batch, loop_mode=loop_mode)
    return time.perf_counter() - t0


def _raw_speed_gold(resolution, photons, theta_deg, workers, sensor_resolution, batch, loop_mode):
    """Photons/s of both tracers on sim07 (gold under a 1.5 coat)."""
    scene = load_case("sim07", resolution, sensor_resolution)
    ms = MitsubaStack(scene, LayerStack(heightfield_specs(scene), thickness=scene.thickness))
    _warm_up(ms, theta_deg, True, sensor_resolution, batch, loop_mode)
    run = trace(ms, theta_deg, photons, True, seed=1, sensor_resolution=sensor_resolution, batch=batch, loop_mode=loop_mode)
    sc = run_scene(scene, RunOptions(theta_deg=theta_deg, photons=photons, seed=1, workers=workers))
    out = {"mitsuba_photons_per_s": photons / run.trace_s, "simcore_photons_per_s": photons / _simcore_trace_s(sc),
           "mitsuba_albedo": run.albedo, "simcore_albedo": float(np.mean(_simcore_albedo(sc, "pol", all_wavelengths=True)))}
    print(f"\n== mitsuba comparison (raw speed only): sim07 theta={theta_deg:g} mesh {resolution}^2 x {len(scene.layers)} layers, {photons} photons")
    print(f"  Mitsuba photons/s (polarised)     {out['mitsuba_photons_per_s']:12.0f}")
    print(f"  simcore photons/s (paired)        {out['simcore_photons_per_s']:12.0f}   "
          f"({workers} workers, {len(scene.wavelengths_nm)} wavelengths)")
    print(f"  simcore / Mitsuba photons/s       {out['simcore_photons_per_s'] / out['mitsuba_photons_per_s']:12.2f}   target >= {TARGET_MITSUBA_RATIO:g} (moonshot >= 1)")
    print(f"  albedo pol    simcore / Mitsuba   {out['simcore_albedo']:12.4f} / {out['mitsuba_albedo']:.4f}   "
          f"(mean of its wavelengths / over {WAVELENGTH_RANGE_NM[0]:g}-{WAVELENGTH_RANGE_NM[1]:g} nm)")
    return out


def mitsuba_comparison(resolution: int, photons: int, theta_deg: float = 65.0, workers: int = 2,
                       sensor_resolution: int = 256, grid: int = 32, gold: bool = False, batch: int = 1 << 20,
                       loop_mode: str = "symbolic", figure: str | None = None) -> dict:
    """simcore against the Mitsuba tracer on sim01 (1.5 coat over 2.4) at ``theta_deg``.

    Measured in one run, both tracers on the same ``resolution``^2 meshes:

    1. raw photons/s: the Mitsuba tracer (polarised variant; its two halves below) and one
       simcore run of ``photons`` photons (``workers`` workers, paired pol + nonpol);
    2. time to reach the same ADM noise floor: simcore's paired estimator (two independent
       runs of ``photons / 2`` = halves A, B) against two independent Mitsuba runs, polarised
       and non-polarised, each of ``photons`` photons split into halves A, B.  Both floors are
       the headline (5 %) ``noise_paired_adm`` of :func:`simcore.analysis.difference.analyse_images`
       on the ``grid``^2 analysis grid of a ``sensor_resolution``^2 sensor; floors scale as
       1/sqrt(N), so reaching simcore's floor F takes Mitsuba ``t (floor / F)^2``.

    Times are tracing wall times: simcore's ``timing.trace_s - timing.setup_s`` (its Embree
    build and kernel loading excluded, the worker pool included), the Mitsuba kernels' wall
    time (JIT compilation excluded by a warm-up, scene build excluded).
    Also checks the physics: hemispherical albedos and the lobe images of both tracers.
    ``gold`` adds the raw speed on sim07.  ``figure``: write a PNG of both lobes there.
    Returns a dict of the numbers (``{"skipped": reason}`` when Mitsuba cannot run).
    """
    scene = load_case("sim01", resolution, sensor_resolution)
    print(f"\n== mitsuba comparison: sim01 theta={theta_deg:g} mesh {resolution}^2 x {len(scene.layers)} layers, "
          f"{photons} photons, sensor {sensor_resolution}^2, grid {grid}^2")
    reason = mitsuba_unavailable()
    if reason:
        print(f"  skipped: {reason}")
        return {"skipped": reason}
    stack = LayerStack(heightfield_specs(scene), thickness=scene.thickness)
    ms = MitsubaStack(scene, stack)
    compile_s = {p: _warm_up(ms, theta_deg, p, sensor_resolution, batch, loop_mode) for p in (True, False)}
    half_n = [photons // 2, photons - photons // 2]
    # four independent runs (own seeds): polarised halves A, B and non-polarised halves A, B
    mitsuba = {p: [trace(ms, theta_deg, n, p, seed=1 + h + (0 if p else 2), sensor_resolution=sensor_resolution,
                         batch=batch, loop_mode=loop_mode) for h, n in enumerate(half_n)] for p in (True, False)}
    sc_full = run_scene(scene, RunOptions(theta_deg=theta_deg, photons=photons, seed=1, workers=workers))
    sc_halves = [run_scene(scene, RunOptions(theta_deg=theta_deg, photons=n, seed=2 + h, workers=workers))
                 for h, n in enumerate(half_n)]

    inside = pixel_directions(sensor_resolution)[2]
    mi_pol, mi_non = mitsuba[True], mitsuba[False]
    mi_floor, mi_f_pol, mi_f_non = _paired_floor([r.image for r in mi_pol], [r.image for r in mi_non],
                                                 [r.n_hit for r in mi_pol], grid, inside)
    sc_imgs = [_simcore_s0(s) for s in sc_halves]
    sc_floor, sc_f_pol, sc_f_non = _paired_floor([i[0] for i in sc_imgs], [i[1] for i in sc_imgs],
                                                 [s["counters"]["hit"] for s in sc_halves], grid, inside)
    t_mi = sum(r.trace_s for r in mi_pol + mi_non)
    t_sc = sum(_simcore_trace_s(s) for s in sc_halves)
    target = sc_floor["noise_paired_adm"]
    t_mi_at_target = t_mi * (mi_floor["noise_paired_adm"] / target) ** 2
    mi_rate = photons / sum(r.trace_s for r in mi_pol)
    sc_rate = photons / _simcore_trace_s(sc_full)
    start = sc_full["timing"]["setup_s"]

    lobe = significant_mask(sc_f_pol[..., None], HEADLINE, np.isfinite(sc_f_pol))
    sc_half_pol = [rebin(i[0][..., None], grid, inside)[0][..., 0] for i in sc_imgs]
    lost = sum(r.counters["lost_sideways"] for r in mi_pol + mi_non)
    launched = sum(r.counters["launched"] for r in mi_pol + mi_non)
    n_hit = {p: sum(r.n_hit for r in mitsuba[p]) for p in (True, False)}
    albedo = {p: sum(r.albedo * r.n_hit for r in mitsuba[p]) / n_hit[p] for p in (True, False)}
    out = {
        "resolution": resolution, "photons": photons, "theta_deg": theta_deg, "grid": grid,
        "sensor_resolution": sensor_resolution, "workers": workers, "loop_mode": loop_mode,
        "mitsuba_photons_per_s": mi_rate, "simcore_photons_per_s": sc_rate, "speed_ratio": sc_rate / mi_rate,
        "mitsuba_compile_s": compile_s[True] + compile_s[False], "mitsuba_scene_build_s": sum(ms.build_s.values()),
        "simcore_startup_s": start,
        "simcore_floor": target, "mitsuba_floor": mi_floor["noise_paired_adm"],
        "simcore_time_s": t_sc, "mitsuba_time_s": t_mi, "mitsuba_time_at_simcore_floor_s": t_mi_at_target,
        "time_ratio": t_mi_at_target / t_sc,
        "simcore_max_adm": sc_floor["max_adm"], "mitsuba_max_adm": mi_floor["max_adm"],
        "albedo": {"simcore_pol": _simcore_albedo(sc_full, "pol"), "simcore_nonpol": _simcore_albedo(sc_full, "nonpol"),
                   "mitsuba_pol": albedo[True], "mitsuba_nonpol": albedo[False]},
        "lobe_l1": {"mitsuba_vs_simcore_pol": _lobe_difference(mi_f_pol, sc_f_pol, lobe),
                    "mitsuba_vs_simcore_nonpol": _lobe_difference(mi_f_non, sc_f_non, lobe),
                    "noise_expected": _lobe_difference(sc_half_pol[0], sc_half_pol[1], lobe) / np.sqrt(2.0)},
        "lobe_cells": int(lobe.sum()),
        "mitsuba_lost_sideways_fraction": lost / launched,
        "mitsuba_counters": {k: sum(r.counters[k] for r in mi_pol + mi_non) for k in mi_pol[0].counters},
    }
    a, lobe_l1 = out["albedo"], out["lobe_l1"]
    print(f"  Mitsuba photons/s (polarised)     {mi_rate:12.0f}   (excluded: JIT compile {out['mitsuba_compile_s']:.1f} s, "
          f"scene build {out['mitsuba_scene_build_s']:.1f} s)")
    print(f"  simcore photons/s (paired)        {sc_rate:12.0f}   ({workers} workers; excluded: Embree build and kernel loading {start:.1f} s)")
    print(f"  simcore / Mitsuba photons/s       {out['speed_ratio']:12.2f}   target >= {TARGET_MITSUBA_RATIO:g} (moonshot >= 1)")
    print(f"  ADM noise floor (5 %), simcore    {target:12.4f}   in {t_sc:.2f} s (paired: pol + nonpol in one trace, halves A + B)")
    print(f"  ADM noise floor (5 %), Mitsuba    {out['mitsuba_floor']:12.4f}   in {t_mi:.2f} s (independent pol and nonpol runs, halves A + B)")
    print(f"  time to simcore's floor, simcore  {t_sc:12.2f} s")
    print(f"  time to simcore's floor, Mitsuba  {t_mi_at_target:12.2f} s")
    print(f"  Mitsuba / simcore time            {out['time_ratio']:12.2f}   target: simcore faster than Mitsuba (> 1)")
    print(f"  max ADM (5 %) simcore / Mitsuba   {out['simcore_max_adm']:12.4f} / {out['mitsuba_max_adm']:.4f}")
    print(f"  albedo pol    simcore / Mitsuba   {a['simcore_pol']:12.4f} / {a['mitsuba_pol']:.4f}")
    print(f"  albedo nonpol simcore / Mitsuba   {a['simcore_nonpol']:12.4f} / {a['mitsuba_nonpol']:.4f}")
    print(f"  lobe L1 difference pol / nonpol   {lobe_l1['mitsuba_vs_simcore_pol']:12.3f} / {lobe_l1['mitsuba_vs_simcore_nonpol']:.3f}"
          f"   (Mitsuba vs simcore over the 5 % lobe, {out['lobe_cells']} cells; noise alone ~{lobe_l1['noise_expected']:.3f})")
    print(f"  Mitsuba photons lost sideways     {out['mitsuba_lost_sideways_fraction']:12.2e}   (no periodic wrap)")
    if figure:
        _lobe_figure(figure, sc_f_pol, mi_f_pol, sc_f_non, mi_f_non, theta_deg)
    if gold:
        out["sim07"] = _raw_speed_gold(resolution, photons, theta_deg, workers, sensor_resolution, batch, loop_mode)
    return out


def _lobe_figure(path, sc_pol, mi_pol, sc_non, mi_non, theta_deg):
    """PNG: the polarised and non-polarised lobes of both tracers on the analysis grid (log scale)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    images = {"simcore pol": sc_pol, "Mitsuba pol": mi_pol, "simcore nonpol": sc_non, "Mitsuba nonpol": mi_non}
    top = np.nanmax(sc_pol)
    fig, axes = plt.subplots(1, 4, figsize=(13, 3.4))
    for ax, (title, img) in zip(axes, images.items()):
        shown = ax.imshow(np.log10(np.clip(img, top * 1e-4, None)), extent=(-1, 1, -1, 1), vmin=np.log10(top) - 4,
                          vmax=np.log10(top), cmap="magma")
        ax.set_title(title)
        ax.set_xlabel("x = sin t cos p")
    axes[0].set_ylabel("y = sin t sin p")
    fig.colorbar(shown, ax=axes, label="log10 BRDF [1/sr]")
    fig.suptitle(f"sim01 at {theta_deg:g} deg")
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--resolution", type=int, default=512, help="mesh vertices per edge (every layer)")
    ap.add_argument("--photons", type=int, default=200000)
    ap.add_argument("--theta", type=float, default=65.0)
    ap.add_argument("--workers", type=int, default=2, help="simcore workers")
    ap.add_argument("--sensor-resolution", type=int, default=256)
    ap.add_argument("--grid", type=int, default=32, help="analysis grid (divides the sensor resolution)")
    ap.add_argument("--batch", type=int, default=1 << 20, help="photons per Mitsuba kernel launch")
    ap.add_argument("--loop-mode", choices=("symbolic", "evaluated"), default="symbolic")
    ap.add_argument("--gold", action="store_true", help="also the raw speed on sim07 (gold under a 1.5 coat)")
    ap.add_argument("--figure", help="write a PNG of both tracers' lobes here")
    args = ap.parse_args()
    mitsuba_comparison(args.resolution, args.photons, args.theta, args.workers, args.sensor_resolution, args.grid,
                       args.gold, args.batch, args.loop_mode, args.figure)


if __name__ == "__main__":
    main()
