"""A stack of heightfield interfaces and the Embree scenes that bound each medium.

Interface ``i`` (top first) separates medium ``i`` (above) from medium ``i + 1`` (below);
medium 0 is air.  Interfaces are lowered so that interface ``i + 1`` lies entirely below
interface ``i`` with a clearance ``thickness`` (the scene's ``thickness``, in height units:
the lowest point of interface ``i`` lies ``thickness`` above the highest point of interface
``i + 1``), so no two interfaces ever touch.  A photon in medium ``m`` can only meet interfaces ``m - 1`` (above)
and ``m`` (below) first, so one cast per bounce against one Embree scene of all interfaces
suffices (:attr:`LayerStack.medium_scenes`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from embreex import rtcore_scene
from embreex.mesh_construction import TriangleMesh
from numba import njit

from .heightfield import HeightfieldSpec, cached_heightfield, heightfield_triangles

from ..scene import DEFAULT_THICKNESS


@dataclass
class Interface:
    spec: HeightfieldSpec
    z_offset: float
    vertices: np.ndarray  # (V, 3) float64
    faces: np.ndarray  # (F, 3) int32
    face_normals: np.ndarray  # (F, 3) unit, +z hemisphere
    z_min: float
    z_max: float


@njit(cache=True)
def unit_face_normals(vertices, faces):
    """Unit normals ``(F, 3)`` of triangles ``faces`` (right-hand rule of their vertex order,
    as trimesh's ``face_normals``), without the mesh-sized temporaries of a vectorised form."""
    out = np.empty((faces.shape[0], 3))
    for i in range(faces.shape[0]):
        a, b, c = vertices[faces[i, 0]], vertices[faces[i, 1]], vertices[faces[i, 2]]
        e1x, e1y, e1z = b[0] - a[0], b[1] - a[1], b[2] - a[2]
        e2x, e2y, e2z = c[0] - a[0], c[1] - a[1], c[2] - a[2]
        nx, ny, nz = e1y * e2z - e1z * e2y, e1z * e2x - e1x * e2z, e1x * e2y - e1y * e2x
        norm = np.sqrt(nx * nx + ny * ny + nz * nz)
        out[i, 0], out[i, 1], out[i, 2] = nx / norm, ny / norm, nz / norm
    return out


class LayerStack:
    """Meshes for every interface plus per-medium Embree scenes."""

    def __init__(self, specs: list[HeightfieldSpec], thickness: float = DEFAULT_THICKNESS, cache_dir=None):
        t0 = time.perf_counter()
        self.size = specs[0].size
        self.periodic = all(s.periodic for s in specs)
        if any(s.size != self.size for s in specs):
            raise ValueError("all interfaces of a stack must share the patch size")
        self.interfaces: list[Interface] = []
        z_offset = 0.0
        for i, spec in enumerate(specs):
            heights = cached_heightfield(spec, cache_dir)
            if i > 0:
                z_offset = self.interfaces[-1].z_min - thickness - float(heights.max())
            vertices, faces = heightfield_triangles(heights, spec.size, z_offset)
            self.interfaces.append(
                Interface(
                    spec=spec,
                    z_offset=z_offset,
                    vertices=vertices,
                    faces=faces,
                    face_normals=unit_face_normals(vertices, faces),
                    z_min=float(heights.min()) + z_offset,
                    z_max=float(heights.max()) + z_offset,
                )
            )
        self._scenes = None
        self._pack()
        self.mesh_s = time.perf_counter() - t0

    @classmethod
    def from_meshes(cls, meshes, size: float, thickness: float = DEFAULT_THICKNESS, periodic: bool = False):
        """A stack of arbitrary triangle meshes (top first), e.g. the procedural sandpaper.

        Each mesh must cover the square ``[-size/2, size/2]^2`` and its face normals must point
        into the medium above it (outwards; overhangs are fine); interfaces below the first are lowered like heightfield layers.  ``periodic``
        may only be set when every mesh tiles the plane with period ``size``.
        """
        self = cls.__new__(cls)
        t0 = time.perf_counter()
        self.size = float(size)
        self.periodic = periodic
        self.interfaces = []
        z_offset = 0.0
        for i, mesh in enumerate(meshes):
            v = np.asarray(mesh.vertices, dtype=np.float64).copy()
            if i > 0:
                z_offset = self.interfaces[-1].z_min - thickness - float(v[:, 2].max())
                v[:, 2] += z_offset
            normals = np.asarray(mesh.face_normals)
            self.interfaces.append(Interface(spec=None, z_offset=z_offset, vertices=v,
                                             faces=np.asarray(mesh.faces, dtype=np.int32), face_normals=normals,
                                             z_min=float(v[:, 2].min()), z_max=float(v[:, 2].max())))
        self._scenes = None
        self._pack()
        self.mesh_s = time.perf_counter() - t0
        return self

    def _pack(self):
        """Store all interfaces in shared arrays (one copy of the geometry); each interface's
        ``vertices``, ``faces`` (its own vertex numbering) and ``face_normals`` become views."""
        v_off = np.cumsum([0] + [len(i.vertices) for i in self.interfaces])
        f_off = np.cumsum([0] + [len(i.faces) for i in self.interfaces])
        vertices = np.concatenate([i.vertices for i in self.interfaces])
        faces = np.concatenate([i.faces for i in self.interfaces]).astype(np.int32)
        normals = np.concatenate([i.face_normals for i in self.interfaces])
        for k, itf in enumerate(self.interfaces):
            itf.vertices = vertices[v_off[k]:v_off[k + 1]]
            itf.faces = faces[f_off[k]:f_off[k + 1]]
            itf.face_normals = normals[f_off[k]:f_off[k + 1]]
        self._packed = (vertices, faces, normals, f_off[:-1].astype(np.int64), v_off[:-1].astype(np.int64))

    @property
    def packed_geometry(self):
        """All interfaces for compiled code: ``(vertices, faces, face_normals, face_offsets,
        vertex_offsets)``; triangle ``p`` of interface ``i`` is row ``face_offsets[i] + p`` and its
        vertex ``j`` is ``vertices[vertex_offsets[i] + faces[row, j]]``."""
        if getattr(self, "_packed", None) is None:
            self._pack()
        return self._packed

    def __getstate__(self):  # Embree scenes stay in their process
        state = self.__dict__.copy()
        state["_scenes"] = None
        return state

    @property
    def n_interfaces(self) -> int:
        return len(self.interfaces)

    def build_scenes(self):
        """Embree scene(s) per medium and the map (medium, geomID) -> interface index.

        Interfaces separate space (each lies entirely below the one above), so the nearest
        hit of a ray that starts in medium ``m`` is always on interface ``m - 1`` or ``m``:
        one Embree scene holding every interface once serves every medium (geomID = the
        interface index), which halves the BVH memory of a stack.
        """
        scene = rtcore_scene.EmbreeScene()
        for iface in self.interfaces:
            TriangleMesh(scene, iface.vertices.astype(np.float32), iface.faces)
        ids = np.arange(self.n_interfaces, dtype=np.int64)
        self._scenes = ([scene] * (self.n_interfaces + 1), [ids] * (self.n_interfaces + 1))
        return self._scenes

    @property
    def medium_scenes(self):
        if self._scenes is None:
            self.build_scenes()
        return self._scenes

    def face_normals_of(self, iface: np.ndarray, prim: np.ndarray) -> np.ndarray:
        """Upward unit normals of the hit triangles, gathered over interfaces."""
        out = np.empty((len(prim), 3))
        for i, itf in enumerate(self.interfaces):
            sel = iface == i
            if sel.any():
                out[sel] = itf.face_normals[prim[sel]]
        return out
