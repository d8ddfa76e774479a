"""Hemisphere maps of one SCATMECH-comparison case (paper Fig. 4 layout, plus all orders).

Rows: (a) simulator, single-scattering channel; (b) simulator, all orders; (c) SCATMECH
(Shadowed_Facet_BRDF_Model, Smith shadowing); (d) (a) - (c); (e) (b) - (c).  Columns: s0..s3 for
unpolarised input, BRDF per steradian, SCATMECH's xyxy frame, on the sensor grid (top-down view of
the exit hemisphere, x = sin t cos p to the right, specular direction at +x).  Rows (a)-(c) of a
column share one colour scale, rows (d)-(e) another; the black contour is the lobe of the metrics
(SCATMECH m00 = 5 % of its maximum).
"""

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import wfcommon  # noqa: E402

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from simcore.sensor import pixel_directions  # noqa: E402


def robust_max(arrays, q=99.5):
    vals = np.concatenate([np.abs(a[np.isfinite(a)]).ravel() for a in arrays])
    top = float(np.percentile(vals, q)) if vals.size else 1.0
    return top if top > 0 else 1.0


def make_figure(images: dict, result: dict, out_path):
    single, allo, ref = images["full_single"], images["full_all"], images["full_scatmech"]
    r = single.shape[0]
    _, _, inside, _ = pixel_directions(r)
    blank = lambda a: np.where(inside, a, np.nan)  # noqa: E731
    rows = [("(a) simulator, single scattering", single), ("(b) simulator, all orders", allo),
            ("(c) SCATMECH", ref), ("(d) (a) - (c)", single - ref), ("(e) (b) - (c)", allo - ref)]
    fig, axes = plt.subplots(5, 4, figsize=(13, 15.5), constrained_layout=True)
    frac = result["grid"]["lobe_fraction"]
    for c in range(4):
        top = robust_max([rows[i][1][..., c] for i in range(3)], 100.0 if c == 0 else 99.5)
        dtop = robust_max([rows[i][1][..., c] for i in (3, 4)])
        for i, (label, img) in enumerate(rows):
            ax = axes[i, c]
            data = blank(img[..., c])
            if i < 3:
                cmap, vmin, vmax = ("inferno", 0.0, top) if c == 0 else ("RdBu_r", -top, top)
            else:
                cmap, vmin, vmax = "RdBu_r", -dtop, dtop
            im = ax.imshow(data, extent=(-1, 1, -1, 1), origin="upper", cmap=cmap, vmin=vmin, vmax=vmax)
            ax.contour(np.linspace(-1, 1, r), np.linspace(1, -1, r), blank(ref[..., 0]),
                       levels=[frac * np.nanmax(ref[..., 0])], colors="k", linewidths=0.6)
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_title(f"{label}\ns{c}", fontsize=9)
            fig.colorbar(im, ax=ax, shrink=0.85, label="sr$^{-1}$")
    case = result["case"]
    m = result["single_vs_scatmech"]
    s3 = result["s3"]
    fig.suptitle(
        f"{case['name']}: {case['material']} n = {case['n']:.4g} + {case['k']:.4g}i, {case['wavelength_nm']:g} nm, "
        f"alpha = {case['alpha']:g}, theta_i = {case['theta_deg']:g} deg, unpolarised input\n"
        f"single vs SCATMECH over the lobe: rel. L2(s0) = {m['rel_l2_s0']['value']:.3f} +- {m['rel_l2_s0']['se']:.3f}, "
        f"RMS s1/s0 = {m['rms_s1']['value']:.4f}, RMS s2/s0 = {m['rms_s2']['value']:.4f}, "
        f"RMS DOLP = {m['rms_dolp']['value']:.4f};  all orders: odd part of s3/s0 = "
        f"{s3['all']['odd_s3_over_s0']:.2e} +- {s3['all']['odd_s3_over_s0_se']:.1e}",
        fontsize=10)
    wfcommon.save_figure(fig, out_path, dpi=110)


if "snakemake" in globals():
    sm = snakemake  # noqa: F821
    with open(sm.log[0], "w") as log:
        result = json.loads(Path(sm.input.json).read_text())
        with np.load(sm.input.images) as z:
            images = {k: z[k] for k in z.files}
        make_figure(images, result, sm.output[0])
        print(f"wrote {sm.output[0]}", file=log)
