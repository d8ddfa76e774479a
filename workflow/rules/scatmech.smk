# SCATMECH comparison (paper §4.2, Fig. 4):
#
#   snakemake --cores 2 scatmech                        # default preset (about 15 min on 2 cores)
#   snakemake --cores 2 scatmech --config preset=smoke  # plumbing check (about 3 min; not results)
#
# Per case (scene x incidence angle): `meshes` surface realisations (mesh.seed = 1..meshes), one
# photon seed each, plus a second photon seed on the first mesh (the photon-only noise floor);
# single-scattering channel vs SCATMECH's Shadowed_Facet_BRDF_Model (Smith shadowing) over the lobe
# (SCATMECH m00 > 5 % of its maximum) -> simcore/analysis/scatmech_compare.py.  Outputs under
# {OUT}/scatmech/: scatmech_comparison.csv/.md (the table), scatmech_shadowing.csv, per-case
# comparison.json and the figures (maps_<case>.png, shadowing.png) registered in the report.
#
# Settings: the `scatmech` section of the preset (configs/campaign/*.yaml, described in
# workflow/schemas/config.schema.yaml), e.g. --config "scatmech={meshes: 4}".

import re

SCM = config["scatmech"]
SCATMECH_CASES = {case: (str(scene), float(theta)) for case, (scene, theta) in SCM["cases"].items()}
if int(SCM["meshes"]) < 2:
    _config_error("scatmech.meshes", f"{SCM['meshes']} (allowed: >= 2, for the standard errors)")
if int(SCM["sensor"]) % int(SCM["rebin"]):
    _config_error("scatmech.rebin", f"{SCM['rebin']} does not divide scatmech.sensor {SCM['sensor']}")
for _case, (_scene, _theta) in SCATMECH_CASES.items():
    if not (wfcommon.SCENE_DIR / f"{_scene}.yaml").exists():
        _config_error("scatmech", f"case {_case}: no scene file configs/scenes/{_scene}.yaml")


wildcard_constraints:
    scmcase="|".join(re.escape(c) for c in SCATMECH_CASES),
    scmmesh=r"[0-9]+",
    scmseed=r"[0-9]+",


rule scatmech_scene:
    """One surface realisation of a case's scene: mesh.seed = 1 + mesh index, the preset's sensor."""
    input:
        lambda wc: f"configs/scenes/{SCATMECH_CASES[wc.scmcase][0]}.yaml",
    output:
        f"{OUT}/scatmech/scenes/{{scmcase}}/mesh{{scmmesh}}.yaml",
    params:
        mesh_seed=lambda wc: 1 + int(wc.scmmesh),
        sensor_resolution=int(SCM["sensor"]),
    conda:
        "../envs/simcore.yaml"
    log:
        f"{OUT}/logs/scatmech/scene/{{scmcase}}/mesh{{scmmesh}}.log",
    localrule: True
    script:
        "../scripts/scatmech_scene.py"


rule scatmech_simulate:
    """One run: `simcore run` (polarised only) with a seed derived from (case, mesh, photon index)."""
    input:
        scene=f"{OUT}/scatmech/scenes/{{scmcase}}/mesh{{scmmesh}}.yaml",
    output:
        summary=f"{OUT}/scatmech/runs/{{scmcase}}/mesh{{scmmesh}}/seed{{scmseed}}/summary.json",
        exr=f"{OUT}/scatmech/runs/{{scmcase}}/mesh{{scmmesh}}/seed{{scmseed}}/sensor.exr",
    params:
        theta_deg=lambda wc: repr(float(SCATMECH_CASES[wc.scmcase][1])),
        photons=int(SCM["photons"]),
        seed=lambda wc: wfcommon.chunk_seed(f"scatmech/{wc.scmcase}/mesh{wc.scmmesh}", wfcommon.theta_label(SCATMECH_CASES[wc.scmcase][1]), int(wc.scmseed)),
        max_interactions=SIM.get("max_interactions", 256),
        outdir=lambda wc, output: str(Path(output.summary).parent),
    threads: 1
    resources:
        mem_mb=2000,
        runtime=lambda wc, attempt: attempt * (5 + int(SCM["photons"]) // 20000),
    conda:
        "../envs/simcore.yaml"
    log:
        f"{OUT}/logs/scatmech/simulate/{{scmcase}}/mesh{{scmmesh}}/seed{{scmseed}}.log",
    shell:
        "simcore run {input.scene} --theta {params.theta_deg} --photons {params.photons}"
        " --seed {params.seed} --polarisation polarised --max-interactions {params.max_interactions}"
        " --workers 1 --out {params.outdir} > {log} 2>&1"


rule scatmech_compare:
    """Lobe metrics vs SCATMECH with MC errors, s3 statistics, shadowing table (one case)."""
    input:
        summaries=lambda wc: [f"{scatmech_run_dir(wc.scmcase, m, s)}/summary.json" for m, s in scatmech_runs(wc.scmcase)],
        exrs=lambda wc: [f"{scatmech_run_dir(wc.scmcase, m, s)}/sensor.exr" for m, s in scatmech_runs(wc.scmcase)],
        scenes=lambda wc: [f"{OUT}/scatmech/scenes/{wc.scmcase}/mesh{m}.yaml" for m, s in scatmech_runs(wc.scmcase)],
    output:
        json=f"{OUT}/scatmech/{{scmcase}}/comparison.json",
        images=f"{OUT}/scatmech/{{scmcase}}/images.npz",
    params:
        theta_deg=lambda wc: float(SCATMECH_CASES[wc.scmcase][1]),
        fraction=float(SCM["lobe_fraction"]),
        rebin=int(SCM["rebin"]),
        n_sub=int(SCM["n_sub"]),
        n_azimuth=int(SCM["n_azimuth"]),
    threads: 1
    resources:
        mem_mb=3000,
        runtime=30,
    conda:
        "../envs/simcore.yaml"
    log:
        f"{OUT}/logs/scatmech/compare/{{scmcase}}.log",
    script:
        "../scripts/scatmech_case.py"


rule scatmech_maps:
    """Hemisphere maps of s0..s3: simulator (single, all orders), SCATMECH, differences (one case)."""
    localrule: True
    input:
        json=f"{OUT}/scatmech/{{scmcase}}/comparison.json",
        images=f"{OUT}/scatmech/{{scmcase}}/images.npz",
    output:
        report(
            f"{OUT}/scatmech/maps_{{scmcase}}.png",
            caption="../report/scatmech_maps.rst",
            category="1. Validation",
            subcategory="SCATMECH",
            labels={"case": "{scmcase}", "figure": "Stokes maps"},
        ),
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    conda:
        "../envs/simcore.yaml"
    log:
        f"{OUT}/logs/scatmech/maps/{{scmcase}}.log",
    script:
        "../scripts/scatmech_figures.py"


rule scatmech_table:
    """The comparison table of every case (+ Markdown note), the shadowing table and its figure."""
    localrule: True
    input:
        jsons=[f"{OUT}/scatmech/{case}/comparison.json" for case in SCATMECH_CASES],
    output:
        csv=report(
            f"{OUT}/scatmech/scatmech_comparison.csv",
            caption="../report/scatmech_table.rst",
            category="1. Validation",
            subcategory="SCATMECH",
            labels={"case": "all", "figure": "comparison table"},
        ),
        md=f"{OUT}/scatmech/scatmech_comparison.md",
        shadowing_csv=f"{OUT}/scatmech/scatmech_shadowing.csv",
        shadowing_png=report(
            f"{OUT}/scatmech/shadowing.png",
            caption="../report/scatmech_shadowing.rst",
            category="1. Validation",
            subcategory="SCATMECH",
            labels={"case": "all", "figure": "shadowing near grazing"},
        ),
    params:
        cases=list(SCATMECH_CASES),
        settings=SCM,
        preset=config["preset"],
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    conda:
        "../envs/simcore.yaml"
    log:
        f"{OUT}/logs/scatmech/table.log",
    script:
        "../scripts/scatmech_table.py"


rule scatmech:
    """Target: the SCATMECH comparison (figures and table)."""
    input:
        scatmech_outputs(),
