"""Embree 4's C API called from compiled code: ray casts without the GIL and without copies.

The shared library is the ``libembree4`` that embreex's wheel ships (``embreex.libs/``), so
both paths run the same Embree build.  A scene is built here through ``ctypes`` exactly as
embreex builds one (a default device, ``RTC_SCENE_FLAG_ROBUST``, one triangle geometry per
interface attached in order, so ``geomID`` = interface index, ``FLOAT3`` vertices with a
16-byte stride, ``UINT3`` indices); :func:`intersect_rays` casts from numba-compiled code by
calling ``rtcIntersect1`` through its address (an argument, so the kernel stays cacheable),
one ray at a time with the same ray fields as embreex's ``run`` (``tnear = 0``,
``tfar = 1e37``, mask ``0xFFFFFFFF``, no intersect arguments).  embreex's ``run`` stays the
reference: tests/test_embree_c.py checks this path against it hit for hit.

Struct layout (Embree 4, ``rtcore_ray.h``), in 4-byte words of an ``RTCRayHit``
(16-byte aligned): ray ``org_x, org_y, org_z, tnear, dir_x, dir_y, dir_z, time, tfar, mask,
id, flags`` (0-11), hit ``Ng_x, Ng_y, Ng_z, u, v, primID, geomID, instID[1]`` (12-19) and,
when the library has instance arrays, ``instPrimID[1]`` (20).  The buffer reserves 32 words.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import glob
import os
import weakref

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

RTC_GEOMETRY_TYPE_TRIANGLE = 0
RTC_BUFFER_TYPE_INDEX = 0
RTC_BUFFER_TYPE_VERTEX = 1
RTC_FORMAT_UINT3 = 0x5003
RTC_FORMAT_FLOAT3 = 0x9003
RTC_SCENE_FLAG_ROBUST = 1 << 2
RTC_INVALID_GEOMETRY_ID = 0xFFFFFFFF
RAY_MASK_ALL = 0xFFFFFFFF  # the ray meets every geometry
RTC_ERRORS = ("RTC_ERROR_NONE", "RTC_ERROR_UNKNOWN", "RTC_ERROR_INVALID_ARGUMENT", "RTC_ERROR_INVALID_OPERATION",
              "RTC_ERROR_OUT_OF_MEMORY", "RTC_ERROR_UNSUPPORTED_CPU", "RTC_ERROR_CANCELLED", "RTC_ERROR_LEVEL_ZERO_RAYTRACING_SUPPORT_MISSING")
TFAR_MAX = np.float32(1e37)  # embreex's default ray extent
RAYHIT_WORDS = 32  # RTCRayHit is 80 or 96 bytes; room for both and for 16-byte alignment

# word offsets into RTCRayHit
_ORG, _TNEAR, _DIR, _TIME, _TFAR, _MASK, _ID, _FLAGS = 0, 3, 4, 7, 8, 9, 10, 11
_U, _V, _PRIM, _GEOM, _INST = 15, 16, 17, 18, 19


class EmbreeError(RuntimeError):
    """Embree reported an error (``rtcGetDeviceError``), or its library cannot be loaded."""


def library_path() -> str:
    """The ``libembree4`` shipped inside embreex's wheel (else the system's ``libembree4``)."""
    import embreex

    site = os.path.dirname(os.path.dirname(os.path.abspath(embreex.__file__)))
    found = sorted(glob.glob(os.path.join(site, "embreex.libs", "libembree4*.so*")))
    if found:
        return found[0]
    system = ctypes.util.find_library("embree4")
    if system is None:
        raise EmbreeError(f"no libembree4 in {os.path.join(site, 'embreex.libs')} nor on the system library path")
    return system


_LIB = None


def library():
    """The loaded library with the signatures used here (loaded once per process)."""
    global _LIB
    if _LIB is None:
        lib = ctypes.CDLL(library_path())
        p, u, i = ctypes.c_void_p, ctypes.c_uint, ctypes.c_int
        for name, res, args in (
            ("rtcNewDevice", p, [ctypes.c_char_p]), ("rtcReleaseDevice", None, [p]), ("rtcGetDeviceError", i, [p]),
            ("rtcNewScene", p, [p]), ("rtcSetSceneFlags", None, [p, i]), ("rtcSetSceneBuildQuality", None, [p, i]), ("rtcCommitScene", None, [p]),
            ("rtcReleaseScene", None, [p]), ("rtcNewGeometry", p, [p, i]),
            ("rtcSetNewGeometryBuffer", p, [p, i, u, i, ctypes.c_size_t, ctypes.c_size_t]),
            ("rtcCommitGeometry", None, [p]), ("rtcAttachGeometry", u, [p, p]), ("rtcReleaseGeometry", None, [p]),
            ("rtcIntersect1", None, [p, p, p]), ("rtcIntersect16", None, [p, p, p, p]),
        ):
            fn = getattr(lib, name)
            fn.restype, fn.argtypes = res, args
        _LIB = lib
    return _LIB


class CScene:
    """An Embree scene of triangle meshes (one geometry each, ``geomID`` = list index), built
    through the C API; :attr:`handle` and :attr:`intersect1` are the addresses the compiled
    cast :func:`intersect_rays` takes.  Released with the object."""

    def __init__(self, meshes, flags=RTC_SCENE_FLAG_ROBUST, quality=None):
        lib = self._lib = library()
        # the device configuration, e.g. "isa=sse4.2" to pin Embree's code path (docs/conventions.md,
        # "Reproducibility"); unset: Embree picks the widest instruction set the host has
        config = os.environ.get("SIMCORE_EMBREE_CONFIG", "").strip()
        self.device = lib.rtcNewDevice(config.encode() if config else None)
        if not self.device:
            raise EmbreeError("rtcNewDevice failed (no device)")
        self.scene = lib.rtcNewScene(self.device)
        self.check("rtcNewScene")
        lib.rtcSetSceneFlags(self.scene, flags)
        if quality is not None:
            lib.rtcSetSceneBuildQuality(self.scene, quality)
        for index, (vertices, faces) in enumerate(meshes):
            geometry = lib.rtcNewGeometry(self.device, RTC_GEOMETRY_TYPE_TRIANGLE)
            self.check("rtcNewGeometry")
            _fill(lib.rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 16, len(vertices)),
                  np.float32, (len(vertices), 4))[:, :3] = vertices
            _fill(lib.rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 12, len(faces)),
                  np.uint32, (len(faces), 3))[:] = faces
            self.check("rtcSetNewGeometryBuffer")
            lib.rtcCommitGeometry(geometry)
            geom_id = lib.rtcAttachGeometry(self.scene, geometry)
            lib.rtcReleaseGeometry(geometry)
            self.check("rtcAttachGeometry")
            if geom_id != index:
                raise EmbreeError(f"rtcAttachGeometry gave geomID {geom_id} to mesh {index}")
        lib.rtcCommitScene(self.scene)
        self.check("rtcCommitScene")
        self.handle = int(self.scene)
        self.intersect1 = ctypes.cast(lib.rtcIntersect1, ctypes.c_void_p).value
        self.intersect16 = ctypes.cast(lib.rtcIntersect16, ctypes.c_void_p).value

    def check(self, call: str):
        """Raise :class:`EmbreeError` if the device holds an error (and clear it)."""
        code = self._lib.rtcGetDeviceError(self.device)
        if code:
            name = RTC_ERRORS[code] if 0 <= code < len(RTC_ERRORS) else str(code)
            raise EmbreeError(f"Embree error {name} after {call}")

    def __del__(self):
        lib = getattr(self, "_lib", None)
        if lib is not None:
            if getattr(self, "scene", None):
                lib.rtcReleaseScene(self.scene)
            if self.device:
                lib.rtcReleaseDevice(self.device)

    def __reduce__(self):
        raise TypeError("an Embree scene stays in its process")


def _fill(address, dtype, shape):
    """A numpy view of the ``shape`` buffer at ``address`` (allocated by Embree)."""
    if not address:
        raise EmbreeError("rtcSetNewGeometryBuffer returned no buffer")
    size = int(np.prod(shape)) * np.dtype(dtype).itemsize
    return np.frombuffer((ctypes.c_char * size).from_address(address), dtype=dtype).reshape(shape)


_SCENES = weakref.WeakKeyDictionary()


def stack_scene(stack) -> CScene:
    """The C-API scene of a :class:`~simcore.surfaces.stack.LayerStack` (every interface,
    ``geomID`` = interface index, as :meth:`LayerStack.build_scenes`), built on first use and
    kept while the stack lives; forked processes inherit it."""
    scene = _SCENES.get(stack)
    if scene is None:
        scene = _SCENES[stack] = CScene([(itf.vertices, itf.faces) for itf in stack.interfaces])
    return scene


@intrinsic
def _call3(typingctx, function, a, b):
    """``((void (*)(void *, void *, void *)) function)(a, b, NULL)`` on integer addresses."""
    sig = types.void(types.uint64, types.uint64, types.uint64)

    def codegen(context, builder, signature, args):
        void_p = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [void_p, void_p, void_p])
        fn = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(fn, [builder.inttoptr(args[1], void_p), builder.inttoptr(args[2], void_p), ir.Constant(void_p, None)])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _call_clock(typingctx, function, clock_id, timespec):
    """``((int (*)(int, void *)) function)(clock_id, timespec)`` (``clock_gettime``)."""
    sig = types.int32(types.uint64, types.int32, types.uint64)

    def codegen(context, builder, signature, args):
        void_p = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.IntType(32), [ir.IntType(32), void_p])
        fn = builder.inttoptr(args[0], fnty.as_pointer())
        return builder.call(fn, [args[1], builder.inttoptr(args[2], void_p)])

    return sig, codegen


CLOCK_MONOTONIC = 1
#: address of libc's ``clock_gettime`` (for :func:`monotonic_ns` in compiled code)
CLOCK_GETTIME = ctypes.cast(ctypes.CDLL(None).clock_gettime, ctypes.c_void_p).value


@njit(cache=True, nogil=True)
def monotonic_ns(clock_gettime, timespec):
    """``CLOCK_MONOTONIC`` in nanoseconds from compiled code; ``timespec``: 2 int64 of scratch."""
    _call_clock(np.uint64(clock_gettime), np.int32(CLOCK_MONOTONIC), np.uint64(timespec.ctypes.data))
    return timespec[0] * 1000000000 + timespec[1]


@intrinsic
def _call4(typingctx, function, a, b, c):
    """``((void (*)(void *, void *, void *, void *)) function)(a, b, c, NULL)`` on integer addresses."""
    sig = types.void(types.uint64, types.uint64, types.uint64, types.uint64)

    def codegen(context, builder, signature, args):
        void_p = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [void_p] * 4)
        fn = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(fn, [builder.inttoptr(v, void_p) for v in args[1:]] + [ir.Constant(void_p, None)])
        return context.get_dummy_value()

    return sig, codegen


PACKET = 16
PACKET_WORDS = 21 * PACKET + 16  # RTCRayHit16 (20 or 21 rows of 16 words) and 64-byte alignment


def packet_buffer():
    """Scratch memory for one ``RTCRayHit16`` and its ``valid`` mask (int32[16])."""
    return np.zeros(PACKET_WORDS, np.float32), np.zeros(PACKET + 16, np.int32)


@njit(cache=True, nogil=True)
def intersect_packets(intersect16, scene, origins, directions, order, prim, geom, bary, tfar, rayhit, valid):
    """:func:`intersect_rays` with ``rtcIntersect16``: the rays in sequence ``order`` go to
    Embree 16 at a time (SoA ``RTCRayHit16``: field ``f`` of lane ``l`` at word ``16 f + l``)."""
    base = ((64 - rayhit.ctypes.data % 64) % 64) // 4
    vbase = ((64 - valid.ctypes.data % 64) % 64) // 4
    words = rayhit.view(np.uint32)
    address = np.uint64(rayhit.ctypes.data + 4 * base)
    valid_address = np.uint64(valid.ctypes.data + 4 * vbase)
    scene = np.uint64(scene)
    intersect16 = np.uint64(intersect16)
    n = order.shape[0]
    for start in range(0, n, PACKET):
        lanes = min(PACKET, n - start)
        for l in range(PACKET):
            valid[vbase + l] = -1 if l < lanes else 0
            if l >= lanes:
                continue
            i = order[start + l]
            for q in range(3):
                rayhit[base + PACKET * (_ORG + q) + l] = np.float32(origins[i, q])
                rayhit[base + PACKET * (_DIR + q) + l] = np.float32(directions[i, q])
            rayhit[base + PACKET * _TNEAR + l] = 0.0
            rayhit[base + PACKET * _TIME + l] = 0.0
            rayhit[base + PACKET * _TFAR + l] = TFAR_MAX
            words[base + PACKET * _MASK + l] = RAY_MASK_ALL
            words[base + PACKET * _ID + l] = 0
            words[base + PACKET * _FLAGS + l] = 0
            words[base + PACKET * _PRIM + l] = RTC_INVALID_GEOMETRY_ID
            words[base + PACKET * _GEOM + l] = RTC_INVALID_GEOMETRY_ID
            words[base + PACKET * _INST + l] = RTC_INVALID_GEOMETRY_ID
        _call4(intersect16, valid_address, scene, address)
        for l in range(lanes):
            i = order[start + l]
            p, g = words[base + PACKET * _PRIM + l], words[base + PACKET * _GEOM + l]
            prim[i] = -1 if p == RTC_INVALID_GEOMETRY_ID else np.int64(p)
            geom[i] = -1 if g == RTC_INVALID_GEOMETRY_ID else np.int64(g)
            bary[i, 0] = rayhit[base + PACKET * _U + l]
            bary[i, 1] = rayhit[base + PACKET * _V + l]
            tfar[i] = rayhit[base + PACKET * _TFAR + l]


def rayhit_buffer():
    """Scratch memory for one ``RTCRayHit`` (see the module docstring)."""
    return np.zeros(RAYHIT_WORDS, np.float32)


@njit(cache=True, nogil=True)
def intersect_rays(intersect1, scene, origins, directions, order, prim, geom, bary, tfar, rayhit):
    """Nearest hit of rays ``origins + t directions`` (float64, cast to float32 as embreex's
    callers do) for ``t`` in ``[0, 1e37]``: ``prim``, ``geom`` (-1 for a miss), ``bary`` = the
    hit's ``(u, v)``, ``tfar`` = its distance.  Rays are cast one by one in the sequence
    ``order`` (a permutation of the rays; see :func:`coherent_order`), which changes no result.
    ``rayhit``: :func:`rayhit_buffer`."""
    base = ((16 - rayhit.ctypes.data % 16) % 16) // 4
    words = rayhit.view(np.uint32)
    address = np.uint64(rayhit.ctypes.data + 4 * base)
    scene = np.uint64(scene)
    intersect1 = np.uint64(intersect1)
    for j in range(order.shape[0]):
        i = order[j]
        for q in range(3):
            rayhit[base + _ORG + q] = np.float32(origins[i, q])
            rayhit[base + _DIR + q] = np.float32(directions[i, q])
        rayhit[base + _TNEAR] = 0.0
        rayhit[base + _TIME] = 0.0
        rayhit[base + _TFAR] = TFAR_MAX
        words[base + _MASK] = RAY_MASK_ALL
        words[base + _ID] = 0
        words[base + _FLAGS] = 0
        words[base + _PRIM] = RTC_INVALID_GEOMETRY_ID
        words[base + _GEOM] = RTC_INVALID_GEOMETRY_ID
        words[base + _INST] = RTC_INVALID_GEOMETRY_ID
        _call3(intersect1, scene, address)
        p, g = words[base + _PRIM], words[base + _GEOM]
        prim[i] = -1 if p == RTC_INVALID_GEOMETRY_ID else np.int64(p)
        geom[i] = -1 if g == RTC_INVALID_GEOMETRY_ID else np.int64(g)
        bary[i, 0] = rayhit[base + _U]
        bary[i, 1] = rayhit[base + _V]
        tfar[i] = rayhit[base + _TFAR]


MORTON_BITS = 10  # per axis: a 1024^2 grid of origin cells


@njit(cache=True, nogil=True)
def _spread_bits(v):
    """The low 16 bits of ``v`` moved to the even bit positions (for a 2-d Morton code)."""
    v &= 0xFFFF
    v = (v | (v << 8)) & 0x00FF00FF
    v = (v | (v << 4)) & 0x0F0F0F0F
    v = (v | (v << 2)) & 0x33333333
    v = (v | (v << 1)) & 0x55555555
    return v


@njit(cache=True, nogil=True)
def coherent_order(origins, directions, half, order, keys):
    """Fill ``order`` with the rays sorted by upward/downward direction, then by the Morton
    code of their origin's cell on a ``2^MORTON_BITS`` grid over ``[-half, half]^2``: nearby
    rays are cast one after the other, so they find the same BVH nodes in the cache.
    ``keys``: int64 scratch as long as ``order``."""
    cells = 1 << MORTON_BITS
    scale = cells / (2.0 * half)
    for i in range(order.shape[0]):
        cx = min(max(int((origins[i, 0] + half) * scale), 0), cells - 1)
        cy = min(max(int((origins[i, 1] + half) * scale), 0), cells - 1)
        up = 1 if directions[i, 2] > 0.0 else 0
        keys[i] = (up << (2 * MORTON_BITS)) | (_spread_bits(np.int64(cx)) << 1) | _spread_bits(np.int64(cy))
    _radix_argsort(keys, 2 * MORTON_BITS + 1, order)


RADIX_BITS = 11


@njit(cache=True, nogil=True)
def _radix_argsort(keys, key_bits, order):
    """``order`` = a stable argsort of the non-negative ``keys`` below ``2^key_bits`` (LSD radix
    sort, ``RADIX_BITS`` per pass): linear in the number of keys, unlike a comparison sort."""
    n = keys.shape[0]
    src = np.arange(n)
    dst = np.empty(n, np.int64)
    count = np.empty((1 << RADIX_BITS) + 1, np.int64)
    mask = (1 << RADIX_BITS) - 1
    for shift in range(0, key_bits, RADIX_BITS):
        count[:] = 0
        for i in range(n):
            count[((keys[i] >> shift) & mask) + 1] += 1
        for b in range(1 << RADIX_BITS):
            count[b + 1] += count[b]
        for j in range(n):
            i = src[j]
            b = (keys[i] >> shift) & mask
            dst[count[b]] = i
            count[b] += 1
        src, dst = dst, src
    order[:] = src
