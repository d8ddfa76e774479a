"""Position-free polarised random walk through a stack of Smith microsurfaces (``--model smith``).

Each interface of the scene is a Smith microsurface with the layer's Beckmann roughness
``(alpha_x, alpha_y)`` and uncorrelated heights, walked as in Heitz, Hanika, d'Eon and
Dachsbacher, "Multiple-scattering microfacet BSDFs with the Smith model" (SIGGRAPH 2016):

* heights: the uniform height distribution on ``[-1, 1]`` (its CDF ``C1(h) = (h + 1)/2``; the
  walk does not depend on the choice, Heitz et al. sec. 4); a ray going up from height ``h``
  escapes the microsurface with probability ``G1 = C1(h)^Lambda(w)``, otherwise it meets it at
  ``C1^-1(C1(h) / (1 - U)^(1/Lambda))`` (:func:`sample_height`); a ray going down always meets
  it, at ``C1^-1(C1(h) (1 - U)^(1/(1 + Lambda(-w))))`` (``Lambda(w) = -1 - Lambda(-w)`` below the horizon);
* directions: the facet normal of a hit is drawn from the distribution of normals visible
  from the incoming direction, ``D_wi(m) = <wi, m> D(m) / A(wi)`` (:func:`sample_visible_normal`,
  the stretched form of the Beckmann slope distribution; any ``wi``, also below the horizon);
* the phase function: the Fresnel event on that facet is the heightfield tracer's own
  (:func:`simcore.tracer.facet_event`): the same Mueller matrices, s-p frames, sign conventions
  and the same paired estimator (reflect with the channel-averaged unpolarised reflectance
  ``p``, polarised states times ``M / p``, scalar weights times ``R / p``), all traced channels
  at once, the same Russian roulette and bounce cap.

A ray below an interface is walked in the point-reflected frame (``w -> -w``, ``h -> -h``:
the Beckmann slope distribution is even), as in the released code of Heitz et al.

Layers are coupled position-free (Guo, Hasan and Zhao, "Position-free Monte Carlo simulation
for arbitrary layered BSDFs", SIGGRAPH Asia 2018): a ray that escapes interface ``k`` downwards
enters interface ``k + 1`` from above (at height ``+inf``), one that escapes it upwards enters
interface ``k - 1`` from below, with no lateral position; it leaves the stack when it escapes
the top interface upwards or a transmissive bottom interface downwards.  The media between
interfaces are non-absorbing, as in the heightfield tracer (dielectric layers have real
indices).  An index-matched interface (the same index on both sides in every channel) is
passed without an event.

Exits are binned onto the sensors of the heightfield tracer (:func:`simcore.tracer._bin_exits`),
so a chunk yields the same :class:`~simcore.tracer.ChunkSums`.  Differences from the heightfield
tracer: no mesh, hence no surface realisation and no patch edge (nothing is ``missed``,
``lost_sideways`` or wrapped); heights of different interfaces are uncorrelated, and the
masking of every interface is Smith's (uncorrelated micro-surface heights and slopes), where
the heightfield has a finite correlation length.  See docs/smith_model.md.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from numba import njit

from . import tracer as tracer_module
from .kernel_cache import drop_stale
from .optics import fresnel as fresnel_module
from .optics import mueller as mueller_module
from .tracer import (
    COUNTERS, EXIT_DOWN, EXIT_UP, P_MIN, ROULETTE_MIN_SURVIVAL, ROULETTE_WEIGHT, T_ABSORBED, T_CAPPED, T_CASTS, T_DOWN,
    T_LEAKED, T_MAX_SEEN, T_MISMATCH, T_UP, N_TALLY, ChunkSums, TraceSetup, _NO_STATE, _NO_WEIGHT, _bin_exits, _Exits, _scale_row,
    dispersive_interfaces, event_scratch, facet_event, launch_beams, record_exits, record_tally, relative_indices, EVENT_LEAK,
    EVENT_OK,
)

_KERNEL_CACHE_CHECKED = False

#: height sentinels: above (C1 = 1) and below (C1 = 0) every microsurface of uniform heights on [-1, 1]
H_ABOVE = 2.0
H_BELOW = -2.0
_INV_SQRT_PI = 1.0 / math.sqrt(math.pi)


def check_kernel_cache():
    """Drop this module's cached kernels if a module they inline (the tracer's event, optics) changed."""
    global _KERNEL_CACHE_CHECKED
    if not _KERNEL_CACHE_CHECKED:
        drop_stale(__file__, tracer_module.__file__, mueller_module.__file__, fresnel_module.__file__)
        _KERNEL_CACHE_CHECKED = True


@dataclass(frozen=True)
class SmithStack:
    """The layer stack as the Smith walk sees it: per interface its Beckmann roughness (no mesh)."""

    #: ``(n_interfaces, 2)``: ``alpha_x, alpha_y`` of each interface, top first
    alphas: np.ndarray

    @classmethod
    def from_scene(cls, scene) -> "SmithStack":
        return cls(np.array([[layer.alpha_x, layer.alpha_y] for layer in scene.layers], dtype=np.float64))

    @property
    def n_interfaces(self) -> int:
        return len(self.alphas)


# ----------------------------------------------------------------------------- Smith statistics
@njit(cache=True, inline="always")
def projected_alpha(wx, wy, ax, ay):
    """Beckmann roughness seen along the azimuth of ``(wx, wy)`` (Heitz 2014, sec. 5.3)."""
    r2 = wx * wx + wy * wy
    if r2 <= 0.0:
        return math.sqrt(ax * ay)
    return math.sqrt((wx * wx * ax * ax + wy * wy * ay * ay) / r2)


@njit(cache=True, inline="always")
def beckmann_lambda(wx, wy, wz, ax, ay):
    """Smith ``Lambda`` of the Beckmann distribution for an upward direction (``wz > 0``)."""
    sin_t = math.sqrt(max(wx * wx + wy * wy, 0.0))
    if sin_t <= 0.0:
        return 0.0
    a = wz / (projected_alpha(wx, wy, ax, ay) * sin_t)  # cot(theta) / alpha
    if a < 1e-12:
        return np.inf
    return 0.5 * (math.erf(a) - 1.0) + 0.5 * _INV_SQRT_PI * math.exp(-a * a) / a


@njit(cache=True, inline="always")
def _c1(h):
    return min(1.0, max(0.0, 0.5 * (h + 1.0)))


@njit(cache=True, inline="always")
def _inv_c1(u):
    return min(1.0, max(-1.0, 2.0 * u - 1.0))


@njit(cache=True, inline="always")
def sample_height(wx, wy, wz, h, ax, ay, u):
    """Next height met by a ray from height ``h`` along ``w`` (in the frame where the
    microsurface lies below): ``(hit, new_height)``; ``hit`` False when it escapes upwards."""
    c = _c1(h)
    if wz < 0.0:  # always meets it: C1 of the hit = C1(h) V^(1 / (1 + Lambda(-w))), V uniform
        return True, _inv_c1(c * (1.0 - u) ** (1.0 / (1.0 + beckmann_lambda(wx, wy, -wz, ax, ay))))
    lam = beckmann_lambda(wx, wy, wz, ax, ay)
    if lam == np.inf:  # horizontal: meets the surface where it is (or escapes above it)
        return c < 1.0, _inv_c1(c)
    g1 = c ** lam  # probability of escaping
    if u > 1.0 - g1:
        return False, h
    return True, _inv_c1(c / (1.0 - u) ** (1.0 / lam))


@njit(cache=True, inline="always")
def _erfinv_approx(x):
    """Inverse error function to ~1e-7 relative (M. Giles, "Approximating the erfinv function",
    GPU Computing Gems, 2011, single-precision branch): a starting point only."""
    w = -math.log(max((1.0 - x) * (1.0 + x), 1e-300))
    if w < 5.0:
        w -= 2.5
        p = 2.81022636e-08
        p = 3.43273939e-07 + p * w
        p = -3.5233877e-06 + p * w
        p = -4.39150654e-06 + p * w
        p = 0.00021858087 + p * w
        p = -0.00125372503 + p * w
        p = -0.00417768164 + p * w
        p = 0.246640727 + p * w
        p = 1.50140941 + p * w
    else:
        w = math.sqrt(w) - 3.0
        p = -0.000200214257
        p = 0.000100950558 + p * w
        p = 0.00134934322 + p * w
        p = -0.00367342844 + p * w
        p = 0.00573950773 + p * w
        p = -0.0076224613 + p * w
        p = 0.00943887047 + p * w
        p = 1.00167406 + p * w
        p = 2.83297682 + p * w
    return p * x


@njit(cache=True, inline="always")
def _visible_slope_x(cos_t, sin_t, u):
    """Slope ``x`` of the unit-roughness Beckmann slopes visible from ``theta`` (the marginal of
    ``max(0, cos - x sin) exp(-x^2 - y^2)``, ``x < cot theta``) at CDF value ``u``.

    Safeguarded Newton iterations on the CDF in double precision (to 1e-12 of the projected
    area, or a step below 1e-13), from the approximate inverse of W. Jakob's Mitsuba renderer
    (``b = erf(cot) - (1 + erf(cot)) (1 - u)^fit(theta)`` in the erf domain), so that one or two
    steps usually suffice.  Returns NaN when no facet is visible."""
    cot = cos_t / sin_t if sin_t > 0.0 else np.inf
    # unnormalised CDF: F(x) = sin/(2 sqrt pi) exp(-x^2) + cos/2 erfc(-x); F(cot) = projected area
    erfc_cot = math.erfc(-cot)  # 1 + erf(cot)
    area = 0.5 * _INV_SQRT_PI * sin_t * math.exp(-cot * cot) + 0.5 * cos_t * erfc_cot
    if not area > 1e-300:
        return np.nan
    target = u * area
    lo, hi = min(cot, 0.0) - 8.0, min(cot, 8.0)  # F below lo, and above 8, is below 1e-27 of the area
    theta = math.atan2(sin_t, cos_t)
    fit = 1.0 + theta * (-0.876 + theta * (0.4265 - 0.0594 * theta))
    c = erfc_cot - 1.0
    x = _erfinv_approx(c - (1.0 + c) * (1.0 - u) ** fit)
    if not lo < x < hi:
        x = 0.5 * (lo + hi)
    for _ in range(100):
        e = math.exp(-x * x)
        f = 0.5 * _INV_SQRT_PI * sin_t * e + 0.5 * cos_t * math.erfc(-x) - target
        if abs(f) <= 1e-12 * area:
            return x
        if f > 0.0:
            hi = x
        else:
            lo = x
        df = _INV_SQRT_PI * e * (cos_t - sin_t * x)
        x_new = x - f / df if df > 0.0 else 0.5 * (lo + hi)
        if not lo < x_new < hi:
            x_new = 0.5 * (lo + hi)
        if abs(x_new - x) <= 1e-13 * (1.0 + abs(x)):
            return x_new
        x = x_new
    return x


@njit(cache=True, inline="always")
def sample_visible_normal(wix, wiy, wiz, ax, ay, u1, g2, out):
    """A facet normal ``out`` (``z > 0``) from the Beckmann normals visible from ``wi`` (unit,
    pointing away from the surface; any elevation): stretch ``wi`` to unit roughness, draw the
    visible slopes there (``x`` by CDF value ``u1``, ``y`` = ``g2 / sqrt 2`` for a standard
    normal ``g2``), rotate to ``wi``'s azimuth and unstretch.  Returns False when no facet is
    visible (``out`` is then the mean normal)."""
    sx, sy, sz = ax * wix, ay * wiy, wiz
    norm = math.sqrt(sx * sx + sy * sy + sz * sz)
    sx, sy, sz = sx / norm, sy / norm, sz / norm
    sin_t = math.sqrt(max(sx * sx + sy * sy, 0.0))
    y11 = g2 * math.sqrt(0.5)
    x11 = _visible_slope_x(sz, sin_t, u1)
    if sin_t > 0.0:
        cp, sp = sx / sin_t, sy / sin_t
    else:  # normal incidence: the visible slopes are rotation invariant
        cp, sp = 1.0, 0.0
    if x11 != x11:
        out[0], out[1], out[2] = 0.0, 0.0, 1.0
        return False
    slope_x = ax * (cp * x11 - sp * y11)
    slope_y = ay * (sp * x11 + cp * y11)
    norm = math.sqrt(slope_x * slope_x + slope_y * slope_y + 1.0)
    out[0], out[1], out[2] = -slope_x / norm, -slope_y / norm, 1.0 / norm
    return True


# ----------------------------------------------------------------------------- the walk
@njit(cache=True, nogil=True)
def walk_loop(rng, photons, surfaces, media, weights, settings, max_interactions, exits, tally):
    """Every photon of a chunk, one after the other, from launch to exit (in place on ``d``, ``ex``).

    The arguments are bundles (tuples), as :func:`~simcore.tracer.trace_loop` takes them:
    ``photons`` = ``(d, ex)``: the launch directions and frame axes; ``surfaces`` =
    ``(alphas, matched)``: :attr:`SmithStack.alphas`, and per interface whether it is
    index-matched in every channel (passed without an event); ``media`` =
    ``(relative_index, opaque, dispersive)``, ``weights`` = ``(pol, has_pol, nonpol, has_nonpol)``:
    as for :func:`~simcore.tracer.scatter_events`; ``settings`` = ``(s3_sign, p_min)``; ``exits`` =
    ``(exit_side, exit_d, exit_ex, exit_nint)``.  Per photon, the state is the interface ``j`` it is
    at, its side (``medium == j``: above, ``j + 1``: below), its height on that microsurface and
    its direction.  Per step: :func:`sample_height` (escape to the neighbouring interface, or out
    of the stack), :func:`sample_visible_normal`, :func:`~simcore.tracer.facet_event`, Russian
    roulette and the bounce cap, as in :func:`~simcore.tracer.trace_loop`.  Random numbers per
    event, in order: the height, the visible slope (a uniform and a standard normal), the event
    choice, and the roulette draw of a low-weight photon.  An exit is recorded by photon row
    (``exit_side``: ``EXIT_UP`` / ``EXIT_DOWN``, its direction, frame axis and interaction count);
    ``tally``: the counters of :func:`~simcore.tracer.trace_loop` (indices ``T_*``), added to.
    """
    d, ex = photons
    alphas, matched = surfaces
    relative_index, opaque, dispersive = media
    pol, has_pol, nonpol, has_nonpol = weights
    s3_sign, p_rule = settings
    exit_side, exit_d, exit_ex, exit_nint = exits
    n_if = alphas.shape[0]
    scratch = event_scratch(relative_index.shape[2])
    n_up = np.empty(3)
    new_d = np.empty(3)
    for row in range(d.shape[0]):
        j, medium, h = 0, 0, H_ABOVE
        nint, passes = 0, 0
        di, exi = d[row], ex[row]
        while True:
            above = medium == j
            if matched[j]:  # index matched: straight through, to the next interface
                hit = False
            else:
                ax, ay = alphas[j, 0], alphas[j, 1]
                u = rng.random()
                if above:
                    hit, h = sample_height(di[0], di[1], di[2], h, ax, ay, u)
                else:  # the point-reflected frame
                    hit, h_r = sample_height(-di[0], -di[1], -di[2], -h, ax, ay, u)
                    h = -h_r
            if not hit:  # escapes this interface on the side it travels to
                if di[2] > 0.0:
                    if j == 0:
                        exit_side[row] = EXIT_UP
                        tally[T_UP] += 1
                        break
                    j, medium, h = j - 1, j, H_BELOW
                else:
                    if j == n_if - 1:
                        exit_side[row] = EXIT_DOWN
                        tally[T_DOWN] += 1
                        break
                    j, medium, h = j + 1, j + 1, H_ABOVE
                continue
            # ---- a visible facet, and the Fresnel event on it
            u1, g2 = rng.random(), rng.standard_normal()
            # the normal visible from wi = -d above, or from the point-reflected wi = d below (the
            # normal facing the photon is then -n_up): in both cases the facet's upward normal
            flip = 1.0 if above else -1.0
            sample_visible_normal(-flip * di[0], -flip * di[1], -flip * di[2], ax, ay, u1, g2, n_up)
            tally[T_CASTS] += 1
            status, w_max, medium, side, interacts = facet_event(di, exi, n_up, j, medium, row, media, weights,
                                                                 rng.random(), s3_sign, p_rule, scratch, new_d)
            passes += 1
            tally[T_MAX_SEEN] = max(tally[T_MAX_SEEN], passes)
            if status == EVENT_LEAK:
                tally[T_LEAKED] += 1
                break
            if status != EVENT_OK:
                tally[T_MISMATCH] += 1
            for q in range(3):
                di[q] = new_d[q]
            if interacts:
                nint += 1
            if w_max < ROULETTE_WEIGHT:
                q_survive = max(w_max / ROULETTE_WEIGHT, ROULETTE_MIN_SURVIVAL)
                if rng.random() < q_survive:
                    _scale_row(pol, has_pol, nonpol, has_nonpol, row, 1.0 / q_survive)
                else:
                    tally[T_ABSORBED] += 1
                    break
            if passes >= max_interactions:
                tally[T_CAPPED] += 1
                break
        exit_nint[row] = nint
        for q in range(3):
            exit_d[row, q], exit_ex[row, q] = di[q], exi[q]


def warm_up(setup: TraceSetup, stack: SmithStack):
    """Load the compiled kernels (a few photons, results discarded)."""
    trace_chunk(setup, stack, 64, np.random.default_rng(0))


@dataclass
class Walks:
    """The photons of one :func:`walk`, per launch row: how each ended and what it carries."""

    exit_side: np.ndarray  # (n,) EXIT_UP, EXIT_DOWN, or 0 (absorbed, capped)
    exit_nint: np.ndarray  # (n,) interactions (scattering order; index-matched passages excluded)
    exit_d: np.ndarray  # (n, 3) final direction
    exit_ex: np.ndarray  # (n, 3) final frame axis
    pol: np.ndarray | None  # (n, K, 4, m) polarised states (the tracer's per-thread scratch)
    nonpol: np.ndarray | None  # (n, K) non-polarised weights (likewise)
    ca: np.ndarray  # (n,) cosine and sine of each launch azimuth
    sa: np.ndarray
    tally: np.ndarray  # the counters of walk_loop (indices T_*)


def walk(setup: TraceSetup, stack: SmithStack, n: int, rng) -> Walks:
    """Launch ``n`` photons as the heightfield tracer does (:func:`~simcore.tracer.launch_beams`)
    and walk them (:func:`walk_loop`); the weight arrays are reused by the next call in the thread."""
    check_kernel_cache()
    d, ex, ca, sa, pol, nonpol = launch_beams(setup, n, rng)
    media = setup.media_index
    matched = np.all(media[:-1] == media[1:], axis=1)
    w = Walks(exit_side=np.zeros(n, np.int8), exit_nint=np.zeros(n, np.int64), exit_d=np.zeros((n, 3)),
              exit_ex=np.zeros((n, 3)), pol=pol, nonpol=nonpol, ca=ca, sa=sa, tally=np.zeros(N_TALLY, np.int64))
    weights = (_NO_STATE if pol is None else pol, pol is not None, _NO_WEIGHT if nonpol is None else nonpol, nonpol is not None)
    walk_loop(rng, (d, ex), (stack.alphas, matched), (relative_indices(media), setup.opaque, dispersive_interfaces(media)),
              weights, (mueller_module.STOKES_S3_SIGN, (P_MIN, float(setup.event_mixture))), setup.max_interactions,
              (w.exit_side, w.exit_d, w.exit_ex, w.exit_nint), w.tally)
    return w


def trace_chunk(setup: TraceSetup, stack: SmithStack, n: int, rng, into: ChunkSums | None = None) -> ChunkSums:
    """Walk ``n`` photons; add their sums (sensors, energy, counters, timings) to ``into`` (a new
    :class:`~simcore.tracer.ChunkSums` when None) and return it.  ``casts`` counts facet events."""
    t_start = time.perf_counter()
    out = into if into is not None else ChunkSums()
    counters = {key: 0 for key in COUNTERS}
    counters["launched"] = n
    w = walk(setup, stack, n, rng)
    record_tally(setup, w.tally, counters, out)
    exits = _Exits()
    record_exits(exits, w.exit_side, np.zeros(n, np.int64), w.exit_d, w.exit_ex, w.exit_nint, w.ca, w.sa)
    counters["hit"] = n - counters["missed"]
    for key in COUNTERS:
        out.counters[key] += counters[key]
    _bin_exits(setup, exits, out, setup.n_channels, w.pol, w.nonpol)
    out.trace_s += time.perf_counter() - t_start
    return out


# ----------------------------------------------------------------------------- for validation
def stack_walks(etas, alphas, theta_deg: float, n: int, seed: int, random_azimuth: bool = True,
                max_interactions: int = 256, channels: int = 1) -> Walks:
    """:func:`walk` of ``n`` photons (polarised Stokes and non-polarised, unpolarised input) on
    the stack of vacuum over the media ``etas`` (one complex index per medium, top first; the
    bottom one opaque when it absorbs) with Beckmann roughness ``alphas`` (a number or
    ``(alpha_x, alpha_y)`` per interface), every channel alike; seeded with ``seed``."""
    media = np.array([[1.0 + 0j] * channels] + [[complex(e)] * channels for e in etas])
    opaque = np.array([False] * (len(etas) - 1) + [complex(etas[-1]).imag != 0.0])
    setup = TraceSetup(theta_deg=theta_deg, n_channels=channels, media_index=media, opaque=opaque, pol_columns=1,
                       nonpol=True, random_azimuth=random_azimuth, lower_sensor=True, sensor_resolution=16,
                       max_interactions=max_interactions)
    stack = SmithStack(np.array([a if isinstance(a, tuple) else (a, a) for a in alphas], float))
    return walk(setup, stack, n, np.random.default_rng(seed))


def exit_fraction(w: Walks, side: int, orders, mode: str = "nonpol") -> tuple[float, float]:
    """Mean and standard error over the photons of ``w`` of the weight (channel 0; ``mode``
    "nonpol" or "pol" for ``s0``) that left on ``side`` (EXIT_UP, EXIT_DOWN) after a number of
    events in ``orders`` (3 stands for 3 or more)."""
    weight = w.nonpol[:, 0] if mode == "nonpol" else w.pol[:, 0, 0, 0]
    sel = (w.exit_side == side) & np.isin(np.minimum(w.exit_nint, 3), orders)
    x = np.where(sel, weight, 0.0)
    return float(x.mean()), float(x.std(ddof=1) / math.sqrt(len(x)))
