"""A virtual ellipsometer (paper §4.4, Figs. 7-9).

The instrument the paper measured with (Accurion Nanofilm EP3, 670 nm) has a polariser and a
compensator on the source arm, so it can send any polarisation state, and a rotating analyser
(no compensator) in front of the camera on the detector arm, so it measures only the linear part
of the reflected Stokes vector.  Both arms move in the plane of incidence.  For each pair of arm
angles the paper sent the six canonical states and read the analyser at 0, 45, 90 and 135 deg.

Frames
    The ellipsometer frame (psps of the plane of incidence, ``s = +y``; signed exit angles;
    polariser and analyser angles from ``s`` towards ``p``) and the simulator's sensor frames
    are defined in docs/conventions.md, sections 5 and 6.  The simulator's Mueller columns
    (incident xyxy, ``e_x = -y``) are already psps columns up to a sign no Stokes vector sees.
    Its rows refer to each photon's exit xyxy frame; :func:`bin_photons` rotates every photon
    into ``e = normalise(s - (s . w) w)`` (the detector's fixed s axis projected on the plane
    normal to the photon's own direction ``w``), and :func:`mueller_from_sensor` does the same
    per sensor pixel.
Input states (:data:`INPUT_STATES`, Stokes vectors in the incident psps frame)
    linear 0, 45, 90, 135 deg: ``(1, cos 2chi, sin 2chi, 0)``; ``lcp = (1, 0, 0, +1)`` and
    ``rcp = (1, 0, 0, -1)``, named as SCATMECH names them (the sign of ``s3``:
    docs/conventions.md, section 3).  Behind a polariser at 45 deg, a quarter-wave plate with
    its fast axis along ``s`` makes ``lcp``.
Analyser
    ``I(psi) = 1/2 (S0 + S1 cos 2psi + S2 sin 2psi)`` in the exit frame; from the four readings
    ``S0 = (I0 + I45 + I90 + I135)/2`` (least squares; = I0 + I90 = I45 + I135 for an ideal
    instrument), ``S1 = I0 - I90``, ``S2 = I45 - I135``.  ``S3`` is not measurable.
    ``AOP = 1/2 atan2(S2, S1)`` in degrees, in (-90, 90]; the paper prints
    ``180 atan(|S2/S1|)/(2 pi)``, folded into [0, 45] (:func:`aop_paper_deg`).
    ``DOLP = sqrt(S1^2 + S2^2)/S0``.
Detector
    A cone of half-angle ``acceptance`` (the instrument's acceptance; several may be evaluated
    on one run) around each exit direction.  It records the flux per unit incident flux,
    ``sum of photon weights / N_hit`` (a 4x4 Mueller matrix: the Mueller BRDF integrated over
    the cone, weighted by cos t_o), and ``brdf = flux / (pi sin^2(acceptance) cos t_o)``, the
    cone's mean Mueller BRDF (the cone's projected solid angle is exactly ``pi sin^2 a cos t_o``).

One simulation serves all inputs: a Mueller run carries the response to all four basis inputs
at once (paths are sampled independently of the polarisation state), and the response to input
``S_in`` is ``M S_in``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..frames import xy_axis
from ..optics.mueller import frame_rotation, rotate_stokes
from ..sensor import pixel_directions

ANALYSER_DEG = (0.0, 45.0, 90.0, 135.0)

#: The six canonical inputs (paper §4.4), Stokes vectors in the incident beam's psps frame.
INPUT_STATES = {
    "lin0": np.array([1.0, 1.0, 0.0, 0.0]),
    "lin45": np.array([1.0, 0.0, 1.0, 0.0]),
    "lin90": np.array([1.0, -1.0, 0.0, 0.0]),
    "lin135": np.array([1.0, 0.0, -1.0, 0.0]),
    "lcp": np.array([1.0, 0.0, 0.0, 1.0]),
    "rcp": np.array([1.0, 0.0, 0.0, -1.0]),
}
INPUT_LABELS = {
    "lin0": "linear 0° (s)",
    "lin45": "linear 45°",
    "lin90": "linear 90° (p)",
    "lin135": "linear 135°",
    "lcp": "left circular (s3 = +1)",
    "rcp": "right circular (s3 = −1)",
}
#: AOP of each input (degrees), the natural centre of its AOP branch in plots; None: circular.
INPUT_AOP_DEG = {"lin0": 0.0, "lin45": 45.0, "lin90": 90.0, "lin135": -45.0, "lcp": None, "rcp": None}

S_AXIS = np.array([0.0, 1.0, 0.0])


# ------------------------------------------------------------------ analyser and Stokes algebra
def analyser_row(psi_deg) -> np.ndarray:
    """Row vectors ``1/2 (1, cos 2psi, sin 2psi, 0)``: ``I = row . S``; shape ``(..., 4)``."""
    p = np.radians(np.asarray(psi_deg, float))
    return 0.5 * np.stack([np.ones_like(p), np.cos(2 * p), np.sin(2 * p), np.zeros_like(p)], axis=-1)


def analyser_readings(stokes, angles_deg=ANALYSER_DEG) -> np.ndarray:
    """Ideal analyser intensities ``(..., n_angles)`` for Stokes vectors ``(..., 4)``."""
    return np.asarray(stokes, float) @ analyser_row(angles_deg).T


def stokes_from_readings(readings, angles_deg=ANALYSER_DEG) -> np.ndarray:
    """Least-squares ``(S0, S1, S2)`` from analyser readings ``(..., n_angles)``.

    For the canonical angles this is ``S0 = (I0+I45+I90+I135)/2, S1 = I0-I90, S2 = I45-I135``.
    """
    a = analyser_row(angles_deg)[:, :3]  # (n, 3)
    pinv = np.linalg.pinv(a)  # (3, n)
    return np.asarray(readings, float) @ pinv.T


def aop_deg(s1, s2):
    """Angle of polarisation ``1/2 atan2(S2, S1)`` in degrees, (-90, 90]."""
    a = 0.5 * np.degrees(np.arctan2(np.asarray(s2, float), np.asarray(s1, float)))
    return np.where(a <= -90.0, a + 180.0, a)


def aop_paper_deg(s1, s2):
    """The paper's printed AOP ``180 atan(|S2/S1|)/(2 pi)`` in [0, 45] degrees."""
    s1, s2 = np.asarray(s1, float), np.asarray(s2, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return 180.0 * np.arctan(np.abs(s2 / s1)) / (2.0 * np.pi)


def dolp(s0, s1, s2):
    """Degree of linear polarisation ``sqrt(S1^2 + S2^2)/S0``."""
    s0 = np.asarray(s0, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.hypot(s1, s2) / s0


def aop_branch(aop, centre):
    """AOP values moved by multiples of 180 deg into ``[centre - 90, centre + 90)`` (for plots)."""
    return (np.asarray(aop, float) - centre + 90.0) % 180.0 - 90.0 + centre


def aop_difference(a, b):
    """``a - b`` for angles of polarisation (period 180 deg), in [-90, 90)."""
    return (np.asarray(a, float) - np.asarray(b, float) + 90.0) % 180.0 - 90.0


# ------------------------------------------------------------------ the instrument
@dataclass(frozen=True)
class Instrument:
    """Arm angles, acceptance cones and wavelength of one ellipsometer configuration."""

    theta_deg: float
    exit_deg: tuple  # signed exit angles in the plane of incidence (> 0: specular side)
    acceptance_deg: tuple = (2.5,)  # detector acceptance half-angles evaluated on one run
    wavelength_nm: float = 670.0
    inputs: tuple = tuple(INPUT_STATES)
    analyser_deg: tuple = ANALYSER_DEG

    def __post_init__(self):
        object.__setattr__(self, "exit_deg", tuple(float(e) for e in np.atleast_1d(self.exit_deg)))
        object.__setattr__(self, "acceptance_deg", tuple(float(a) for a in np.atleast_1d(self.acceptance_deg)))
        if not 0.0 <= self.theta_deg < 90.0:
            raise ValueError(f"ellipsometer.theta_deg: {self.theta_deg!r} (allowed: [0, 90))")
        for a in self.acceptance_deg:
            if not 0.0 < a <= 30.0:
                raise ValueError(f"ellipsometer.acceptance_deg: {a!r} (allowed: (0, 30])")
        amax = max(self.acceptance_deg)
        for e in self.exit_deg:
            if not abs(e) + amax < 90.0:
                raise ValueError(f"ellipsometer.exit_deg: {e!r}: the cone must stay above the horizon (|exit| + acceptance < 90)")
        unknown = [i for i in self.inputs if i not in INPUT_STATES]
        if unknown:
            raise ValueError(f"ellipsometer.inputs: {unknown[0]!r} (allowed: {', '.join(INPUT_STATES)})")

    @classmethod
    def around_specular(cls, theta_deg, half_range_deg=20.0, step_deg=2.0, acceptance_deg=(2.5,), max_exit_deg=85.0, **kw):
        """Exit angles ``theta_in + k step`` within ``+-half_range`` of the specular direction."""
        n = int(round(half_range_deg / step_deg))
        amax = max(np.atleast_1d(acceptance_deg))
        ex = [theta_deg + k * step_deg for k in range(-n, n + 1)]
        ex = [e for e in ex if abs(e) <= min(max_exit_deg, 89.0 - amax)]
        return cls(theta_deg=float(theta_deg), exit_deg=tuple(ex), acceptance_deg=tuple(np.atleast_1d(acceptance_deg)), **kw)

    def directions(self) -> np.ndarray:
        """Unit exit directions ``(n_det, 3)``: ``(sin t, 0, cos t)`` for signed ``t``."""
        t = np.radians(np.array(self.exit_deg))
        return np.stack([np.sin(t), np.zeros_like(t), np.cos(t)], axis=-1)

    def projected_solid_angle(self) -> np.ndarray:
        """``pi sin^2(a) cos t_o`` per (acceptance, detector): ``(n_acc, n_det)``."""
        a = np.radians(np.array(self.acceptance_deg))[:, None]
        return np.pi * np.sin(a) ** 2 * np.cos(np.radians(np.array(self.exit_deg)))[None, :]

    def input_matrix(self) -> np.ndarray:
        """Input Stokes vectors as columns ``(4, n_inputs)``."""
        return np.stack([INPUT_STATES[i] for i in self.inputs], axis=1)

    def to_dict(self) -> dict:
        return {"theta_deg": self.theta_deg, "exit_deg": list(self.exit_deg), "acceptance_deg": list(self.acceptance_deg),
                "wavelength_nm": self.wavelength_nm, "inputs": list(self.inputs), "analyser_deg": list(self.analyser_deg),
                "frame": "psps in the plane of incidence: e_x = s = +y, e_y = p = k x s; angles from s towards p",
                "s3_convention": "SCATMECH: s3 > 0 (lcp) when the field turns from s to p"}


def detector_axis(w) -> np.ndarray:
    """The detector's ``s`` axis (+y) projected on the plane normal to each direction ``w``."""
    w = np.asarray(w, float)
    e = S_AXIS - (w @ S_AXIS)[..., None] * w
    return e / np.linalg.norm(e, axis=-1, keepdims=True)


def bin_photons(instrument: Instrument, w, ex, pol, order=None):
    """Sum exit photons into the instrument's detector cones, in the ellipsometer frame.

    ``w``: (n, 3) exit directions (canonical azimuth), ``ex``: (n, 3) the axes their states refer
    to, ``pol``: (n, K, 4, m) polarised weights (m = 4: Mueller rows x input columns),
    ``order``: (n,) 0 = single, 1 = multiple scattering.  Returns ``(sums, counts)`` with
    ``sums`` (n_acc, n_det, 2, K, 4, m) and ``counts`` (n_acc, n_det, 2) photons per cone.
    """
    w = np.asarray(w, float)
    n_acc, n_det = len(instrument.acceptance_deg), len(instrument.exit_deg)
    k, m = pol.shape[1], pol.shape[3]
    sums = np.zeros((n_acc, n_det, 2, k, 4, m))
    counts = np.zeros((n_acc, n_det, 2))
    order = np.zeros(len(w), np.int64) if order is None else np.asarray(order, np.int64)
    cos_acc = np.cos(np.radians(np.array(instrument.acceptance_deg)))
    near = np.abs(w[:, 1]) <= math.sin(math.radians(max(instrument.acceptance_deg))) + 1e-12
    if not near.any():
        return sums, counts
    idx = np.nonzero(near)[0]
    w, ex, pol, order = w[idx], np.asarray(ex, float)[idx], pol[idx], order[idx]
    e_det = detector_axis(w)
    c2, s2 = frame_rotation(ex, e_det, w)
    pol = rotate_stokes(pol, c2[:, None], s2[:, None])
    cosb = w @ instrument.directions().T  # (n, n_det)
    for j in range(n_det):
        for a in range(n_acc):
            sel = cosb[:, j] >= cos_acc[a]
            if not sel.any():
                continue
            for o in (0, 1):
                so = sel & (order == o)
                if so.any():
                    sums[a, j, o] += pol[so].sum(axis=0)
                    counts[a, j, o] += int(so.sum())
    return sums, counts


def mueller_from_sensor(mueller_images, instrument: Instrument) -> np.ndarray:
    """Detector fluxes from sensor images: ``(n_acc, n_det, K, 4, 4)``.

    ``mueller_images``: ``(R, R, K, 4, 4)`` Mueller BRDF per steradian in the xyxy frame (a
    ``simcore run --mueller`` sensor, e.g. :func:`simcore.sensor.mueller_from_channels`).  Pixels
    whose centre direction lies in a cone contribute ``f * (2/R)^2`` (their projected solid angle),
    rotated from xyxy to the ellipsometer frame.  Coarser than :func:`bin_photons` (the cone edge
    is resolved only to a pixel): use a sensor of >= 512 pixels for acceptances of a few degrees.
    """
    img = np.asarray(mueller_images, float)
    r = img.shape[0]
    x, y, inside, cos_t = pixel_directions(r)
    w = np.stack([x, y, cos_t], axis=-1)
    cos_acc = np.cos(np.radians(np.array(instrument.acceptance_deg)))
    dirs = instrument.directions()
    out = np.zeros((len(cos_acc), len(dirs)) + img.shape[2:])
    area = (2.0 / r) ** 2
    for j, c in enumerate(dirs):
        cosb = np.where(inside, w @ c, -2.0)
        for a, ca in enumerate(cos_acc):
            sel = cosb >= ca
            if not sel.any():
                continue
            ws = w[sel]
            c2, s2 = frame_rotation(xy_axis(ws), detector_axis(ws), ws)
            rows = rotate_stokes(img[sel], c2[:, None], s2[:, None])
            out[a, j] = rows.sum(axis=0) * area
    return out


# ------------------------------------------------------------------ measurements
@dataclass
class Measurement:
    """Detector sums of one Mueller run, plus the batch sums that give standard errors.

    ``flux``: (n_acc, n_det, 2 orders, K, 4, 4) per unit incident flux (sum / N_hit);
    ``batch_flux``: (B, ...) the same for B independent batches (their mean is ``flux`` when the
    batches are equal in size); ``counts``: photons per cone and order.
    """

    instrument: Instrument
    flux: np.ndarray
    counts: np.ndarray
    n_hit: int
    batch_flux: np.ndarray | None = None
    info: dict = field(default_factory=dict)

    def mueller(self, acc: int = 0, order: str = "all", k: int = 0, flux=None) -> np.ndarray:
        """Detector Mueller matrices ``(n_det, 4, 4)`` (flux per unit incident flux)."""
        f = self.flux if flux is None else flux
        f = f[acc, :, :, k]
        return {"all": f.sum(axis=1), "single": f[:, 0], "multi": f[:, 1]}[order]

    def brdf(self, acc: int = 0, order: str = "all", k: int = 0) -> np.ndarray:
        return self.mueller(acc, order, k) / self.instrument.projected_solid_angle()[acc][:, None, None]

    def output_stokes(self, acc=0, order="all", k=0, flux=None) -> np.ndarray:
        """Exit Stokes vectors per detector and input: ``(n_det, n_inputs, 4)``."""
        return np.einsum("drc,ci->dir", self.mueller(acc, order, k, flux), self.instrument.input_matrix())

    def readings(self, acc=0, order="all", k=0, flux=None) -> np.ndarray:
        """Analyser intensities ``(n_det, n_inputs, n_analyser)``."""
        return analyser_readings(self.output_stokes(acc, order, k, flux), self.instrument.analyser_deg)

    def quantities(self, acc=0, order="all", k=0, flux=None) -> dict:
        """AOP/DOLP etc. reconstructed from the analyser readings, each ``(n_det, n_inputs)``."""
        rd = self.readings(acc, order, k, flux)
        s = stokes_from_readings(rd, self.instrument.analyser_deg)
        return {"readings": rd, "s0": s[..., 0], "s1": s[..., 1], "s2": s[..., 2],
                "aop_deg": aop_deg(s[..., 1], s[..., 2]), "aop_paper_deg": aop_paper_deg(s[..., 1], s[..., 2]),
                "dolp": dolp(s[..., 0], s[..., 1], s[..., 2])}

    def standard_errors(self, acc=0, order="all", k=0) -> dict:
        """Standard errors of AOP (deg), DOLP and S0 from the scatter of the batches (jackknife)."""
        if self.batch_flux is None or len(self.batch_flux) < 2:
            return {}
        b = len(self.batch_flux)
        total = self.batch_flux.sum(axis=0)
        loo = [self.quantities(acc, order, k, flux=(total - self.batch_flux[i]) / (b - 1)) for i in range(b)]
        full = self.quantities(acc, order, k, flux=total / b)
        out = {}
        for key in ("aop_deg", "dolp", "s0"):
            vals = np.stack([q[key] for q in loo])
            if key == "aop_deg":
                dev = aop_difference(vals, full[key][None])
            else:
                dev = vals - vals.mean(axis=0)
            out[key] = np.sqrt((b - 1) / b * np.sum(dev ** 2, axis=0))
        return out

    def table(self, surface: str = ""):
        """Long table: one row per (acceptance, order, exit angle, input)."""
        import pandas as pd

        ins = self.instrument
        rows = []
        psa = ins.projected_solid_angle()
        for a, acc in enumerate(ins.acceptance_deg):
            for order in ("all", "single", "multi"):
                q = self.quantities(a, order)
                se = self.standard_errors(a, order)
                cnt = self.counts[a].sum(axis=1) if order == "all" else self.counts[a][:, 0 if order == "single" else 1]
                for j, ex in enumerate(ins.exit_deg):
                    for i, name in enumerate(ins.inputs):
                        rd = q["readings"][j, i]
                        row = {"surface": surface, "theta_in_deg": ins.theta_deg, "wavelength_nm": ins.wavelength_nm,
                               "acceptance_deg": acc, "order": order, "exit_deg": ex, "input": name,
                               "I0": rd[0], "I45": rd[1], "I90": rd[2], "I135": rd[3],
                               "s0": q["s0"][j, i], "s1": q["s1"][j, i], "s2": q["s2"][j, i],
                               "aop_deg": q["aop_deg"][j, i], "aop_paper_deg": q["aop_paper_deg"][j, i], "dolp": q["dolp"][j, i],
                               "brdf": q["s0"][j, i] / psa[a, j], "photons": int(cnt[j])}
                        for key in ("aop_deg", "dolp", "s0"):
                            row[f"{key}_se"] = se[key][j, i] if se else np.nan
                        rows.append(row)
        return pd.DataFrame(rows)


def measurement_from_sums(instrument, batch_sums, batch_counts, batch_hits, info=None) -> Measurement:
    """Combine per-batch detector sums ``(n_acc, n_det, 2, K, 4, 4)`` into a :class:`Measurement`."""
    sums = np.sum(batch_sums, axis=0)
    n_hit = int(np.sum(batch_hits))
    batch_flux = np.stack([s / max(h, 1) for s, h in zip(batch_sums, batch_hits)])
    return Measurement(instrument=instrument, flux=sums / max(n_hit, 1), counts=np.sum(batch_counts, axis=0),
                       n_hit=n_hit, batch_flux=batch_flux, info=dict(info or {}))


# ------------------------------------------------------------------ measured data (user supplied)
MEASURED_REQUIRED = ("theta_in_deg", "exit_deg", "input")


def read_measured_csv(path):
    """Read a measured-ellipsometer CSV (format: ``reference_data/ellipsometer_format.md``).

    Returns a DataFrame with ``surface, theta_in_deg, exit_deg, input, aop_deg, dolp`` (and
    ``aop_deg_se``, ``dolp_se`` when given), analyser angles converted to this module's frame.
    Raises ``ValueError`` naming the offending column or row.
    """
    import pandas as pd

    df = pd.read_csv(path, comment="#", skipinitialspace=True)
    df.columns = [c.strip() for c in df.columns]
    for col in MEASURED_REQUIRED:
        if col not in df.columns:
            raise ValueError(f"{path}: missing column {col!r} (required: {', '.join(MEASURED_REQUIRED)})")
    if "surface" not in df.columns:
        df["surface"] = ""
    df["surface"] = df["surface"].fillna("").astype(str)
    df["input"] = df["input"].astype(str).str.strip()
    bad = sorted(set(df["input"]) - set(INPUT_STATES))
    if bad:
        raise ValueError(f"{path}: input {bad[0]!r} is not one of {', '.join(INPUT_STATES)}")
    have_i = all(c in df.columns for c in ("I0", "I45", "I90", "I135"))
    have_q = all(c in df.columns for c in ("aop_deg", "dolp"))
    if not (have_i or have_q):
        raise ValueError(f"{path}: give analyser readings I0, I45, I90, I135 or aop_deg and dolp")
    origin = df["angle_origin"].astype(str).str.strip() if "angle_origin" in df.columns else pd.Series(["s"] * len(df))
    sense = df["angle_sense"].astype(str).str.strip() if "angle_sense" in df.columns else pd.Series(["toward_p"] * len(df))
    if not set(origin) <= {"s", "p"}:
        raise ValueError(f"{path}: angle_origin must be s or p")
    if not set(sense) <= {"toward_p", "away_from_p"}:
        raise ValueError(f"{path}: angle_sense must be toward_p or away_from_p")
    if have_i:
        rd = df[["I0", "I45", "I90", "I135"]].to_numpy(float)
        s = stokes_from_readings(rd)
        a_inst = aop_deg(s[:, 1], s[:, 2])
        d = dolp(s[:, 0], s[:, 1], s[:, 2])
        if have_q:  # readings win; keep given values only where readings are missing
            a_inst = np.where(np.isfinite(a_inst), a_inst, df["aop_deg"].to_numpy(float))
            d = np.where(np.isfinite(d), d, df["dolp"].to_numpy(float))
    else:
        a_inst = df["aop_deg"].to_numpy(float)
        d = df["dolp"].to_numpy(float)
    # instrument angles -> ours: psi_ours = sign * psi_inst + (90 if measured from p)
    sign = np.where(sense.to_numpy() == "away_from_p", -1.0, 1.0)
    shift = np.where(origin.to_numpy() == "p", 90.0, 0.0)
    out = pd.DataFrame({
        "surface": df["surface"].to_numpy(), "theta_in_deg": df["theta_in_deg"].to_numpy(float),
        "exit_deg": df["exit_deg"].to_numpy(float), "input": df["input"].to_numpy(),
        "aop_deg": aop_difference(sign * a_inst + shift, 0.0), "dolp": d,
    })
    for col in ("aop_deg_se", "dolp_se", "wavelength_nm"):
        if col in df.columns:
            out[col] = df[col].to_numpy(float)
    return out


def compare(sim, measured, acceptance_deg=None, order="all"):
    """Agreement of a simulated table (:meth:`Measurement.table`) with measured rows.

    The simulation is interpolated linearly in exit angle onto the measured exit angles inside
    its range (AOP on its continuous branch).  Returns ``(points, summary)`` DataFrames:
    per point the differences (AOP wrap-aware) and z-scores where uncertainties exist, and per
    (theta_in, input) the RMS differences, mean differences and point counts.
    """
    import pandas as pd

    sim = sim[sim["order"] == order]
    if acceptance_deg is not None:
        sim = sim[np.isclose(sim["acceptance_deg"], acceptance_deg)]
    rows = []
    for (theta, name), grp in measured.groupby(["theta_in_deg", "input"]):
        s = sim[np.isclose(sim["theta_in_deg"], theta) & (sim["input"] == name)].sort_values("exit_deg")
        if s.empty:
            continue
        for acc, sa in s.groupby("acceptance_deg"):
            x = sa["exit_deg"].to_numpy()
            centre = INPUT_AOP_DEG.get(name)
            aop_s = sa["aop_deg"].to_numpy()
            centre = np.degrees(0.5 * np.angle(np.sum(np.exp(2j * np.radians(aop_s))))) if centre is None else centre
            aop_s = aop_branch(aop_s, centre)
            for _, m in grp.iterrows():
                if not x.min() <= m["exit_deg"] <= x.max():
                    continue
                a_sim = np.interp(m["exit_deg"], x, aop_s)
                d_sim = np.interp(m["exit_deg"], x, sa["dolp"].to_numpy())
                a_se = np.interp(m["exit_deg"], x, sa["aop_deg_se"].to_numpy()) if "aop_deg_se" in sa else np.nan
                d_se = np.interp(m["exit_deg"], x, sa["dolp_se"].to_numpy()) if "dolp_se" in sa else np.nan
                da = float(aop_difference(a_sim, m["aop_deg"]))
                dd = float(d_sim - m["dolp"])
                ma_se = m.get("aop_deg_se", np.nan)
                md_se = m.get("dolp_se", np.nan)
                rows.append({"surface": m["surface"], "theta_in_deg": theta, "input": name, "acceptance_deg": acc,
                             "exit_deg": m["exit_deg"], "aop_sim": a_sim, "aop_meas": m["aop_deg"], "aop_diff": da,
                             "aop_paper_diff": float(np.degrees(np.arctan(np.abs(np.tan(np.radians(2 * a_sim))))) / 2
                                                     - np.degrees(np.arctan(np.abs(np.tan(np.radians(2 * m["aop_deg"]))))) / 2),
                             "dolp_sim": d_sim, "dolp_meas": m["dolp"], "dolp_diff": dd,
                             "aop_z": da / np.hypot(a_se, ma_se) if np.isfinite(ma_se) else np.nan,
                             "dolp_z": dd / np.hypot(d_se, md_se) if np.isfinite(md_se) else np.nan})
    points = pd.DataFrame(rows)
    if points.empty:
        return points, pd.DataFrame()
    summary = points.groupby(["theta_in_deg", "input", "acceptance_deg"]).agg(
        n=("exit_deg", "size"),
        aop_rms_deg=("aop_diff", lambda v: float(np.sqrt(np.mean(np.square(v))))),
        aop_mean_deg=("aop_diff", "mean"),
        aop_paper_rms_deg=("aop_paper_diff", lambda v: float(np.sqrt(np.mean(np.square(v))))),
        dolp_rms=("dolp_diff", lambda v: float(np.sqrt(np.mean(np.square(v))))),
        dolp_mean=("dolp_diff", "mean"),
        aop_chi2_per_point=("aop_z", lambda v: float(np.nanmean(np.square(v))) if np.isfinite(v).any() else np.nan),
        dolp_chi2_per_point=("dolp_z", lambda v: float(np.nanmean(np.square(v))) if np.isfinite(v).any() else np.nan),
    ).reset_index()
    return points, summary
