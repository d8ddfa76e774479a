"""Materials below an interface: their complex refractive index per wavelength.

* ``dielectric``: constant real index (no dispersion).
* ``conductor``: a named metal from the refractiveindex.info database shipped offline by the
  PyPI package ``refractiveindex`` (dataset recorded in every output), or a constant ``n + ik``.
* ``mirror``: a 100 % reflective surface with no polarisation change other than a perfect
  conductor's (``r_s = -1, r_p = +1``), for the Heitz comparison (paper §4.1).

Indices use the convention ``n + i k`` with ``k >= 0`` (absorbing), matching
:mod:`simcore.optics.fresnel`.
"""

from __future__ import annotations

import importlib.metadata
import json
import os
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from .errors import InputError
from .io import atomic_path

#: Named metals -> (shelf, book, page) of the refractiveindex.info database.
METALS = {
    "gold": ("main", "Au", "McPeak"),
    "silver": ("main", "Ag", "McPeak"),
    "copper": ("main", "Cu", "McPeak"),
    "aluminium": ("main", "Al", "McPeak"),
}
METAL_ALIASES = {"aluminum": "aluminium", "au": "gold", "ag": "silver", "cu": "copper", "al": "aluminium"}

#: Stand-in index of the mirror: a perfect electric conductor (|eta| -> infinity).
MIRROR_ETA = 1e12j


@dataclass(frozen=True)
class Material:
    kind: str  # "dielectric" | "conductor" | "mirror"
    ior: float | None = None  # dielectric
    n: float | None = None  # constant conductor
    k: float | None = None
    metal: str | None = None  # named conductor

    @property
    def transmissive(self) -> bool:
        return self.kind == "dielectric"

    @property
    def dispersive(self) -> bool:
        """True when the index depends on wavelength (only tabulated metals here)."""
        return self.kind == "conductor" and self.metal is not None

    def describe(self) -> str:
        if self.kind == "dielectric":
            return f"dielectric(ior={self.ior:g})"
        if self.kind == "mirror":
            return "mirror"
        if self.metal:
            return f"{self.metal}[{'/'.join(METALS[self.metal])}]"
        return f"conductor(n={self.n:g}, k={self.k:g})"

    def dataset(self) -> str | None:
        """Provenance of tabulated optical constants, for output files."""
        if self.metal is None:
            return None
        known = _lookups(self.metal)
        if "database" not in known:
            import refractiveindex

            known["database"] = str(refractiveindex.DATABASE_VERSION)
            _remember(self.metal)
        shelf, book, page = METALS[self.metal]
        return f"refractiveindex.info {shelf}/{book}/{page} (database {known['database']})"

    def index(self, wavelengths_nm) -> np.ndarray:
        """Complex refractive index at each wavelength (nm), shape ``(K,)``."""
        wl = np.atleast_1d(np.asarray(wavelengths_nm, dtype=float))
        if self.kind == "dielectric":
            return np.full(wl.shape, complex(self.ior))
        if self.kind == "mirror":
            return np.full(wl.shape, MIRROR_ETA)
        if self.metal is None:
            return np.full(wl.shape, complex(self.n, self.k))
        return np.array([metal_index(self.metal, float(w)) for w in wl])


@lru_cache(maxsize=None)
def _metal_table(metal: str):
    from refractiveindex import RefractiveIndexMaterial

    shelf, book, page = METALS[metal]
    return RefractiveIndexMaterial(shelf=shelf, book=book, page=page)


# ----------------------------------------------------------------------------- lookup cache
# Importing refractiveindex and parsing its catalog take about a second, in every process that
# asks for a metal (every campaign chunk).  The values a process looked up are kept in
# ``$SIMCORE_CACHE/metals/<metal>-refractiveindex-<version>.json`` (the package's version pins the
# database it ships) and read back from there: the same floats, exactly (JSON keeps a float's repr).
def _lookup_cache_path(metal: str) -> Path:
    try:
        version = importlib.metadata.version("refractiveindex")
    except importlib.metadata.PackageNotFoundError:
        version = "unknown"
    root = Path(os.environ.get("SIMCORE_CACHE", Path.home() / ".cache" / "simcore"))
    return root / "metals" / f"{metal}-refractiveindex-{version}.json"


@lru_cache(maxsize=None)
def _lookups(metal: str) -> dict:
    """The cached lookups of ``metal`` (``{"range_nm": [lo, hi], "index": {repr(wl): [n, k]}}``), kept
    in memory and written back by :func:`_remember`."""
    try:
        data = json.loads(_lookup_cache_path(metal).read_text())
    except (OSError, ValueError):
        data = {}
    data.setdefault("index", {})
    return data


def _remember(metal: str) -> None:
    path = _lookup_cache_path(metal)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(path) as tmp:
            tmp.write_text(json.dumps(_lookups(metal), sort_keys=True))
    except OSError:
        pass  # a read-only cache is not an error: the values are still returned


def metal_wavelength_range_nm(metal: str) -> tuple[float, float]:
    known = _lookups(metal)
    if "range_nm" not in known:
        lo, hi = _metal_table(metal).get_wl_range()
        known["range_nm"] = [float(lo), float(hi)]
        _remember(metal)
    lo, hi = known["range_nm"]
    return float(lo), float(hi)


@lru_cache(maxsize=None)
def metal_index(metal: str, wavelength_nm: float) -> complex:
    known, key = _lookups(metal)["index"], repr(float(wavelength_nm))
    if key not in known:
        table = _metal_table(metal)
        known[key] = [float(table.get_refractive_index(wavelength_nm)), float(table.get_extinction_coefficient(wavelength_nm))]
        _remember(metal)
    n, k = known[key]
    return complex(n, k)


def canonical_metal(name: str, field: str) -> str:
    key = str(name).strip().lower()
    key = METAL_ALIASES.get(key, key)
    if key not in METALS:
        raise InputError(field, f"unknown metal {name!r}", ", ".join(sorted(METALS)))
    return key
