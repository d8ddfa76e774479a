# The virtual ellipsometer (paper §4.3-4.4, Figs. 6-9):
#
#   snakemake --cores 2 ellipsometry                        # default preset (about 6 min on 2 cores)
#   snakemake --cores 2 ellipsometry --config preset=smoke  # plumbing check (about 1 min; not results)
#
# Surfaces: the procedural gold-coated P1200 sandpaper (configs/sandpaper/p1200.yaml,
# simcore/surfaces/sandpaper.py) and a Beckmann gold surface (configs/scenes/ellipsometry_gold_a0.3.yaml).
# Per surface and incidence angle (30, 45, 60 deg) ONE Mueller simulation (simcore/ellipsometry/runner.py)
# serves all six canonical inputs; exit photons are binned into detector cones in the plane of
# incidence around the specular direction (simcore/ellipsometry/instrument.py), the analyser is read
# at 0/45/90/135 deg, and AOP/DOLP are plotted like the paper's Figs. 7-9.  Outputs under
# {OUT}/ellipsometry/: <surface>/theta<t>/{measurement.npz, table.csv, summary.json},
# figure_<surface>_theta<t>.png, sandpaper_mesh.png (like Fig. 6(b)), overview.png,
# ellipsometry_note.md, agreement.csv.
#
# Measured data: none ships with the project.  A user's CSV (format:
# reference_data/ellipsometer_format.md) is picked up from `ellipsometry.measured` in the config,
# else $SIMCORE_ELLIPSOMETER_DATA, else reference_data/ellipsometer_measured.csv if that file exists;
# the figures then overlay it and the note quantifies the agreement.
#
# Settings: the `ellipsometry` section of the preset (configs/campaign/*.yaml, described in
# workflow/schemas/config.schema.yaml), e.g. --config "ellipsometry={meshes: 8}".

import os
import re

ELL = config["ellipsometry"]
if int(ELL["meshes"]) < 2 or int(ELL["batches"]) < 2:
    _config_error("ellipsometry.meshes", "meshes and batches must be >= 2 (standard errors)")
if int(ELL["photons"]) < int(ELL["meshes"]) or int(ELL["photons"]) < int(ELL["batches"]):
    _config_error("ellipsometry.photons", f"{ELL['photons']} is fewer than the batches")
ELL_SURFACES = {
    # surface name -> kind; the names appear in file names, figures and measured-data files
    "sandpaper_p1200": "sandpaper",
    "gold_a0.3": "scene",
}
ELL_THETAS = [wfcommon.theta_label(t) for t in ELL["thetas"]]


ELL_MEASURED = ell_measured()


rule ellipsometry_sandpaper_mesh:
    """The procedural sandpaper (realisation 0): a shaded ray-cast picture like Fig. 6(b) + statistics."""
    input:
        ELL["sandpaper_config"],
    output:
        png=report(
            f"{OUT}/ellipsometry/sandpaper_mesh.png",
            caption="../report/ellipsometry_mesh.rst",
            category="5. Ellipsometry",
            subcategory="Sandpaper model",
            labels={"surface": "sandpaper_p1200", "figure": "mesh (Fig. 6(b))"},
        ),
        json=f"{OUT}/ellipsometry/sandpaper_mesh.json",
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    conda:
        "../envs/simcore.yaml"
    log:
        f"{OUT}/logs/ellipsometry/sandpaper_mesh.log",
    script:
        "../scripts/ellipsometry_mesh.py"


rule ellipsometry_simulate:
    """One Mueller simulation of a surface at one incidence angle -> detector sums, AOP/DOLP table."""
    input:
        source=_ell_source,
    output:
        npz=f"{OUT}/ellipsometry/{{esurface}}/theta{{theta}}/measurement.npz",
        table=f"{OUT}/ellipsometry/{{esurface}}/theta{{theta}}/table.csv",
        summary=f"{OUT}/ellipsometry/{{esurface}}/theta{{theta}}/summary.json",
    wildcard_constraints:
        esurface="|".join(re.escape(s) for s in ELL_SURFACES),
    params:
        kind=lambda wc: ELL_SURFACES[wc.esurface],
        theta_deg=lambda wc: wfcommon.theta_degrees(wc.theta),
        seed=lambda wc: wfcommon.chunk_seed(f"ellipsometry/{wc.esurface}", wc.theta, 0),
        settings={k: v for k, v in ELL.items() if k != "measured"},
        max_interactions=SIM.get("max_interactions", 256),
    threads: 1
    resources:
        mem_mb=3000,
        runtime=lambda wc, attempt: attempt * (10 + int(ELL["photons"]) // 15000 // 60),
    conda:
        "../envs/simcore.yaml"
    log:
        f"{OUT}/logs/ellipsometry/simulate/{{esurface}}/theta{{theta}}.log",
    script:
        "../scripts/ellipsometry_simulate.py"


rule ellipsometry_figure:
    """AOP and DOLP vs exit angle for the six inputs (one surface, one incidence angle; Figs. 7-9)."""
    localrule: True
    input:
        table=f"{OUT}/ellipsometry/{{esurface}}/theta{{theta}}/table.csv",
        summary=f"{OUT}/ellipsometry/{{esurface}}/theta{{theta}}/summary.json",
        measured=[ELL_MEASURED] if ELL_MEASURED else [],
    output:
        report(
            f"{OUT}/ellipsometry/figure_{{esurface}}_theta{{theta}}.png",
            caption="../report/ellipsometry_figure.rst",
            category="5. Ellipsometry",
            subcategory="{esurface}",
            labels={"surface": "{esurface}", "figure": "AOP and DOLP, incidence {theta} deg"},
        ),
    wildcard_constraints:
        esurface="|".join(re.escape(s) for s in ELL_SURFACES),
    params:
        surface=lambda wc: wc.esurface,
        acceptance=float(ELL["acceptance_deg"][0]),
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    conda:
        "../envs/simcore.yaml"
    log:
        f"{OUT}/logs/ellipsometry/figure/{{esurface}}/theta{{theta}}.log",
    script:
        "../scripts/ellipsometry_figures.py"


rule ellipsometry_summary:
    """Sandpaper vs Beckmann gold overview, the closing note (numbers, leak counters, measured data)."""
    localrule: True
    input:
        tables=[f"{ell_dir(s, t)}/table.csv" for s in ELL_SURFACES for t in ELL_THETAS],
        summaries=[f"{ell_dir(s, t)}/summary.json" for s in ELL_SURFACES for t in ELL_THETAS],
        mesh=f"{OUT}/ellipsometry/sandpaper_mesh.json",
        measured=[ELL_MEASURED] if ELL_MEASURED else [],
    output:
        overview=report(
            f"{OUT}/ellipsometry/overview.png",
            caption="../report/ellipsometry_overview.rst",
            category="5. Ellipsometry",
            subcategory="Summary",
            labels={"surface": "both", "figure": "sandpaper vs Beckmann gold"},
        ),
        note=report(
            f"{OUT}/ellipsometry/ellipsometry_note.md",
            caption="../report/ellipsometry_note.rst",
            category="5. Ellipsometry",
            subcategory="Summary",
            labels={"surface": "both", "figure": "closing note"},
        ),
        agreement=f"{OUT}/ellipsometry/agreement.csv",
    params:
        surfaces=list(ELL_SURFACES),
        thetas=ELL_THETAS,
        settings=ELL,
        preset=config["preset"],
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    conda:
        "../envs/simcore.yaml"
    log:
        f"{OUT}/logs/ellipsometry/summary.log",
    script:
        "../scripts/ellipsometry_summary.py"


rule ellipsometry:
    """Target: the virtual-ellipsometer figures for the sandpaper and the Beckmann gold surface."""
    input:
        ellipsometry_outputs(),
