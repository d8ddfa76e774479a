"""Does ignoring polarisation change what a renderer shows? (writes a figure and a table; not a test)

    python studies/pbrdf_render.py [--photons 500000] [--spp 64] [--size 160]
        [--png reports/pbrdf_render.png] [--md reports/pbrdf_render.md]

For two of the campaign's layered materials (sim01: dielectric 1.5 over 2.4; sim07: dielectric
1.5 over gold; both alpha = 0.1) one ``simcore pbrdf`` run writes two tables from the same photon
paths: the polarised simulation's and the non-polarised one's (``--nonpol-out``, a depolariser:
polarisation ignored in the simulation).  A sphere of each table is rendered with Mitsuba 3's
``stokes`` integrator (``scalar_spectral_polarized``, direct light only: an unpolarised
directional light and a constant environment, camera and sampler seed shared, so both
renders of a material use the same paths) and the figure shows S0 of both, their relative
difference (pol - nonpol) / nonpol and the degree of linear polarisation of the polarised render.
``--md`` heads the table with the commit, the command and the times.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "studies"))
from record import command_line, git_commit  # noqa: E402  (studies/record.py)
MATERIALS = ("sim01", "sim07")
ENV_RADIANCE = 0.3
FOV_DEG, CAMERA_Z = 28.0, 5.0


def sphere_mask(size):
    """Pixels whose camera ray meets the unit sphere (the perspective camera of :func:`render`)."""
    half = np.tan(np.radians(FOV_DEG / 2))
    c = (np.arange(size) + 0.5 - size / 2) / (size / 2) * half
    x, y = np.meshgrid(c, c)
    # distance of the ray (0, 0, z) + t (x, y, -1) from the origin
    dist = CAMERA_Z * np.hypot(x, y) / np.sqrt(1 + x * x + y * y)
    return dist < 1.0


def render(mi, table, size, spp):
    scene = mi.load_dict({
        "type": "scene",
        "integrator": {"type": "stokes", "integrator": {"type": "direct"}},
        "sensor": {"type": "perspective", "fov": FOV_DEG,
                   "to_world": mi.ScalarTransform4f().look_at(origin=[0, 0, CAMERA_Z], target=[0, 0, 0], up=[0, 1, 0]),
                   "film": {"type": "hdrfilm", "width": size, "height": size, "pixel_format": "rgb"},
                   "sampler": {"type": "independent", "sample_count": spp, "seed": 7}},
        "sphere": {"type": "sphere", "bsdf": {"type": "measured_polarized", "filename": str(table), "alpha_sample": 0.1}},
        "light": {"type": "directional", "direction": [-1.0, -0.4, -0.6], "irradiance": 4.0},
        "env": {"type": "constant", "radiance": ENV_RADIANCE},
    })
    t0 = time.perf_counter()
    mi.render(scene)
    seconds = time.perf_counter() - t0
    channels = dict(scene.sensors()[0].film().bitmap().split())
    stokes = np.stack([np.array(channels[f"S{i}"]).mean(axis=-1) for i in range(4)])  # mean of R, G, B
    return stokes, seconds


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--photons", type=int, default=500000, help="photons per incidence angle of each table")
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--size", type=int, default=160)
    ap.add_argument("--png")
    ap.add_argument("--md")
    args = ap.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import mitsuba as mi

    from simcore.export.pbrdf_export import PbrdfOptions, export
    from simcore.io import save_figure, write_text
    from simcore.scene import load_scene

    mi.set_variant("scalar_spectral_polarized")
    rows, images = [], {}
    t_start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for name in MATERIALS:
            scene = load_scene(ROOT / "configs" / "scenes" / f"{name}.yaml")
            pol, nonpol = Path(tmp) / f"{name}.pbsdf", Path(tmp) / f"{name}_nonpol.pbsdf"
            rec = export(scene, pol, PbrdfOptions(photons=args.photons, workers=2), nonpol_out=nonpol)
            rec_np = json.loads((Path(tmp) / f"{name}_nonpol.json").read_text())
            s_pol, t_pol = render(mi, pol, args.size, args.spp)
            s_np, t_np = render(mi, nonpol, args.size, args.spp)
            lit = sphere_mask(args.size) & (s_np[0] > 0)
            rel = np.where(lit, (s_pol[0] - s_np[0]) / np.where(lit, s_np[0], 1.0), np.nan)
            dolp = np.where(lit, np.hypot(s_pol[1], s_pol[2]) / np.where(lit, s_pol[0], 1.0), np.nan)
            images[name] = (s_pol[0], s_np[0], rel, dolp)
            rows.append({"material": name, "layers": "; ".join(rec["layers"]), "table_s": rec["timing"]["total_s"],
                         "size_mb": rec["size_bytes"] / 1e6, "nonpol_size_mb": rec_np["size_bytes"] / 1e6,
                         "render_s": t_pol + t_np, "lit_pixels": int(lit.sum()),
                         "rel_diff_mean": float(np.nanmean(rel)), "rel_diff_abs_max": float(np.nanmax(np.abs(rel))),
                         "rel_diff_p95": float(np.nanpercentile(np.abs(rel), 95)),
                         "dolp_mean": float(np.nanmean(dolp)), "dolp_max": float(np.nanmax(dolp))})
    fig, axes = plt.subplots(len(MATERIALS), 4, figsize=(13, 3.3 * len(MATERIALS)), constrained_layout=True)
    for r, name in enumerate(MATERIALS):
        s0p, s0n, rel, dolp = images[name]
        vmax = np.percentile(s0p, 99.5)
        lim = np.nanpercentile(np.abs(rel), 99)
        for c, (img, title, kw) in enumerate((
                (s0p, "S0, polarised table", {"cmap": "gray", "vmin": 0, "vmax": vmax}),
                (s0n, "S0, non-polarised table", {"cmap": "gray", "vmin": 0, "vmax": vmax}),
                (rel, "(pol - nonpol) / nonpol", {"cmap": "RdBu_r", "vmin": -lim, "vmax": lim}),
                (dolp, "DoLP (polarised)", {"cmap": "magma", "vmin": 0, "vmax": np.nanmax(dolp)}))):
            im = axes[r, c].imshow(img, **kw)
            axes[r, c].set_title(f"{name}: {title}", fontsize=9)
            axes[r, c].axis("off")
            fig.colorbar(im, ax=axes[r, c], shrink=0.8)
    if args.png:
        save_figure(fig, args.png, dpi=110)
    lines = ["| material | layers | table time (s) | table size (MB, pol / nonpol) | render time (s, both) | sphere pixels | "
             "mean (pol − nonpol)/nonpol | 95th pct. abs | max abs | mean DoLP | max DoLP |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['material']} | {r['layers']} | {r['table_s']:.0f} | {r['size_mb']:.1f} / {r['nonpol_size_mb']:.1f} | "
                     f"{r['render_s']:.0f} | {r['lit_pixels']} | {r['rel_diff_mean']:+.2%} | {r['rel_diff_p95']:.2%} | "
                     f"{r['rel_diff_abs_max']:.2%} | {r['dolp_mean']:.3f} | {r['dolp_max']:.3f} |")
    text = "\n".join(lines) + "\n"
    print(text)
    if args.md:
        command = command_line([sys.argv[0], *(argv or sys.argv[1:])])
        head = (f"# Polarised and non-polarised tables of the same material, rendered\n\n"
                f"Written by `{command}` on commit {git_commit(__file__)}: {time.perf_counter() - t_start:.0f} s wall. "
                f"Tables: `simcore pbrdf` (10 incidence angles, grid 61x46x90, {args.photons} photons per angle, the "
                f"scene files' own meshes and 256-pixel sensor), the non-polarised one from the same photon paths "
                f"(`--nonpol-out`). Renders: Mitsuba 3 `stokes` over `direct`, {args.size}² pixels, {args.spp} spp, "
                f"the same sampler seed for both tables, a directional light (irradiance 4) and a constant environment "
                f"(radiance {ENV_RADIANCE}); statistics over the sphere's pixels; "
                f"S0 and DoLP as the mean over the film's R, G, B. Figure: `reports/pbrdf_render.png`.\n\n")
        write_text(args.md, head + text)


if __name__ == "__main__":
    main()
