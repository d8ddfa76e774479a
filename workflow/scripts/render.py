"""Spectral -> sRGB renders of one simulation: polarised beside non-polarised per angle."""

import json

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from simcore.analysis.colour import cmf_source, render_pair  # noqa: E402
from simcore.analysis.difference import s0_stack  # noqa: E402
from simcore.sensor import read_exr  # noqa: E402

sm = snakemake  # noqa: F821  (injected by Snakemake)
with open(sm.log[0], "w") as log:
    thetas = sm.params.thetas
    fig, axes = plt.subplots(len(thetas), 2, figsize=(6.4, 3.2 * len(thetas)), squeeze=False)
    for i, (exr, summ, th) in enumerate(zip(sm.input.exrs, sm.input.summaries, thetas)):
        s = json.loads(open(summ).read())
        ch = read_exr(exr)
        wl = s["wavelengths_nm"]
        rgb_p, rgb_n, exposure = render_pair(s0_stack(ch, wl, "pol"), s0_stack(ch, wl, "nonpol"), wl,
                                             float(sm.params.exposure_percentile))
        for j, (img, name) in enumerate(((rgb_p, "polarising"), (rgb_n, "non-polarising"))):
            ax = axes[i, j]
            ax.imshow(img, extent=(-1, 1, -1, 1), origin="upper", interpolation="nearest")
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_title(f"theta={th}: {name}", fontsize=8)
        print(f"theta={th}: exposure {exposure:.4g}", file=log)
    fig.suptitle(f"{sm.wildcards.scene}: D65, CIE 1931 2 deg ({cmf_source()}); same exposure per row", fontsize=8)
    fig.tight_layout()
    fig.savefig(sm.output[0], dpi=110)
    plt.close(fig)
