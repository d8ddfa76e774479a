"""What reproduces, and how (docs/conventions.md, "Reproducibility").

* **Bit for bit on one machine**: the same seed, photons and ``--chunk-photons`` give identical
  output files, in a fresh process and with a cold heightfield cache.
* **Statistically across machines**: another host may take other code paths: Embree's and numba's
  instruction set, numpy's SIMD dispatch, OpenBLAS's kernel (the heightfield's matrix product).
  The narrowest of them that software can select on an x86-64 host stands in for another machine
  here (``SIMCORE_EMBREE_CONFIG=isa=sse4.2``, ``NUMBA_CPU_NAME=generic``, numpy's AVX/AVX2/FMA
  dispatch disabled, OpenBLAS's Prescott kernel), beside an independent photon seed.  Both must
  agree with the first run within their errors: every lobe cell's ADM and S0, and the energy split.
  (Whether the narrow paths are also bit-identical depends on the host; docs/conventions.md records
  what was measured.)

Thresholds are statistical, not picked: per-cell z-scores of the difference of two runs, against
the Bonferroni-corrected normal quantile at a family-wise 1e-3 over the compared cells; the
energy split within 4 combined binomial standard errors.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import norm

from simcore.analysis.answer import CellSpec
from simcore.analysis.intervals import dm_estimate

SCENE = """name: repro
layers:
  - {material: dielectric, ior: IOR, roughness: 0.3}
  - {material: dielectric, ior: 2.4, roughness: 0.3}
wavelengths_nm: [460, 540, 620]
polarisation: both
mesh: {resolution: 128}
sensor: {resolution: 64}
"""
PHOTONS, CHUNK, BATCHES = 131_072, 2_048, 16
FAMILY_ALPHA = 1e-3
#: the narrowest code paths software can select on an x86-64 host (SSE4.2, no AVX)
NARROW_ISA = {"SIMCORE_EMBREE_CONFIG": "isa=sse4.2", "NUMBA_CPU_NAME": "generic",
              "NPY_DISABLE_CPU_FEATURES": "AVX AVX2 FMA3 F16C AVX512F AVX512CD AVX512_SKX",
              "OPENBLAS_CORETYPE": "Prescott"}


def run(tmp_path, name, seed=5, ior=1.5, **env):
    scene = tmp_path / f"scene-{name}.yaml"
    scene.write_text(SCENE.replace("IOR", str(ior)))
    out = tmp_path / name
    full_env = dict(os.environ, SIMCORE_CACHE=str(tmp_path / f"cache-{name}"), **env)  # a cold cache per run
    cmd = [sys.executable, "-m", "simcore.cli", "run", str(scene), "--theta", "60", "--photons", str(PHOTONS),
           "--seed", str(seed), "--workers", "1", "--chunk-photons", str(CHUNK), "--batches", str(BATCHES),
           "--batch-images", "--out", str(out)]
    p = subprocess.run(cmd, capture_output=True, text=True, env=full_env, timeout=600)
    assert p.returncode == 0, p.stderr[-2000:]
    return {"summary": json.loads((out / "summary.json").read_text()), "batches": dict(np.load(out / "batches.npz")),
            "exr": (out / "sensor.exr").read_bytes()}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("repro")
    return {"first": run(tmp, "first"), "again": run(tmp, "again"),
            "narrow_isa": run(tmp, "narrow_isa", **NARROW_ISA),
            "other_seed": run(tmp, "other_seed", seed=6),
            "other_surface": run(tmp, "other_surface", seed=6, ior=1.6)}  # the negative control


def cells(r):
    grid = CellSpec(dtheta_deg=10.0).build(64)
    b = r["batches"]
    return dm_estimate(grid.bin(b["pol"]), grid.bin(b["nonpol"]), b["n_hit"])


def test_a_rerun_on_this_machine_is_bit_identical(runs):
    a, b = runs["first"], runs["again"]
    assert a["exr"] == b["exr"]
    for key in a["batches"]:
        assert np.array_equal(a["batches"][key], b["batches"][key])
    assert a["summary"]["counters"] == b["summary"]["counters"]
    assert a["summary"]["energy"] == b["summary"]["energy"]
    assert a["summary"]["timing"]["casts"] == b["summary"]["timing"]["casts"]


def largest_z(runs, other):
    """The largest |z| of the lobe cells' ADM and S0 between the first run and ``other``, the
    critical value, and the energy split's largest difference in combined binomial errors."""
    a, b = cells(runs["first"]), cells(runs[other])
    # the lobe: cells bright in both runs, with finite errors
    peak = np.minimum(a.f_pol.min(-1), b.f_pol.min(-1))
    lobe = (peak >= 0.05 * peak.max()) & np.isfinite(a.se_adm) & np.isfinite(b.se_adm)
    m = int(lobe.sum())
    assert m >= 10
    z_crit = norm.isf(FAMILY_ALPHA / (2 * 2 * m))  # two-sided, ADM and S0 of m cells
    se = np.hypot(a.se_adm[lobe], b.se_adm[lobe])
    z_adm = (a.adm[lobe] - b.adm[lobe]) / se
    # S0 of the polarised simulation at the middle wavelength, its error from the batch scatter
    grid = CellSpec(dtheta_deg=10.0).build(64)
    s0 = [grid.bin(runs[k]["batches"]["pol"])[:, lobe, 1] for k in ("first", other)]
    mean = [x.mean(0) for x in s0]
    se0 = np.hypot(*[x.std(0, ddof=1) / np.sqrt(len(x)) for x in s0])
    z_s0 = (mean[0] - mean[1]) / se0
    # the energy split (fractions of the photons that hit): binomial errors
    ea, eb = runs["first"]["summary"]["energy"]["pol"], runs[other]["summary"]["energy"]["pol"]
    n = runs["first"]["summary"]["counters"]["hit"]
    z_energy = 0.0
    for key in ("R_single", "R_multi", "T_single", "T_multi"):
        pa, pb = np.asarray(ea[key]), np.asarray(eb[key])
        p = 0.5 * (pa + pb)
        z_energy = max(z_energy, float(np.max(np.abs(pa - pb) / (np.sqrt(2 * p * (1 - p) / n) + 1e-12))))
    return float(np.max(np.abs(z_adm))), float(np.max(np.abs(z_s0))), z_crit, z_energy


@pytest.mark.parametrize("other", ["narrow_isa", "other_seed"])
def test_the_answers_agree_within_their_errors(runs, other):
    z_adm, z_s0, z_crit, z_energy = largest_z(runs, other)
    assert z_adm < z_crit and z_s0 < z_crit, (z_adm, z_s0, z_crit)
    assert z_energy <= 4.0


def test_the_comparison_tells_another_surface_apart(runs):
    # ior 1.6 instead of 1.5 on the top layer: the same statistics must reject it
    z_adm, z_s0, z_crit, z_energy = largest_z(runs, "other_surface")
    assert max(z_adm, z_s0) > z_crit or z_energy > 4.0, (z_adm, z_s0, z_crit, z_energy)
