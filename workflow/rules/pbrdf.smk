# Mitsuba 3 measured_polarized tables of the campaign's simulations (docs/pbrdf.md): one
# `simcore pbrdf` per simulation of campaign.sims, on its campaign scene (the preset's mesh and
# sensor), and a table of their sizes and times.  Not part of the default target.
#
#   snakemake --cores 2 pbrdf                         # default preset
#   snakemake --cores 2 pbrdf --config preset=smoke   # plumbing check
#
# Settings: the `pbrdf` section of the preset (configs/campaign/*.yaml, described in
# workflow/schemas/config.schema.yaml); paths and helpers in pbrdf_common.smk.  Needs Mitsuba 3 (pip install -e ".[mitsuba]").

rule pbrdf_table:
    """One simulation's table: its Mueller-matrix BRDF at pbrdf.incidence_angles incidence angles
    resampled onto measured_polarized's grid, with its standard and interpolation errors beside it
    (workflow/scripts/pbrdf_table.py; simcore.export.pbrdf_export)."""
    input:
        scene=f"{OUT}/scenes/campaign/{{scene}}.yaml",
    output:
        table=f"{OUT}/pbrdf/{{scene}}.pbsdf",
        errors=f"{OUT}/pbrdf/{{scene}}.errors.npz",
        record=f"{OUT}/pbrdf/{{scene}}.json",
        nonpol=[f"{OUT}/pbrdf/{{scene}}_nonpol.pbsdf", f"{OUT}/pbrdf/{{scene}}_nonpol.errors.npz",
                f"{OUT}/pbrdf/{{scene}}_nonpol.json"] if PBRDF["nonpol"] else [],
    params:
        photons=PBRDF["photons"],
        incidence_angles=PBRDF["incidence_angles"],
        grid=PBRDF["grid"],
        seed=lambda wc: wfcommon.chunk_seed(wc.scene, "pbrdf", int(PBRDF["seed"])),
        max_interactions=SIM.get("max_interactions", 256),
    wildcard_constraints:
        scene="|".join(PBRDF_SIMS) if PBRDF_SIMS else "none",
    threads: 2
    resources:
        mem_mb=lambda wc, attempt: sim_mem_mb(wc, attempt, "campaign") + int(PBRDF["mem_mb"]),
        runtime=PBRDF["runtime_min"],
    conda:
        "../envs/pbrdf.yaml"
    log:
        f"{OUT}/logs/pbrdf/{{scene}}.log",
    benchmark:
        f"{OUT}/benchmarks/pbrdf/{{scene}}.tsv"
    script:
        "../scripts/pbrdf_table.py"


rule pbrdf_summary:
    """Each table's size, time, photons and error summary (one row per table), as CSV and as a
    markdown record headed by its preset, settings and commit."""
    localrule: True
    input:
        records=[f"{OUT}/pbrdf/{s}.json" for s in PBRDF_SIMS],
    output:
        csv=f"{OUT}/pbrdf/tables.csv",
        md=f"{OUT}/pbrdf/tables.md",
    params:
        preset=config["preset"],
        pbrdf=PBRDF,
    conda:
        "../envs/pbrdf.yaml"
    log:
        f"{OUT}/logs/pbrdf/summary.log",
    script:
        "../scripts/pbrdf_summary.py"


rule pbrdf:
    """Every simulation's measured_polarized table and their summary."""
    input:
        pbrdf_outputs(),
