"""Scene files (YAML) as validated, immutable data.

A scene lists its interfaces top first; layer ``i`` names the material *below* interface
``i`` (air lies above interface 0).  See README.md ("Scene format") for the schema.
Every field is checked before any work starts; a problem raises :class:`InputError`
naming the field and the allowed range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import yaml

from .errors import InputError
from .materials import Material, canonical_metal, metal_wavelength_range_nm

DEFAULT_WAVELENGTHS_NM = (380.0, 420.0, 460.0, 500.0, 540.0, 580.0, 620.0, 660.0, 700.0)
POLARISATION_MODES = ("polarised", "unpolarised", "both")
MAX_LAYERS = 8
ROUGHNESS_RANGE = (1e-3, 4.0)
IOR_RANGE = (1e-3, 20.0)
K_RANGE = (0.0, 100.0)
WAVELENGTH_RANGE_NM = (100.0, 20000.0)
MESH_RESOLUTION_RANGE = (8, 8192)
SENSOR_RESOLUTION_RANGE = (8, 4096)
#: Default mesh sampling: patch edge = PATCH_CORRELATION_LENGTHS correlation lengths (2/alpha) of
#: the smoothest layer; grid spacing = one correlation length / SAMPLES_PER_CORRELATION_LENGTH of
#: each layer's roughest axis (paper: 400 units, 256^2 for alpha = 0.1, i.e. 20 correlation lengths;
#: over 20 correlation lengths the patch's mean-square slope still scatters by ~10 % between
#: seeds, over 50-60 by ~1-3 %, see tests/test_heightfield.py).
PATCH_CORRELATION_LENGTHS = 50.0
SAMPLES_PER_CORRELATION_LENGTH = 8.0
DEFAULT_RESOLUTION_RANGE = (256, 2048)
#: The clearance between consecutive interfaces, in height units (simcore.surfaces.stack): the
#: lowest point of an interface lies this far above the highest point of the next one down.
DEFAULT_THICKNESS = 1.0
THICKNESS_RANGE = (0.0, 1e4)  # (open, closed]


@dataclass(frozen=True)
class Layer:
    """One rough interface; the material is the medium below it."""

    material: Material
    alpha_x: float  # Beckmann roughness along the world x axis (per-axis slope std alpha / sqrt 2)
    alpha_y: float  # Beckmann roughness along the world y axis

    @property
    def isotropic(self) -> bool:
        return self.alpha_x == self.alpha_y

    def describe(self) -> str:
        rough = f"{self.alpha_x:g}" if self.isotropic else f"{self.alpha_x:g}/{self.alpha_y:g}"
        return f"{self.material.describe()} alpha={rough}"


@dataclass(frozen=True)
class MeshOptions:
    """How the layers' heightfields are sampled."""

    size: float | None = None  # patch edge in height units; None: :meth:`Scene.patch_size`
    resolution: tuple[int, ...] | None = None  # grid points per edge, one per layer; None: the default
    waves: int = 1000  # random cosines summed per heightfield
    seed: int = 7  # layer i uses the heightfield seed 1000 * seed + i


@dataclass(frozen=True)
class SensorOptions:
    """The hemisphere sensor (layout: docs/conventions.md, section 6)."""

    resolution: int = 256  # pixels per image edge
    lower: bool = False  # also record the lower (transmission) hemisphere


@dataclass(frozen=True)
class Scene:
    """A layer stack under vacuum and what to record of it (parsed by :func:`scene_from_dict`)."""

    name: str  # label used in outputs
    layers: tuple[Layer, ...]  # top to bottom, at most MAX_LAYERS
    wavelengths_nm: tuple[float, ...] = DEFAULT_WAVELENGTHS_NM  # output wavelengths, in nm
    polarisation: str = "both"  # one of POLARISATION_MODES: "polarised", "unpolarised" or "both"
    mesh: MeshOptions = field(default_factory=MeshOptions)
    sensor: SensorOptions = field(default_factory=SensorOptions)
    thickness: float = DEFAULT_THICKNESS  # layer separation in height units (DEFAULT_THICKNESS); no effect with one layer

    @property
    def isotropic(self) -> bool:
        return all(layer.isotropic for layer in self.layers)

    @property
    def transmissive_bottom(self) -> bool:
        return self.layers[-1].material.transmissive

    def patch_size(self) -> float:
        if self.mesh.size is not None:
            return self.mesh.size
        # the patch spans PATCH_CORRELATION_LENGTHS^2 correlation cells (2/alpha_x by 2/alpha_y) of
        # the layer with the largest cells: 100/alpha for isotropic layers; for anisotropic ones the
        # geometric mean keeps the cell count without wasting resolution on the smooth axis
        alpha_eff = min(math.sqrt(l.alpha_x * l.alpha_y) for l in self.layers)
        return PATCH_CORRELATION_LENGTHS * 2.0 / alpha_eff

    def mesh_resolutions(self) -> tuple[int, ...]:
        if self.mesh.resolution is not None:
            return self.mesh.resolution
        size = self.patch_size()
        out = []
        for layer in self.layers:
            corr = 2.0 / max(layer.alpha_x, layer.alpha_y)
            res = SAMPLES_PER_CORRELATION_LENGTH * size / corr
            res = int(math.ceil(res / 64.0) * 64)
            out.append(min(max(res, DEFAULT_RESOLUTION_RANGE[0]), DEFAULT_RESOLUTION_RANGE[1]))
        return tuple(out)

    def with_overrides(self, **kw) -> "Scene":
        return replace(self, **kw)


# ----------------------------------------------------------------------------- parsing


def _number(value, fld, lo=None, hi=None, lo_open=False, integer=False):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(fld, f"expected a number, got {value!r}", _range_text(lo, hi, lo_open))
    try:
        v = float(value)
    except OverflowError:  # an integer beyond float range
        raise InputError(fld, "number too large", _range_text(lo, hi, lo_open)) from None
    if integer and math.isfinite(v) and not v.is_integer():
        raise InputError(fld, f"expected a whole number, got {value!r}", _range_text(lo, hi, lo_open))
    if not math.isfinite(v):
        raise InputError(fld, f"expected a finite number, got {value!r}", _range_text(lo, hi, lo_open))
    too_low = lo is not None and (v <= lo if lo_open else v < lo)
    if too_low or (hi is not None and v > hi):
        raise InputError(fld, f"{value!r} is out of range", _range_text(lo, hi, lo_open))
    return int(v) if integer else v


def _range_text(lo, hi, lo_open=False):
    if lo is None and hi is None:
        return None
    left = "(" if lo_open else "["
    return f"{left}{lo:g}, {hi:g}]" if hi is not None else f"> {lo:g}" if lo_open else f">= {lo:g}"


def _key_text(key) -> str:
    """A mapping key as it can stand in a one-line message (quoted when not plain text)."""
    text = str(key)
    return text if text and text.isprintable() and text.strip() == text else repr(key)


def _mapping(value, fld, allowed_keys):
    if not isinstance(value, dict):
        raise InputError(fld, f"expected a mapping, got {type(value).__name__}", ", ".join(allowed_keys))
    unknown = sorted(_key_text(k) for k in value if k not in allowed_keys)
    if unknown:
        raise InputError(f"{fld}.{unknown[0]}" if fld != "scene" else unknown[0], "unknown field", ", ".join(allowed_keys))
    return value


def _roughness(value, fld):
    if isinstance(value, (list, tuple)):
        if len(value) != 2:
            raise InputError(fld, "expected a number or [alpha_x, alpha_y]", f"{ROUGHNESS_RANGE[0]:g}..{ROUGHNESS_RANGE[1]:g}")
        ax = _number(value[0], f"{fld}[0]", *ROUGHNESS_RANGE)
        ay = _number(value[1], f"{fld}[1]", *ROUGHNESS_RANGE)
        return ax, ay
    a = _number(value, fld, *ROUGHNESS_RANGE)
    return a, a


LAYER_KEYS = ("material", "ior", "roughness", "metal", "n", "k")


def _layer(raw, fld) -> Layer:
    raw = _mapping(raw, fld, LAYER_KEYS)
    kind = raw.get("material")
    if kind not in ("dielectric", "conductor", "mirror"):
        raise InputError(f"{fld}.material", f"{kind!r} is not a material", "dielectric, conductor, mirror")
    if "roughness" not in raw:
        raise InputError(f"{fld}.roughness", "missing", "a number or [alpha_x, alpha_y] in " + _range_text(*ROUGHNESS_RANGE))
    ax, ay = _roughness(raw["roughness"], f"{fld}.roughness")
    extra = {"dielectric": ("ior",), "conductor": ("metal", "n", "k"), "mirror": ()}[kind]
    stray = [k for k in raw if k not in ("material", "roughness") + extra]
    if stray:
        raise InputError(f"{fld}.{stray[0]}", f"not a field of a {kind}", ", ".join(("material", "roughness") + extra))
    if kind == "dielectric":
        if "ior" not in raw:
            raise InputError(f"{fld}.ior", "missing", _range_text(0, IOR_RANGE[1], True))
        material = Material("dielectric", ior=_number(raw["ior"], f"{fld}.ior", 0.0, IOR_RANGE[1], lo_open=True))
    elif kind == "mirror":
        material = Material("mirror")
    elif "metal" in raw:
        if "n" in raw or "k" in raw:
            raise InputError(f"{fld}.metal", "give either metal or n and k, not both")
        material = Material("conductor", metal=canonical_metal(raw["metal"], f"{fld}.metal"))
    else:
        if "n" not in raw or "k" not in raw:
            raise InputError(f"{fld}.n", "a conductor needs metal, or both n and k")
        n = _number(raw["n"], f"{fld}.n", 0.0, IOR_RANGE[1], lo_open=True)
        k = _number(raw["k"], f"{fld}.k", *K_RANGE)
        material = Material("conductor", n=n, k=k)
    return Layer(material, ax, ay)


SCENE_KEYS = ("name", "layers", "wavelengths_nm", "polarisation", "mesh", "sensor", "thickness")


def scene_from_dict(raw, default_name="scene") -> Scene:
    """Validate a parsed scene mapping and build a :class:`Scene`."""
    raw = _mapping(raw, "scene", SCENE_KEYS) if raw is not None else {}
    name = str(raw.get("name", default_name))
    layers_raw = raw.get("layers")
    if not isinstance(layers_raw, list) or not layers_raw:
        raise InputError("layers", "expected a non-empty list of layers, top first", f"1..{MAX_LAYERS} layers")
    if len(layers_raw) > MAX_LAYERS:
        raise InputError("layers", f"{len(layers_raw)} layers", f"1..{MAX_LAYERS} layers")
    layers = tuple(_layer(l, f"layers[{i}]") for i, l in enumerate(layers_raw))
    for i, layer in enumerate(layers[:-1]):
        if not layer.material.transmissive:
            raise InputError(f"layers[{i}].material", f"a {layer.material.kind} is opaque and must be the bottom layer", "dielectric above the bottom layer")

    wl_raw = raw.get("wavelengths_nm", list(DEFAULT_WAVELENGTHS_NM))
    if isinstance(wl_raw, (int, float)) and not isinstance(wl_raw, bool):
        wl_raw = [wl_raw]
    if not isinstance(wl_raw, list) or not wl_raw:
        raise InputError("wavelengths_nm", "expected a non-empty list of wavelengths in nm", _range_text(*WAVELENGTH_RANGE_NM))
    wavelengths = tuple(_number(w, f"wavelengths_nm[{i}]", *WAVELENGTH_RANGE_NM) for i, w in enumerate(wl_raw))
    if len(set(wavelengths)) != len(wavelengths):
        raise InputError("wavelengths_nm", "wavelengths repeat", "distinct values")
    for i, layer in enumerate(layers):
        if layer.material.metal:
            lo, hi = metal_wavelength_range_nm(layer.material.metal)
            for j, w in enumerate(wavelengths):
                if not lo <= w <= hi:
                    raise InputError(f"wavelengths_nm[{j}]", f"{w:g} nm is outside the data of {layer.material.describe()}", f"[{lo:g}, {hi:g}] nm")

    pol = raw.get("polarisation", "both")
    if pol not in POLARISATION_MODES:
        raise InputError("polarisation", f"{pol!r}", ", ".join(POLARISATION_MODES))

    mesh_raw = _mapping(raw.get("mesh") or {}, "mesh", ("size", "resolution", "waves", "seed"))
    size = mesh_raw.get("size")
    if size is not None:
        size = _number(size, "mesh.size", 0.0, 1e7, lo_open=True)
    res = mesh_raw.get("resolution")
    if res is not None:
        values = res if isinstance(res, list) else [res] * len(layers)
        if len(values) != len(layers):
            raise InputError("mesh.resolution", f"{len(values)} values for {len(layers)} layers", "one number, or one per layer")
        res = tuple(_number(v, "mesh.resolution", *MESH_RESOLUTION_RANGE, integer=True) for v in values)
    waves = _number(mesh_raw.get("waves", 1000), "mesh.waves", 1, 100000, integer=True)
    seed = _number(mesh_raw.get("seed", 7), "mesh.seed", 0, 2**32 - 1, integer=True)

    thickness = _number(raw.get("thickness", DEFAULT_THICKNESS), "thickness", *THICKNESS_RANGE, lo_open=True)

    sensor_raw = _mapping(raw.get("sensor") or {}, "sensor", ("resolution", "lower"))
    sres = _number(sensor_raw.get("resolution", 256), "sensor.resolution", *SENSOR_RESOLUTION_RANGE, integer=True)
    lower = sensor_raw.get("lower", False)
    if not isinstance(lower, bool):
        raise InputError("sensor.lower", f"expected true or false, got {lower!r}", "true, false")

    return Scene(
        name=name,
        layers=layers,
        wavelengths_nm=wavelengths,
        polarisation=pol,
        mesh=MeshOptions(size=size, resolution=res, waves=waves, seed=seed),
        sensor=SensorOptions(resolution=sres, lower=lower),
        thickness=thickness,
    )


def load_scene(path) -> Scene:
    """Read and validate a scene YAML file."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise InputError("scene", f"cannot read {path}: {exc.strerror or exc}") from None
    try:
        raw = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark else ""
        raise InputError("scene", f"{path} is not valid YAML{where}") from None
    except (ValueError, KeyError, AttributeError, TypeError, RecursionError, OverflowError):
        # PyYAML's constructors raise these for malformed tagged values (!!int abc, bad dates)
        raise InputError("scene", f"{path} is not valid YAML (a malformed value)") from None
    if raw is not None and not isinstance(raw, dict):
        raise InputError("scene", f"{path} must hold a mapping of scene fields", ", ".join(SCENE_KEYS))
    return scene_from_dict(raw, default_name=path.stem)
