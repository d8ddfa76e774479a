"""The effect planner: which effects a run simulates, which it skips, and why.

Exact skips (they cannot change the requested outputs):

* spectral channels collapse to one when no material depends on wavelength;
* Stokes vectors instead of Mueller matrices unless the Mueller-matrix BRDF is asked for
  (the input is unpolarised);
* no polarised state when only non-polarised results are asked for, no scalar
  intensity when only polarised ones are;
* no lower sensor image unless asked (the transmitted energy split is still counted);
* a single-interface scene needs no inter-layer transport (one mesh, one medium scene).

Approximate skip (opt-in with ``tolerance``, :mod:`simcore.pilot`): polarisation is switched
off when the fast Smith model's interval on the largest difference magnitude over the lobe lies
below the tolerance, or, where that interval straddles it, when the brute-force paired pilot's
estimate plus two noise floors does.  Which model decided, and the bound, are recorded.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

from .scene import Scene


@dataclass
class Skip:
    """One effect the run does not simulate."""

    effect: str  # what is skipped, e.g. "lower sensor image"
    reason: str  # why, in one sentence (printed by ``simcore plan`` and kept in summary.json)
    exact: bool = True  # True: the skip cannot change any requested output
    #: for an approximate skip, the bound on the largest difference magnitude it can cause
    #: (the fast model's upper interval end, or the brute-force pilot's estimate plus its noise
    #: allowance); 0 for exact skips
    error_bound: float | None = 0.0


@dataclass
class Plan:
    """What one run simulates, derived from the scene and the requested outputs (:func:`make_plan`)."""

    wavelengths_nm: tuple  # every output wavelength, in nm
    traced_channels: int  # wavelength channels traced (1 when no material depends on wavelength)
    polarised: bool  # carry a polarised state (Stokes vector or Mueller matrix)
    nonpol: bool  # carry the non-polarised scalar intensity on the same paths
    mueller: bool  # the polarised state is a full Mueller matrix (every input state), not a Stokes vector
    lower_sensor: bool  # record the lower (transmission) sensor image
    random_azimuth: bool  # rotate each photon by a random azimuth (isotropic scenes only)
    inter_layer: bool  # more than one interface: transport between the layers
    skipped: list = field(default_factory=list)  # :class:`Skip` entries
    simulated: list = field(default_factory=list)  # one sentence per simulated effect
    #: the decision when an approximate skip was considered: the deciding model
    #: (``decided_by``), the ``bound`` it rests on, the fast model's and the brute-force pilot's
    #: records (see :func:`simcore.pilot.apply_pilot`); None when no tolerance was given
    pilot: dict | None = None

    @property
    def pol_columns(self) -> int:
        return 0 if not self.polarised else (4 if self.mueller else 1)

    def to_dict(self):
        d = asdict(self)
        d["pol_columns"] = self.pol_columns
        return d

    def describe(self) -> str:
        lines = ["simulates:"] + [f"  - {s}" for s in self.simulated]
        lines.append("skips:" if self.skipped else "skips: nothing")
        for s in self.skipped:
            kind = "exact" if s.exact else f"approximate, error bound {s.error_bound:.3g}"
            lines.append(f"  - {s.effect}: {s.reason} ({kind})")
        return "\n".join(lines)


def make_plan(scene: Scene, polarisation: str | None = None, mueller: bool = False, lower_sensor: bool | None = None) -> Plan:
    """Derive the plan from the scene and the requested outputs (before any pilot run)."""
    mode = polarisation or scene.polarisation
    lower = scene.sensor.lower if lower_sensor is None else lower_sensor
    wl = tuple(scene.wavelengths_nm)
    dispersive = [l.material.describe() for l in scene.layers if l.material.dispersive]
    plan = Plan(
        wavelengths_nm=wl,
        traced_channels=len(wl) if dispersive else 1,
        polarised=mode in ("polarised", "both"),
        nonpol=mode in ("unpolarised", "both"),
        mueller=bool(mueller) and mode in ("polarised", "both"),
        lower_sensor=bool(lower) and scene.transmissive_bottom,
        random_azimuth=scene.isotropic,
        inter_layer=len(scene.layers) > 1,
    )
    sim, skip = plan.simulated, plan.skipped
    sim.append(f"{len(scene.layers)} interface(s): " + "; ".join(l.describe() for l in scene.layers))
    if dispersive:
        sim.append(f"{len(wl)} wavelength channels on shared paths (dispersive: {', '.join(dispersive)}; no dispersive refraction)")
    elif len(wl) > 1:
        skip.append(Skip("spectral channels", f"no material depends on wavelength: 1 traced channel serves all {len(wl)} wavelengths"))
    if plan.polarised:
        sim.append("polarised transport: " + ("full Mueller matrices (every input state)" if plan.mueller else "Stokes vectors (unpolarised input)"))
        if not plan.mueller:
            skip.append(Skip("Mueller accumulation", "only unpolarised input is asked for (use --mueller for the Mueller-matrix BRDF)"))
    else:
        skip.append(Skip("polarised transport", "only non-polarised results are asked for"))
    if plan.nonpol:
        sim.append("non-polarised scalar intensity on the same paths (paired estimator)" if plan.polarised else "non-polarised scalar intensity")
    else:
        skip.append(Skip("non-polarised intensity", "only polarised results are asked for"))
    if plan.lower_sensor:
        sim.append("lower hemisphere sensor image")
    else:
        why = "the bottom layer is opaque" if not scene.transmissive_bottom else "not asked for (transmitted energy is still counted)"
        skip.append(Skip("lower sensor image", why))
    if not plan.inter_layer:
        skip.append(Skip("inter-layer transport", "single interface: one mesh, no media between interfaces"))
    if plan.random_azimuth:
        sim.append("random azimuth per photon (isotropic surfaces)")
    else:
        sim.append("fixed azimuth (anisotropic roughness)")
    return plan
