"""The decision map (rule decision_map): max ADM over the headline lobe by the fast model, as
heatmaps over (top-layer alpha, bottom-layer alpha), one panel per stack and incidence angle,
with the contours of the decision levels, undecided cells crossed, and the paper's scenes of
each stack marked (filled where the campaign runs that scene at the panel's angle)."""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.colors import LogNorm  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
import wfcommon  # noqa: E402

sm = snakemake  # noqa: F821  (injected by Snakemake)
cfg = sm.params.settings
alphas = np.asarray(cfg["alphas"], float)
levels = sorted(float(v) for v in cfg["levels"])
slices = [wfcommon.read_json(p) for p in sm.input.slices]
stacks = list(cfg["stacks"])
thetas = sorted({s["theta_deg"] for s in slices})
FLOOR = 1e-4


def without_roughness(layer: dict) -> dict:
    return {k: v for k, v in layer.items() if k != "roughness"}


# the paper's scenes of each stack: same materials, top first
marks = {stack: [] for stack in stacks}
for path in sm.input.scenes:
    raw = wfcommon.read_scene_yaml(path)
    for stack, layers in cfg["stacks"].items():
        if [without_roughness(l) for l in raw["layers"]] == [without_roughness(l) for l in layers]:
            angles = [float(t) for t in sm.params.campaign.get(raw["name"], [])]
            marks[stack].append((raw["name"], raw["layers"][0]["roughness"], raw["layers"][1]["roughness"], angles))

rows = []
for s in slices:
    for c in s["cells"]:
        rows.append({"stack": s["stack"], "theta_deg": s["theta_deg"], **c})
df = pd.DataFrame(rows)


def side(r):
    if not r["decided"]:
        return "undecided (" + ", ".join(f"{100 * v:g}%" for v in levels if r["low"] <= v <= r["high"]) + " inside)"
    under = [v for v in levels if r["low"] > v]
    over = [v for v in levels if r["high"] < v]
    if not under:
        return f"< {100 * over[0]:g}% (skip polarisation at {100 * over[0]:g}%)"
    if not over:
        return f"> {100 * under[-1]:g}% (keep)"
    return f"{100 * under[-1]:g}%-{100 * over[0]:g}%"


df["decision"] = df.apply(side, axis=1)
df.to_csv(sm.output.csv, index=False)

ncols = min(len(thetas), 6)
nrows_per = int(np.ceil(len(thetas) / ncols))
fig, axes = plt.subplots(nrows_per * len(stacks), ncols, figsize=(2.7 * ncols + 1.2, 2.6 * nrows_per * len(stacks) + 0.6),
                         squeeze=False, sharex=True, sharey=True)
norm = LogNorm(vmin=FLOOR, vmax=1.0)
edges = np.concatenate([[alphas[0] - (alphas[1] - alphas[0]) / 2], (alphas[1:] + alphas[:-1]) / 2,
                        [alphas[-1] + (alphas[-1] - alphas[-2]) / 2]])
edges[0] = max(edges[0], 0.0)  # no negative roughness on the axes
mesh = None
for si, stack in enumerate(stacks):
    for ti, theta in enumerate(thetas):
        ax = axes[si * nrows_per + ti // ncols, ti % ncols]
        d = df[(df["stack"] == stack) & (df["theta_deg"] == theta)]
        grid = np.full((len(alphas), len(alphas)), np.nan)  # [bottom, top]
        open_cells = []
        for _, r in d.iterrows():
            i, j = int(np.searchsorted(alphas, r["alpha_top"])), int(np.searchsorted(alphas, r["alpha_bottom"]))
            grid[j, i] = max(r["value"], FLOOR) if np.isfinite(r["value"]) else np.nan
            if not r["decided"]:
                open_cells.append((r["alpha_top"], r["alpha_bottom"]))
        mesh = ax.pcolormesh(edges, edges, grid, norm=norm, cmap="viridis", shading="flat")
        if np.isfinite(grid).sum() >= 4 and len(alphas) >= 2:
            cs = ax.contour(alphas, alphas, np.log10(np.where(np.isfinite(grid), grid, FLOOR)),
                            levels=np.log10(levels), colors=["white", "red"][: len(levels)] + ["orange"] * (len(levels) - 2),
                            linewidths=1.2)
            ax.clabel(cs, fmt={np.log10(v): f"{100 * v:g}%" for v in levels}, fontsize=6)
        if open_cells:
            ax.plot(*zip(*open_cells), "x", color="k", ms=4, mew=0.8)
        for name, a_top, a_bottom, angles in marks[stack]:
            here = any(abs(a - theta) < 1e-9 for a in angles)
            ax.plot(a_top, a_bottom, "o", ms=6, mfc="magenta" if here else "none", mec="magenta", mew=1.0)
            ax.annotate(name.replace("sim", ""), (a_top, a_bottom), fontsize=6, color="magenta",
                        xytext=(3, 3), textcoords="offset points")
        ax.set_title(f"{stack}, θ = {theta:g}°", fontsize=8)
        if ti % ncols == 0:
            ax.set_ylabel("bottom-layer α")
        ax.set_xlabel("top-layer α")
for k in range(len(thetas), nrows_per * ncols):
    for si in range(len(stacks)):
        axes[si * nrows_per + k // ncols, k % ncols].set_visible(False)
fig.colorbar(mesh, ax=axes, shrink=0.8, label="max ADM over the lobe (fast model)")
fig.suptitle("Where ignoring polarisation is safe: max ADM below a contour\n"
             "x: undecided at the photon cap; o: the paper's scenes, filled at their campaign angle", fontsize=8)
wfcommon.save_figure(fig, sm.output.figure)

cost = df.groupby(["stack", "theta_deg"]).agg(cells=("value", "size"), decided=("decided", "sum"),
                                              photons=("photons", "sum"), cpu_s=("cpu_s", "sum"),
                                              wall_s=("wall_s", "sum")).reset_index()
counts = df.groupby(["stack", "decision"]).size().rename("cells").reset_index()
text = (f"Decision map: {len(df)} cells, {int(df['decided'].sum())} decided, fast-model CPU {df['cpu_s'].sum():.0f} s "
        f"(slices' wall time {sum(s['wall_s'] for s in slices):.0f} s)\n\n"
        + counts.to_markdown(index=False) + "\n\n" + cost.to_markdown(index=False, floatfmt=".4g") + "\n")
wfcommon.write_text_atomic(sm.output.md, text)
