"""Wavefront photon tracer through a layer stack (paper §3.3).

Photons are traced in batches: every step casts all live photons with one Embree scene of
all interfaces, then applies one scattering event to every photon that hit.  The whole loop
runs in one compiled kernel (:func:`trace_loop`) that casts through Embree's C API
(:mod:`simcore.embree_c`) without the GIL; the reference loop (``CAST_BACKEND = "embreex"``)
runs the same steps in Python over numpy arrays with embreex's ``run``, and both give
bit-identical results.

Estimator.  At a hit the photon reflects with probability ``p`` = the unpolarised Fresnel
reflectance averaged over the traced wavelength channels, ``R``, optionally mixed with 1/2
(``p = (1 - beta) R + beta / 2``, the defensive mixture ``TraceSetup.event_mixture = beta``,
which samples the rare branch of a near-0 or near-1 reflectance more often at a bounded weight
``<= 1 / (1 - beta)``), and clamped to ``[P_MIN, 1 - P_MIN]`` unless it is exactly 0 or 1: index
matching, total internal reflection, opaque conductors.  ``p`` depends neither on the polarisation state nor on the
channel, so one geometric path carries at once

* the polarised state (Stokes vector, or the full Mueller matrix) per channel, multiplied by
  ``M / p`` or ``M / (1 - p)`` (Fresnel Mueller matrix of the sampled event), and
* the non-polarised scalar intensity per channel, multiplied by ``R / p`` or ``T / (1 - p)``
  with ``R = (F_s + F_p)/2``.

Both are unbiased for their own model, and their difference (the quantity of the paper)
has far less noise than two independent runs.  Photons whose largest weight falls below
``ROULETTE_WEIGHT`` play Russian roulette (unbiased); the killed ones are counted as
``absorbed``.

Every launched photon ends in exactly one counter: ``missed`` (its first cast met no
surface), ``sensor_up``, ``sensor_down`` / ``discarded_down`` (left below the bottom
interface), ``lost_sideways`` (left the patch laterally, or left the stack at a place the
finite patch cannot vouch for), ``absorbed``, ``bounce_capped`` and ``leaked`` (a float32
round-off let the photon reach the far side of an opaque interface; expected to be 0).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import numpy as np

from numba import njit

from . import embree_c
from .frames import incident_direction, xy_axis
from .kernel_cache import drop_stale
from .optics import fresnel as fresnel_module
from .optics import mueller as mueller_module
from .optics.fresnel import reflect_scalar, refract_scalar
from .optics.mueller import (
    apply_event_scalar,
    frame_rotation,
    frame_rotation_scalar,
    mueller_refract_scalar,
    mueller_reflect_scalar,
    plane_of_incidence_axis_scalar,
    rotate_stokes_scalar,
)

_KERNEL_CACHE_CHECKED = False


def check_kernel_cache():
    """Drop this module's cached kernels if a module they inline (optics, Embree casts) has changed.

    Numba loads a cached kernel at its first call, not at import, so checking once per process
    before the first trace suffices; importing this module touches no file.
    """
    global _KERNEL_CACHE_CHECKED
    if not _KERNEL_CACHE_CHECKED:
        drop_stale(__file__, mueller_module.__file__, fresnel_module.__file__, embree_c.__file__)
        _KERNEL_CACHE_CHECKED = True


P_MIN = 0.02
ROULETTE_WEIGHT = 1e-2
ROULETTE_MIN_SURVIVAL = 0.05
COUNTERS = ("launched", "hit", "missed", "sensor_up", "sensor_down", "discarded_down", "lost_sideways", "absorbed", "bounce_capped", "leaked")
TERMINAL = ("missed", "sensor_up", "sensor_down", "discarded_down", "lost_sideways", "absorbed", "bounce_capped", "leaked")


@dataclass
class TraceSetup:
    """Everything a chunk needs besides the geometry (plain data: picklable)."""

    theta_deg: float
    n_channels: int  # traced wavelength channels (1 when nothing depends on wavelength)
    media_index: np.ndarray  # (n_interfaces + 1, n_channels) complex index of each medium
    opaque: np.ndarray  # (n_interfaces,) bool: the medium below cannot be entered
    pol_columns: int  # 0: no polarised state, 1: Stokes vector, 4: Mueller matrix
    nonpol: bool  # carry the non-polarised scalar intensity
    random_azimuth: bool
    lower_sensor: bool
    sensor_resolution: int
    max_interactions: int = 256
    start_fraction: float = 0.5  # photons aim at the central start_fraction of the patch
    #: input Stokes vector of a Stokes run (in the incident beam's xyxy frame); None = unpolarised
    input_stokes: tuple | None = None
    #: extra detectors of upward exits: objects with ``name`` and ``bin(w, e_x, pol, order)``
    #: returning ``{key: array}`` sums (added into ``ChunkSums.pol``); ``w``, ``e_x`` are in the
    #: canonical orientation (azimuth randomisation undone), ``order`` 0 single / 1 multiple
    exit_detectors: tuple = ()
    #: defensive mixture of the event choice: ``p = (1 - beta) R + beta / 2``, beta in [0, 1)
    #: (0: ``p = R``, the module docstring)
    event_mixture: float = 0.0


@dataclass
class ChunkSums:
    """Accumulated results of one or more chunks; additive in :meth:`add`."""

    counters: dict = field(default_factory=lambda: {k: 0 for k in COUNTERS})
    # side ("up"/"down") -> (2 orders, R, R, K, 4, m) polarised sums and (2, R, R, K) scalar sums
    pol: dict = field(default_factory=dict)
    nonpol: dict = field(default_factory=dict)
    # energy sums over exits: [side][mode] -> (2 orders, K)
    energy: dict = field(default_factory=dict)
    casts: int = 0
    cast_s: float = 0.0
    trace_s: float = 0.0  # summed over chunks (per process: CPU-seconds of tracing)
    setup_s: float = 0.0  # Embree build and kernel loading before the chunks
    #: tracing time by phase (seconds, summed over chunks): the compiled loop's :data:`PHASES`,
    #: ``launch`` (start states) and ``bin`` (exits into the sensors)
    phase_s: dict = field(default_factory=dict)
    side_mismatch: int = 0
    max_interactions_seen: int = 0
    wraps: int = 0

    def add(self, other: "ChunkSums"):
        for k in COUNTERS:
            self.counters[k] += other.counters[k]
        for store in ("pol", "nonpol", "energy"):
            mine, theirs = getattr(self, store), getattr(other, store)
            for key, val in theirs.items():
                if isinstance(val, SparseRows):
                    if key in mine:
                        val.add_into(mine[key])
                    else:
                        mine[key] = val.to_dense()
                elif key in mine:
                    mine[key] += val  # in place: large fresh arrays are costly to fault in
                else:
                    mine[key] = val.copy()
        self.casts += other.casts
        self.cast_s += other.cast_s
        for name, seconds in other.phase_s.items():
            self.phase_s[name] = self.phase_s.get(name, 0.0) + seconds
        self.trace_s += other.trace_s
        self.side_mismatch += other.side_mismatch
        self.wraps += other.wraps
        self.max_interactions_seen = max(self.max_interactions_seen, other.max_interactions_seen)

    def __getstate__(self):
        """Pickled (from a worker to the parent) with sensor images as their non-zero pixels."""
        state = self.__dict__.copy()
        for store in ("pol", "nonpol"):
            state[store] = {key: SparseRows.of(val) if val.ndim >= 3 else val for key, val in state[store].items()}
        return state

    def reset(self):
        """Zero every sum, keeping the arrays (for reuse as the next accumulator)."""
        self.counters = {k: 0 for k in COUNTERS}
        for store in (self.pol, self.nonpol, self.energy):
            for val in store.values():
                val.fill(0.0)
        self.casts, self.cast_s, self.trace_s, self.side_mismatch, self.wraps = 0, 0.0, 0.0, 0, 0
        self.phase_s = {}
        self.max_interactions_seen = 0


class SparseRows:
    """An image ``(a, b, c, ...)`` as its non-zero rows over the first three axes (order, row,
    column of a sensor): adding it to a dense image is exact (the omitted rows are zeros)."""

    def __init__(self, shape, rows, values):
        self.shape, self.rows, self.values = shape, rows, values

    @classmethod
    def of(cls, dense):
        flat = dense.reshape(dense.shape[0] * dense.shape[1] * dense.shape[2], -1)
        rows = np.flatnonzero(np.any(flat != 0.0, axis=1))
        return cls(dense.shape, rows, flat[rows])

    def add_into(self, dense):
        dense.reshape(-1, self.values.shape[1])[self.rows] += self.values

    def to_dense(self):
        dense = np.zeros(self.shape)
        self.add_into(dense)
        return dense


def _rotate_z(v, c, s):
    """Rotate vectors ``v`` (n, 3) about z by the angle with cosine ``c`` and sine ``s``."""
    out = v.copy()
    out[:, 0] = c * v[:, 0] - s * v[:, 1]
    out[:, 1] = s * v[:, 0] + c * v[:, 1]
    return out


class Photons:
    """Structure-of-arrays geometric state of the live photons of a chunk.

    ``id`` indexes the chunk's weight arrays (polarised state, scalar weights), which stay in
    place while the live set is compacted: only these small per-photon arrays are moved.
    """

    def __init__(self, **arrays):
        self.__dict__.update(arrays)

    def take(self, idx):
        return Photons(**{k: (v[idx] if isinstance(v, np.ndarray) else v) for k, v in self.__dict__.items()})

    def __len__(self):
        return len(self.pos)


_SCRATCH = threading.local()  # per thread: threads may trace chunks side by side


def _scratch(name, shape):
    """A per-thread array of ``shape`` reused by every chunk (fresh large arrays are slow to
    fault in): the leading rows of a buffer at least that long.  A chunk's weights live in it
    until its exits are binned."""
    buffers = _SCRATCH.__dict__
    buf = buffers.get(name)
    if buf is None or buf.shape[1:] != shape[1:] or len(buf) < shape[0]:
        buf = buffers[name] = np.empty(shape)
    return buf[: shape[0]]


def launch_beams(setup: TraceSetup, n: int, rng):
    """The chunk's incident directions, frame axes and weights (any random azimuth drawn from
    ``rng``): ``(d, ex, ca, sa, pol (n, K, 4, m) | None, nonpol (n, K) | None)``, ``ca, sa`` the
    cosine and sine of each photon's azimuth rotation."""
    d0 = incident_direction(setup.theta_deg)
    ex0 = xy_axis(d0)
    d = np.broadcast_to(d0, (n, 3)).copy()
    ex = np.broadcast_to(ex0, (n, 3)).copy()
    if setup.random_azimuth:
        phi = rng.uniform(0.0, 2.0 * np.pi, n)
        ca, sa = np.cos(phi), np.sin(phi)
        d, ex = _rotate_z(d, ca, sa), _rotate_z(ex, ca, sa)
    else:
        ca, sa = np.ones(n), np.zeros(n)
    k = setup.n_channels
    pol = None
    if setup.pol_columns:
        m = setup.pol_columns
        pol = _scratch("pol", (n, k, 4, m))
        pol.fill(0.0)
        if m == 1:
            pol[:, :, :, 0] = np.asarray(setup.input_stokes or (1.0, 0.0, 0.0, 0.0))[None, None, :]
        else:
            pol[:, :, np.arange(4), np.arange(4)] = 1.0  # identity: response to every input
    nonpol = None
    if setup.nonpol:
        nonpol = _scratch("nonpol", (n, k))
        nonpol.fill(1.0)
    return d, ex, ca, sa, pol, nonpol


def _launch(setup: TraceSetup, stack, n: int, rng):
    """The chunk's photons above the stack, and their weights ``(pol (n, K, 4, m) | None, nonpol (n, K) | None)``."""
    d, ex, ca, sa, pol, nonpol = launch_beams(setup, n, rng)
    half = 0.5 * stack.size * setup.start_fraction
    target = np.column_stack([rng.uniform(-half, half, n), rng.uniform(-half, half, n), np.zeros(n)])
    z0 = stack.interfaces[0].z_max + 1.0
    pos = target - d * (z0 / -d[:, 2:3])
    if stack.periodic:  # start above the patch itself: the tiled surface is infinite
        pos[:, :2] = (pos[:, :2] + 0.5 * stack.size) % stack.size - 0.5 * stack.size
    photons = Photons(
        pos=pos, d=d, ex=ex, medium=np.zeros(n, np.int64), nint=np.zeros(n, np.int64), passes=np.zeros(n, np.int64),
        wraps=np.zeros(n, np.int64), ca=ca, sa=sa, id=np.arange(n),
    )
    return photons, pol, nonpol


_NO_STATE = np.zeros((1, 1, 4, 1))
_NO_WEIGHT = np.zeros((1, 1))


EVENT_OK, EVENT_SIDE_MISMATCH, EVENT_LEAK = 0, 1, 2


@njit(cache=True)
def relative_indices(media_index):
    """``eta[j, 0, k] = n_{j+1} / n_j`` (interface ``j`` hit from above) and ``eta[j, 1, k] =
    n_j / n_{j+1}`` (from below) of channel ``k``, from the media's complex indices
    ``(n_interfaces + 1, K)``: computed once per chunk instead of once per event (the same
    complex divisions, so the same values)."""
    n_if, k_channels = media_index.shape[0] - 1, media_index.shape[1]
    eta = np.empty((n_if, 2, k_channels), np.complex128)
    for j in range(n_if):
        for k in range(k_channels):
            eta[j, 0, k] = media_index[j + 1, k] / media_index[j, k]
            eta[j, 1, k] = media_index[j, k] / media_index[j + 1, k]
    return eta


@njit(cache=True)
def scatter_events(hits, photons, geometry, media, weights, u, settings, outputs):
    """The hot path: one facet event for each hit photon (arrays updated in place).

    The arguments are bundles (tuples, as numba passes them):

    * ``hits = (active, iface, prim, bary)``: this step's Embree hits: which photons had an
      event (``active``; the others wrapped across the patch edge), the interface, triangle and
      barycentrics of each;
    * ``photons = (ids, pos, d, ex, medium, nint)``: the photon state, one row per photon
      (``ids``: row in the weight arrays, start point, direction, frame axis, the medium it is
      in, interaction count);
    * ``geometry``: the stack's packed ``(vertices, faces, face_normals, face_offsets,
      vertex_offsets)``;
    * ``media = (eta, opaque, dispersive)``: the :func:`relative_indices` ``(n_interfaces, 2, K)``
      of each interface hit from above and from below, and per interface whether the medium
      below cannot be entered and whether it depends on the channel;
    * ``weights = (pol, has_pol, nonpol, has_nonpol)``: the polarised states ``(rows, K, 4, m)``
      and the non-polarised scalar weights ``(rows, K)``, each with its flag;
    * ``u``: one uniform random number per photon (the event choice);
    * ``settings = (s3_sign, p_rule, eps)``: the Stokes s3 sign convention, the reflection
      probability's ``p_rule = (p_min, beta)`` (its clamp and its mixture with 1/2, see
      :func:`facet_event`), the start-point offset from the surface;
    * ``outputs = (new_d, new_pos, status, max_weight)``: written per photon.

    Per photon: the hit point from the barycentrics on its triangle (exactly on the triangle,
    in float64); the side of the hit (the facet's upward normal ``n_up`` against ``d``) decides
    the two media and the relative index ``eta = n2/n1`` per channel; Fresnel reflection
    coefficients for every channel (once when the interface is not dispersive); ``p`` =
    channel-averaged unpolarised reflectance (mixed and clamped as :func:`facet_event` says); reflect if ``u < p``;
    rotate the polarised state into the facet's s-p frame and apply the event's Mueller matrix
    divided by ``p`` or ``1 - p``; scale the scalar weights alike; set the new direction, frame
    axis, medium and a start point offset by ``eps`` to the outgoing side.  An index-matched
    passage does not count as an interaction.  ``status``: EVENT_OK, EVENT_SIDE_MISMATCH (the
    photon's medium disagreed with the side it hit: float32 round-off, corrected), EVENT_LEAK
    (it met an opaque interface from inside: dropped by the caller).  ``max_weight``: the
    largest weight (``s0`` or scalar, over channels) after the event, for Russian roulette.
    Inactive photons keep ``pos`` and ``d`` and get ``max_weight = inf``.  Uses the optics
    modules' scalar functions: the same physics as their array functions.
    """
    active, iface, prim, bary = hits
    ids, pos, d, ex, medium, nint = photons
    vertices, faces, face_normals, face_offsets, vertex_offsets = geometry
    s3_sign, p_rule, eps = settings
    new_d, new_pos, status, max_weight = outputs
    n = d.shape[0]
    scratch = event_scratch(media[0].shape[2])
    hit_pt = np.empty(3)
    n_up = np.empty(3)
    normal = scratch[1]
    for i in range(n):
        if not active[i]:
            for q in range(3):
                new_d[i, q], new_pos[i, q] = d[i, q], pos[i, q]
            status[i], max_weight[i] = EVENT_OK, np.inf
            continue
        # ---- hit point: the barycentric point of the triangle, and its facet normal
        j = iface[i]
        f = face_offsets[j] + prim[i]
        v0 = vertex_offsets[j]
        bu, bv = bary[i, 0], bary[i, 1]
        for q in range(3):
            hit_pt[q] = ((1.0 - bu - bv) * vertices[v0 + faces[f, 0], q] + bu * vertices[v0 + faces[f, 1], q]
                         + bv * vertices[v0 + faces[f, 2], q])
            n_up[q] = face_normals[f, q]
        st, w_max, new_medium, side, interacts = facet_event(d[i], ex[i], n_up, j, medium[i], ids[i], media, weights,
                                                             u[i], s3_sign, p_rule, scratch, new_d[i])
        status[i], max_weight[i] = st, w_max
        if st == EVENT_LEAK:
            continue
        medium[i] = new_medium
        for q in range(3):
            new_pos[i, q] = hit_pt[q] + side * eps * normal[q]
        if interacts:
            nint[i] += 1


@njit(cache=True, inline="always")
def event_scratch(k_channels):
    """Work arrays of :func:`facet_event`: ``(coef (K, 4), normal (3,), s_axis (3,))``."""
    return np.empty((k_channels, 4)), np.empty(3), np.empty(3)


@njit(cache=True, inline="always")
def facet_event(d, ex, n_up, j, medium, row, media, weights, u, s3_sign, p_rule, scratch, new_d):
    """One Fresnel event of a photon on a facet of interface ``j``: the estimator of the module
    docstring, shared by the heightfield tracer (:func:`scatter_events`) and the Smith walk
    (:mod:`simcore.smith`).

    ``d``: propagation direction; ``ex``: frame axis (set in place to the facet's s axis);
    ``n_up``: the facet's upward unit normal; ``medium``: the photon's medium; ``row``: its row
    in the weight arrays; ``media``, ``weights``: the bundles of :func:`scatter_events`; ``u``:
    the uniform number of the event choice; ``scratch``: :func:`event_scratch`; ``new_d``: the
    outgoing direction (written).  The side of the hit (``n_up`` against ``d``) decides the two
    media and the relative index ``eta = n2/n1`` per channel; ``p`` = the channel-averaged
    unpolarised reflectance ``R``, with ``p_rule = (p_min, beta)`` mixed with 1/2 as
    ``(1 - beta) R + beta / 2`` when ``beta > 0`` and clamped to ``[p_min, 1 - p_min]``, unless
    ``R`` is exactly 0 or 1; 1 under total internal reflection and on opaque interfaces; reflect if ``u < p``; the polarised
    state is rotated into the facet's s-p frame and multiplied by ``M / p`` or ``M / (1 - p)``,
    the scalar weights by ``R / p`` or ``T / (1 - p)``.  On return ``scratch[1]`` holds the
    normal facing the incident side.

    Returns ``(status, max_weight, new_medium, side, interacts)``: EVENT_OK, EVENT_SIDE_MISMATCH
    (``medium`` disagreed with the side hit; corrected) or EVENT_LEAK (an opaque interface met
    from inside: nothing else is set, ``max_weight = inf``); the largest weight (``s0`` or
    scalar, over channels) after the event; the medium entered; ``+1`` for a reflection, ``-1``
    for a refraction (the side of the outgoing ray along the normal); False for an
    index-matched passage, which does not count as an interaction.
    """
    relative_index, opaque, dispersive = media
    pol, has_pol, nonpol, has_nonpol = weights
    coef, normal, s_axis = scratch
    k_channels = relative_index.shape[2]
    # ---- side and media: incident medium n1 by the side hit, transmitted medium n2
    cos_up = d[0] * n_up[0] + d[1] * n_up[1] + d[2] * n_up[2]
    from_above = cos_up < 0.0
    here = j if from_above else j + 1  # the medium the photon is in, by the side it hit
    status = EVENT_OK if here == medium else EVENT_SIDE_MISMATCH
    if opaque[j] and not from_above:
        return EVENT_LEAK, np.inf, medium, 0.0, False
    sign = 1.0 if from_above else -1.0
    for q in range(3):
        normal[q] = sign * n_up[q]  # faces the incident side
    ci = abs(cos_up)  # cos theta_i
    other = j + 1 if from_above else j
    eta = relative_index[j, 0 if from_above else 1]
    matched = True
    for k in range(k_channels):
        matched = matched and eta[k] == 1.0
    # ---- Fresnel: reflection Mueller coefficients (a, b, c, s) per channel
    p = 0.0
    for k in range(k_channels):
        if k == 0 or dispersive[j]:
            a, b, c, s = mueller_reflect_scalar(ci, eta[k], s3_sign)
        coef[k, 0], coef[k, 1], coef[k, 2], coef[k, 3] = a, b, c, s
        p += 0.5 * a  # R = (F_s + F_p) / 2
    p /= k_channels
    # ---- event choice: reflect with probability p, else refract
    eta_real = eta[0].real
    if (opaque[j] and from_above) or (1.0 - ci * ci) >= eta_real * eta_real:
        p = 1.0  # reflect only: conductor/mirror below, or total internal reflection
    elif 0.0 < p < 1.0:
        p_min, beta = p_rule
        if beta > 0.0:
            p = (1.0 - beta) * p + 0.5 * beta  # defensive mixture: weights <= 1 / (1 - beta)
        p = min(max(p, p_min), 1.0 - p_min)
    reflect_here = u < p
    weight = 1.0 / p if reflect_here else 1.0 / (1.0 - p)
    # ---- Mueller update: rotate into the s-p frame of the plane of incidence, apply M / p
    # (or M / (1 - p)); the scalar weight by R / p (or T / (1 - p))
    plane_of_incidence_axis_scalar(d, normal, ex, s_axis)
    c2, s2 = frame_rotation_scalar(ex, s_axis, d)
    w_max = 0.0
    for k in range(k_channels):
        a, b, c, s = coef[k, 0], coef[k, 1], coef[k, 2], coef[k, 3]
        if not reflect_here:
            a, b, c, s = mueller_refract_scalar(0.5 * (a + b), 0.5 * (a - b))
        a, b, c, s = a * weight, b * weight, c * weight, s * weight
        if has_pol:
            apply_event_scalar(pol[row, k], c2, s2, a, b, c, s, pol[row, k])
            w_max = max(w_max, pol[row, k, 0, 0])
        if has_nonpol:  # A = F_s + F_p = 2R (reflection) or T_s + T_p = 2(1 - R)
            nonpol[row, k] *= 0.5 * a
            w_max = max(w_max, nonpol[row, k])
    # ---- new direction and frame: s axis as the new frame axis, mirror or Snell direction,
    # the medium entered
    ex[0], ex[1], ex[2] = s_axis[0], s_axis[1], s_axis[2]
    if reflect_here:
        reflect_scalar(d, normal, new_d)
        return status, w_max, here, 1.0, True
    refract_scalar(d, normal, eta_real, new_d)
    return status, w_max, other, -1.0, not matched


# indices into trace_loop's ``tally``
(T_MISSED, T_LOST, T_UP, T_DOWN, T_ABSORBED, T_CAPPED, T_LEAKED, T_CASTS, T_MISMATCH, T_WRAPS, T_MAX_SEEN,
 T_CAST_NS, T_ORDER_NS, T_MISS_NS, T_EVENT_NS, T_ROULETTE_NS) = range(16)
N_TALLY = T_ROULETTE_NS + 1  # the length of a compiled loop's tally
#: the compiled loop's phases timed in ``tally`` (nanoseconds), as named in ``ChunkSums.phase_s``
PHASES = {"order": T_ORDER_NS, "cast": T_CAST_NS, "misses": T_MISS_NS, "events": T_EVENT_NS, "roulette": T_ROULETTE_NS}
EXIT_NONE, EXIT_UP, EXIT_DOWN = 0, 1, 2


@njit(nogil=True, inline="always")
def _time_to_edge_scalar(x, d, half):
    """:func:`_time_to_edge` of one coordinate."""
    t = (half - x) / d if d > 0 else ((-half - x) / d if d < 0 else np.inf)
    return max(t, 0.0)


@njit(cache=True, nogil=True)
def trace_loop(cast, rng, photons, geometry, media, weights, settings, patch, limits, exits, tally):
    """Every bounce of a chunk in compiled code: the loop of :func:`trace_chunk`'s reference path
    (``CAST_BACKEND = "embreex"``) step for step, with the same random draws in the same order,
    so its results are bit-identical.

    The arguments are bundles (tuples), as :func:`scatter_events` takes them:

    - ``cast`` = ``(intersect1, intersect16, packets, scene, clock_gettime, rayhit, valid)``: the
      Embree C entry points and scene handle of :mod:`~simcore.embree_c`; casts with
      ``rtcIntersect16`` if ``packets``, else ``rtcIntersect1``, into the matching buffers
      ``rayhit``, ``valid``;
    - ``photons`` = ``(pos, d, ex, medium, nint, passes, wraps, ids)``: the live photons are their
      leading rows (compacted in place, in launch order);
    - ``geometry``, ``media`` = ``(relative_index, opaque, dispersive)``, ``weights`` =
      ``(pol, has_pol, nonpol, has_nonpol)``, ``settings`` = ``(s3_sign, p_min, eps)``: as
      :func:`scatter_events`;
    - ``patch`` = ``(half, periodic, z_top, z_bottom)``: the half width of the square patch, whether
      photons wrap at its edges, and the heights above and below which a photon has left;
    - ``limits`` = ``(max_interactions, coherent)``: the bounce cap, and whether each step's rays
      are cast in Morton order of their origin cells;
    - ``exits`` = ``(exit_side, exit_step, exit_d, exit_ex, exit_nint)``: an exit is recorded by
      photon id: its side (EXIT_UP / EXIT_DOWN), step, direction, frame axis and interaction count;
    - ``tally``: the counters and diagnostics (indices ``T_*``), added to.

    Per step: cast the live photons (Embree C API), classify the misses as
    :func:`_classify_misses` does (exits up / down, edge wraps, lost), one :func:`scatter_events`
    over the rest, then Russian roulette and the bounce cap.
    """
    intersect1, intersect16, packets, scene, clock_gettime, rayhit, valid = cast
    pos, d, ex, medium, nint, passes, wraps, ids = photons
    relative_index, opaque, dispersive = media
    pol, has_pol, nonpol, has_nonpol = weights
    half, periodic, z_top, z_bottom = patch
    max_interactions, coherent = limits
    exit_side, exit_step, exit_d, exit_ex, exit_nint = exits
    n_if = relative_index.shape[0]
    bottom_open = not opaque[n_if - 1]
    n = pos.shape[0]
    prim, iface, tfar = np.empty(n, np.int64), np.empty(n, np.int64), np.empty(n)
    bary = np.empty((n, 2))
    hit = np.empty(n, np.bool_)
    new_d, new_pos = np.empty((n, 3)), np.empty((n, 3))
    status, max_weight = np.empty(n, np.int8), np.empty(n)
    low = np.empty(n, np.int64)
    order, keys = np.empty(n, np.int64), np.empty(n, np.int64)
    timespec = np.zeros(2, np.int64)
    m, step = n, 0
    while m > 0:
        # ---- cast the live photons' rays (in Morton order of their origin cells if coherent)
        t0 = embree_c.monotonic_ns(clock_gettime, timespec)
        if coherent:
            embree_c.coherent_order(pos[:m], d[:m], half, order[:m], keys[:m])
        else:
            order[:m] = np.arange(m)
        t1 = embree_c.monotonic_ns(clock_gettime, timespec)
        tally[T_ORDER_NS] += t1 - t0
        t0 = t1
        if packets:
            embree_c.intersect_packets(intersect16, scene, pos[:m], d[:m], order[:m], prim[:m], iface[:m], bary[:m],
                                       tfar[:m], rayhit, valid)
        else:
            embree_c.intersect_rays(intersect1, scene, pos[:m], d[:m], order[:m], prim[:m], iface[:m], bary[:m],
                                    tfar[:m], rayhit)
        t1 = embree_c.monotonic_ns(clock_gettime, timespec)
        tally[T_CAST_NS] += t1 - t0
        t0 = t1
        tally[T_CASTS] += m
        # ---- misses: exits, edge wraps, losses; the rest (hits and wrapped) kept in order
        w = 0
        for i in range(m):
            keep = prim[i] >= 0
            hit[i] = keep
            if not keep:
                x, y, z = pos[i, 0], pos[i, 1], pos[i, 2]
                dx, dy, dz = d[i, 0], d[i, 1], d[i, 2]
                tx, ty = _time_to_edge_scalar(x, dx, half), _time_to_edge_scalar(y, dy, half)
                t_edge = min(tx, ty)
                can_up = medium[i] == 0 and dz > 0
                can_down = medium[i] == n_if and dz < 0 and bottom_open
                if can_up:
                    t_exit = max((z_top - z) / dz, 0.0)
                elif can_down:
                    t_exit = max((z_bottom - z) / dz, 0.0)
                else:
                    t_exit = np.inf
                leaves = t_exit <= t_edge
                wrap = not leaves and periodic and wraps[i] < MAX_WRAPS and np.isfinite(t_edge)
                first = passes[i] == 0 and not wrap
                if first:
                    tally[T_MISSED] += 1
                elif not leaves and not wrap:
                    tally[T_LOST] += 1
                if leaves and (can_up or can_down):
                    tally[T_UP if can_up else T_DOWN] += 1
                    row = ids[i]
                    exit_side[row] = EXIT_UP if can_up else EXIT_DOWN
                    exit_step[row] = step
                    exit_nint[row] = nint[i]
                    for q in range(3):
                        exit_d[row, q], exit_ex[row, q] = d[i, q], ex[i, q]
                if wrap:  # as _wrap_into_patch
                    for q in range(3):
                        pos[i, q] += t_edge * d[i, q]
                    if tx <= t_edge + 1e-12 * (1.0 + t_edge):
                        pos[i, 0] -= np.sign(dx) * 2.0 * half
                    if ty <= t_edge + 1e-12 * (1.0 + t_edge):
                        pos[i, 1] -= np.sign(dy) * 2.0 * half
                    wraps[i] += 1
                    tally[T_WRAPS] += 1
                    keep = True
            if keep:
                if w != i:
                    _move_row(i, w, pos, d, ex, medium, nint, passes, wraps, ids)
                    prim[w], iface[w], hit[w] = prim[i], iface[i], hit[i]
                    bary[w, 0], bary[w, 1] = bary[i, 0], bary[i, 1]
                w += 1
        m = w
        t1 = embree_c.monotonic_ns(clock_gettime, timespec)
        tally[T_MISS_NS] += t1 - t0
        t0 = t1
        if m == 0:
            break
        # ---- one scattering event per photon that hit
        u = rng.random(m)
        scatter_events((hit[:m], iface[:m], prim[:m], bary[:m]), (ids[:m], pos[:m], d[:m], ex[:m], medium[:m], nint[:m]),
                       geometry, media, weights, u, settings, (new_d[:m], new_pos[:m], status[:m], max_weight[:m]))
        t1 = embree_c.monotonic_ns(clock_gettime, timespec)
        tally[T_EVENT_NS] += t1 - t0
        t0 = t1
        n_low = 0
        for i in range(m):
            for q in range(3):
                d[i, q], pos[i, q] = new_d[i, q], new_pos[i, q]
            if hit[i]:
                passes[i] += 1
            if status[i] == EVENT_SIDE_MISMATCH:
                tally[T_MISMATCH] += 1
            elif status[i] == EVENT_LEAK:
                tally[T_LEAKED] += 1
            if max_weight[i] < ROULETTE_WEIGHT:
                low[n_low] = i
                n_low += 1
            tally[T_MAX_SEEN] = max(tally[T_MAX_SEEN], passes[i])
        # ---- Russian roulette and the bounce cap (status: EVENT_LEAK marks the dropped)
        if n_low:
            r = rng.random(n_low)
            for j in range(n_low):
                i = low[j]
                q_survive = max(max_weight[i] / ROULETTE_WEIGHT, ROULETTE_MIN_SURVIVAL)
                if r[j] < q_survive:
                    _scale_row(pol, has_pol, nonpol, has_nonpol, ids[i], 1.0 / q_survive)
                else:
                    status[i] = EVENT_LEAK
                    tally[T_ABSORBED] += 1
        w = 0
        for i in range(m):
            if status[i] == EVENT_LEAK:
                continue
            if passes[i] >= max_interactions:
                tally[T_CAPPED] += 1
                continue
            if w != i:
                _move_row(i, w, pos, d, ex, medium, nint, passes, wraps, ids)
            w += 1
        m = w
        step += 1
        tally[T_ROULETTE_NS] += embree_c.monotonic_ns(clock_gettime, timespec) - t0


@njit(nogil=True, inline="always")
def _move_row(i, w, pos, d, ex, medium, nint, passes, wraps, ids):
    """Live photon ``i`` becomes live photon ``w``."""
    for q in range(3):
        pos[w, q], d[w, q], ex[w, q] = pos[i, q], d[i, q], ex[i, q]
    medium[w], nint[w], passes[w], wraps[w], ids[w] = medium[i], nint[i], passes[i], wraps[i], ids[i]


@njit(nogil=True, inline="always")
def _scale_row(pol, has_pol, nonpol, has_nonpol, row, factor):
    """:func:`_scale` of one row."""
    if has_pol:
        for k in range(pol.shape[1]):
            for q in range(4):
                for j in range(pol.shape[3]):
                    pol[row, k, q, j] *= factor
    if has_nonpol:
        for k in range(nonpol.shape[1]):
            nonpol[row, k] *= factor


#: "embree_c": the compiled bounce loop (:func:`trace_loop`, casts through Embree's C API);
#: "embreex": the reference, the same loop in Python over numpy arrays casting with embreex's
#: ``run`` (tests/test_embree_c.py: both give bit-identical results)
CAST_BACKEND = "embree_c"
#: the compiled loop casts the rays of a step in :func:`~simcore.embree_c.coherent_order`
#: (results do not depend on it)
COHERENT_CASTS = True
#: cast 16 rays at a time (``rtcIntersect16``; same hits, see tests/test_embree_c.py) instead of one
PACKET_CASTS = False


MAX_WRAPS = 1000


def _classify_misses(ph: Photons, miss, stack, n_if, opaque, periodic):
    """Split photons whose cast met nothing into (up exits, down exits, edge wraps, lost).

    A photon leaves the stack when its ray reaches the stack's bounding plane (above the top
    interface in air, or below the bottom one in a transmissive substrate) inside the patch.
    On a periodic patch a ray that reaches the patch edge first is wrapped to the opposite
    edge (counted in ``wraps``; ``MAX_WRAPS`` per photon, then lost); on a non-periodic patch
    it is lost sideways, since the finite patch cannot tell what it would have met.
    Returns boolean masks over all photons (only the ``miss`` ones are examined).
    """
    idx = np.nonzero(miss)[0]
    half = 0.5 * stack.size
    pos, d, medium = ph.pos[idx], ph.d[idx], ph.medium[idx]
    with np.errstate(divide="ignore", invalid="ignore"):
        t_edge = np.minimum(_time_to_edge(pos[:, 0], d[:, 0], half), _time_to_edge(pos[:, 1], d[:, 1], half))
        can_up = (medium == 0) & (d[:, 2] > 0)
        can_down = (medium == n_if) & (d[:, 2] < 0) & ~opaque[-1]
        t_up = np.maximum((stack.interfaces[0].z_max - pos[:, 2]) / d[:, 2], 0.0)
        t_down = np.maximum((stack.interfaces[-1].z_min - pos[:, 2]) / d[:, 2], 0.0)
    t_exit = np.where(can_up, t_up, np.where(can_down, t_down, np.inf))
    leaves = t_exit <= t_edge
    wrap = ~leaves & periodic & (ph.wraps[idx] < MAX_WRAPS) & np.isfinite(t_edge)
    masks = []
    for sel in (leaves & can_up, leaves & can_down, wrap, ~leaves & ~wrap):
        m = np.zeros(len(ph), bool)
        m[idx[sel]] = True
        masks.append(m)
    return tuple(masks)


def _time_to_edge(x, d, half):
    """Ray parameter (>= 0) at which ``x + t d`` reaches the patch edge ``+-half`` (inf if ``d = 0``)."""
    return np.maximum(np.where(d > 0, (half - x) / d, np.where(d < 0, (-half - x) / d, np.inf)), 0.0)


def _wrap_into_patch(ph: Photons, idx, half):
    """Move photons ``idx`` to where their ray crosses the patch edge, then to the opposite edge."""
    pos, d = ph.pos[idx], ph.d[idx]
    with np.errstate(divide="ignore", invalid="ignore"):
        ts = [_time_to_edge(pos[:, a], d[:, a], half) for a in (0, 1)]
    t = np.minimum(ts[0], ts[1])
    pos += t[:, None] * d
    for a in (0, 1):
        crossed = ts[a] <= t + 1e-12 * (1.0 + t)
        pos[crossed, a] -= np.sign(d[crossed, a]) * 2.0 * half
    ph.pos[idx] = pos
    ph.wraps[idx] += 1


def _scale(pol, nonpol, rows, factor):
    """Multiply the weights of rows ``rows`` by ``factor`` (Russian-roulette survivors)."""
    if pol is not None:
        pol[rows] *= factor[:, None, None, None]
    if nonpol is not None:
        nonpol[rows] *= factor[:, None]


class _Exits:
    """Exit events of a chunk, binned into the sensors at the end of the chunk."""

    def __init__(self):
        self.records = {"up": [], "down": []}

    def add(self, side, ph: Photons, sel):
        if sel.any():
            self.records[side].append(ph.take(sel))


def warm_up(setup: TraceSetup, stack):
    """Build the Embree scene and load the compiled kernels (a few photons, results discarded).

    Called once before tracing, so that per-photon timings exclude set-up and forked workers
    inherit the built scene instead of rebuilding it.
    """
    trace_chunk(setup, stack, 64, np.random.default_rng(0))


def _trace_wavefront(setup, stack, ph, pol, nonpol, rng, eps, dispersive, out, counters, exits):
    """The reference bounce loop: in Python over numpy arrays, casting with embreex's ``run``."""
    scene = stack.medium_scenes[0][0]
    geometry = stack.packed_geometry
    n_if = stack.n_interfaces
    half_size = 0.5 * stack.size
    periodic = stack.periodic
    opaque = setup.opaque
    relative_index = relative_indices(setup.media_index)
    weights = (_NO_STATE if pol is None else pol, pol is not None, _NO_WEIGHT if nonpol is None else nonpol, nonpol is not None)
    settings = (mueller_module.STOKES_S3_SIGN, (P_MIN, float(setup.event_mixture)), eps)
    while len(ph):
        # ---- cast every live photon once (one scene of all interfaces: the first hit is on
        # one of the two interfaces bounding the photon's medium)
        tc = time.perf_counter()
        res = scene.run(ph.pos.astype(np.float32), ph.d.astype(np.float32), output=1)
        out.cast_s += time.perf_counter() - tc
        out.casts += len(ph)
        prim = res["primID"].astype(np.int64)
        iface = res["geomID"].astype(np.int64)
        bary = np.column_stack([res["u"], res["v"]]).astype(np.float64)
        hit = prim >= 0

        # ---- photons that met nothing leave the stack, or cross the patch edge (and go on)
        if not hit.all():
            up, down, wrap, lost = _classify_misses(ph, ~hit, stack, n_if, opaque, periodic)
            first = ~hit & (ph.passes == 0) & ~wrap
            counters["missed"] += int(first.sum())
            lost &= ~first
            counters["lost_sideways"] += int(lost.sum())
            counters["sensor_up"] += int(up.sum())
            counters["sensor_down" if setup.lower_sensor else "discarded_down"] += int(down.sum())
            exits.add("up", ph, up)
            exits.add("down", ph, down)
            if wrap.any():
                wrapped = np.nonzero(wrap)[0]
                _wrap_into_patch(ph, wrapped, half_size)
                out.wraps += len(wrapped)
            keep = np.nonzero(hit | wrap)[0]
            ph, prim, iface, bary, hit = ph.take(keep), prim[keep], iface[keep], bary[keep], hit[keep]
            if not len(ph):
                break

        # ---- one scattering event per photon that hit (compiled kernel; see scatter_events)
        n_live = len(ph)
        status = np.empty(n_live, np.int8)
        new_d = np.empty((n_live, 3))
        new_pos = np.empty((n_live, 3))
        max_weight = np.empty(n_live)
        scatter_events((hit, iface, prim, bary), (ph.id, ph.pos, ph.d, ph.ex, ph.medium, ph.nint), geometry,
                       (relative_index, opaque, dispersive), weights, rng.random(n_live), settings, (new_d, new_pos, status, max_weight))
        ph.d, ph.pos = new_d, new_pos
        ph.passes += hit
        out.side_mismatch += int(np.count_nonzero(status == EVENT_SIDE_MISMATCH))
        alive = status != EVENT_LEAK
        counters["leaked"] += int(n_live - alive.sum())

        # ---- Russian roulette and the bounce cap
        low = np.nonzero(max_weight < ROULETTE_WEIGHT)[0]
        if len(low):
            q = np.maximum(max_weight[low] / ROULETTE_WEIGHT, ROULETTE_MIN_SURVIVAL)
            survive = rng.random(len(low)) < q
            alive[low[~survive]] = False
            counters["absorbed"] += int((~survive).sum())
            _scale(pol, nonpol, ph.id[low[survive]], 1.0 / q[survive])
        capped = alive & (ph.passes >= setup.max_interactions)
        counters["bounce_capped"] += int(capped.sum())
        alive &= ~capped
        out.max_interactions_seen = max(out.max_interactions_seen, int(ph.passes.max()))
        if not alive.all():
            ph = ph.take(np.nonzero(alive)[0])



def _trace_compiled(setup, stack, ph, pol, nonpol, rng, eps, dispersive, out, counters, exits):
    """The bounce loop in one compiled kernel (:func:`trace_loop`); exits recorded in the
    reference loop's order (by step, then launch order)."""
    scene = embree_c.stack_scene(stack)
    n = len(ph)
    exit_side, exit_step, exit_nint = np.zeros(n, np.int8), np.zeros(n, np.int64), np.zeros(n, np.int64)
    exit_d, exit_ex = np.zeros((n, 3)), np.zeros((n, 3))
    tally = np.zeros(N_TALLY, np.int64)
    rayhit, valid = embree_c.packet_buffer()  # serves single rays too
    cast = (scene.intersect1, scene.intersect16, PACKET_CASTS, scene.handle, embree_c.CLOCK_GETTIME, rayhit, valid)
    photons = (ph.pos, ph.d, ph.ex, ph.medium, ph.nint, ph.passes, ph.wraps, ph.id)
    media = (relative_indices(setup.media_index), setup.opaque, dispersive)
    weights = (_NO_STATE if pol is None else pol, pol is not None, _NO_WEIGHT if nonpol is None else nonpol, nonpol is not None)
    settings = (mueller_module.STOKES_S3_SIGN, (P_MIN, float(setup.event_mixture)), eps)
    patch = (0.5 * stack.size, stack.periodic, stack.interfaces[0].z_max, stack.interfaces[-1].z_min)
    exits_out = (exit_side, exit_step, exit_d, exit_ex, exit_nint)
    trace_loop(cast, rng, photons, stack.packed_geometry, media, weights, settings, patch,
               (setup.max_interactions, COHERENT_CASTS), exits_out, tally)
    scene.check("rtcIntersect16" if PACKET_CASTS else "rtcIntersect1")
    record_tally(setup, tally, counters, out)
    record_exits(exits, exit_side, exit_step, exit_d, exit_ex, exit_nint, ph.ca, ph.sa)


def record_tally(setup: TraceSetup, tally, counters: dict, out: ChunkSums):
    """Add a compiled loop's ``tally`` (indices ``T_*``) to a chunk's counters and diagnostics."""
    for key, index in (("missed", T_MISSED), ("lost_sideways", T_LOST), ("sensor_up", T_UP), ("absorbed", T_ABSORBED),
                       ("bounce_capped", T_CAPPED), ("leaked", T_LEAKED)):
        counters[key] += int(tally[index])
    counters["sensor_down" if setup.lower_sensor else "discarded_down"] += int(tally[T_DOWN])
    out.casts += int(tally[T_CASTS])
    out.cast_s += tally[T_CAST_NS] * 1e-9
    for name, index in PHASES.items():
        out.phase_s[name] = out.phase_s.get(name, 0.0) + tally[index] * 1e-9
    out.side_mismatch += int(tally[T_MISMATCH])
    out.wraps += int(tally[T_WRAPS])
    out.max_interactions_seen = max(out.max_interactions_seen, int(tally[T_MAX_SEEN]))


def record_exits(exits: "_Exits", exit_side, exit_step, exit_d, exit_ex, exit_nint, ca, sa):
    """Add a compiled loop's exits (per photon id: side ``EXIT_*``, step, direction, frame axis,
    interaction count) to ``exits``, by step then launch order; ``ca, sa``: the launch azimuths."""
    for side, code in (("up", EXIT_UP), ("down", EXIT_DOWN)):
        rows = np.nonzero(exit_side == code)[0]
        rows = rows[np.argsort(exit_step[rows], kind="stable")]
        exits.add(side, Photons(d=exit_d[rows], ex=exit_ex[rows], nint=exit_nint[rows], ca=ca[rows], sa=sa[rows],
                                id=rows), np.ones(len(rows), bool))


def trace_chunk(setup: TraceSetup, stack, n: int, rng, into: ChunkSums | None = None) -> ChunkSums:
    """Trace ``n`` photons; add their sums (sensors, energy, counters, timings) to ``into``
    (a new :class:`ChunkSums` when None) and return it."""
    t_start = time.perf_counter()
    check_kernel_cache()
    half_size = 0.5 * stack.size
    eps = 1e-6 * (half_size + stack.interfaces[0].z_max - stack.interfaces[-1].z_min + 1.0)
    out = into if into is not None else ChunkSums()
    counters = {key: 0 for key in COUNTERS}
    counters["launched"] = n
    exits = _Exits()
    ph, pol, nonpol = _launch(setup, stack, n, rng)
    t_launched = time.perf_counter()
    out.phase_s["launch"] = out.phase_s.get("launch", 0.0) + t_launched - t_start
    k = setup.n_channels
    dispersive = dispersive_interfaces(setup.media_index)
    trace = _trace_compiled if CAST_BACKEND == "embree_c" else _trace_wavefront
    trace(setup, stack, ph, pol, nonpol, rng, eps, dispersive, out, counters, exits)
    counters["hit"] = n - counters["missed"]
    for key in COUNTERS:
        out.counters[key] += counters[key]
    t_bin = time.perf_counter()
    _bin_exits(setup, exits, out, k, pol, nonpol)
    t_end = time.perf_counter()
    out.phase_s["bin"] = out.phase_s.get("bin", 0.0) + t_end - t_bin
    out.trace_s += t_end - t_start
    return out


def dispersive_interfaces(media_index):
    """Per interface: does its relative index vary over the channels (elsewhere one channel serves all)?"""
    media = media_index
    return np.any(media[:-1] != media[:-1, :1], axis=1) | np.any(media[1:] != media[1:, :1], axis=1)


def _accumulate(store: dict, key, values):
    """``store[key] += values`` (created on first use)."""
    if key in store:
        store[key] += values
    else:
        store[key] = np.array(values, dtype=np.float64)


def _bin_exits(setup: TraceSetup, exits: _Exits, out: ChunkSums, k: int, pol_rows, nonpol_rows):
    """Add exit events to the hemisphere images (xy frame) and the energy split of ``out``.

    ``pol_rows`` / ``nonpol_rows``: the chunk's weight arrays (rows = photon ``id``)."""
    r = setup.sensor_resolution
    sides = ["up"] + (["down"] if setup.lower_sensor else [])
    for side in ("up", "down"):
        recs = exits.records[side]
        ph = _concat(recs) if recs else None
        order = None if ph is None else (ph.nint > 1).astype(np.int64)  # 0 single, 1 multiple
        # energy split (all sides, whether or not a sensor image is kept)
        for mode in ("pol", "nonpol"):
            if (mode == "pol" and not setup.pol_columns) or (mode == "nonpol" and not setup.nonpol):
                continue
            e = np.zeros((2, k))
            if ph is not None:
                vals = pol_rows[ph.id, :, 0, 0] if mode == "pol" else nonpol_rows[ph.id]
                for o in (0, 1):
                    e[o] = vals[order == o].sum(axis=0)
            _accumulate(out.energy, (side, mode), e)
        if side == "up" and setup.exit_detectors and setup.pol_columns:
            w, ex = (None, None) if ph is None else (_rotate_z(ph.d, ph.ca, -ph.sa), _rotate_z(ph.ex, ph.ca, -ph.sa))
            for det in setup.exit_detectors:
                for key, val in det.bin(w, ex, None if ph is None else pol_rows[ph.id], order).items():
                    _accumulate(out.pol, key, val)
        if side not in sides:
            continue
        if setup.pol_columns and side not in out.pol:
            out.pol[side] = np.zeros((2, r, r, k, 4, setup.pol_columns))
        if setup.nonpol and side not in out.nonpol:
            out.nonpol[side] = np.zeros((2, r, r, k))
        if ph is None:
            continue
        # undo the random azimuth: express direction and frame in the canonical orientation
        w = _rotate_z(ph.d, ph.ca, -ph.sa)
        ex = _rotate_z(ph.ex, ph.ca, -ph.sa)
        flat = order * (r * r) + sensor_pixel(w, r)
        if setup.pol_columns:
            c2, s2 = frame_rotation(ex, xy_axis(w), w)
            bin_polarised(flat, ph.id, pol_rows, c2, s2, out.pol[side].reshape((2 * r * r, k, 4, setup.pol_columns)))
        if setup.nonpol:
            bin_rows(flat, ph.id, nonpol_rows, out.nonpol[side].reshape((2 * r * r, k)))


@njit(cache=True, nogil=True)
def bin_polarised(flat_index, rows, pol, c2, s2, out):
    """``out[flat_index[i]] += R(c2[i], s2[i]) pol[rows[i]]`` per channel: exit states
    (``pol``: ``(N, K, 4, m)``, re-expressed in place in the sensor's frame) summed into pixels
    ``out (bins, K, 4, m)`` in exit order."""
    for i in range(flat_index.shape[0]):
        b, row = flat_index[i], rows[i]
        for k in range(pol.shape[1]):
            rotate_stokes_scalar(pol[row, k], c2[i], s2[i], pol[row, k])
            for q in range(4):
                for j in range(pol.shape[3]):
                    out[b, k, q, j] += pol[row, k, q, j]


@njit(cache=True, nogil=True)
def bin_rows(flat_index, rows, values, out):
    """``out[flat_index[i]] += values[rows[i]]`` (summed in exit order)."""
    for i in range(flat_index.shape[0]):
        b, row = flat_index[i], rows[i]
        for k in range(values.shape[1]):
            out[b, k] += values[row, k]


def _concat(recs):
    keys = recs[0].__dict__.keys()
    return Photons(**{key: None if getattr(recs[0], key) is None else np.concatenate([getattr(r, key) for r in recs]) for key in keys})


def sensor_pixel(w, resolution):
    """Flat pixel index of directions ``w`` on the top-down hemisphere image.

    Column ``i`` covers ``x = w_x`` in ``[-1 + 2i/R, -1 + 2(i+1)/R)``; row ``j`` covers
    ``y = w_y`` from ``+1`` (row 0, image top) down to ``-1``.  Index = ``row * R + col``.
    Upward and downward directions share the layout (the lower sensor is seen from above).
    """
    r = resolution
    col = np.clip(((w[:, 0] + 1.0) * 0.5 * r).astype(np.int64), 0, r - 1)
    row = np.clip(((1.0 - w[:, 1]) * 0.5 * r).astype(np.int64), 0, r - 1)
    return row * r + col
