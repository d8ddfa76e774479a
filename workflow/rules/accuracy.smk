# What accuracy costs in time: for sims 1, 6 and 7, error against a reference versus
# wall time as photons, mesh resolution and wavelength count vary; paired against independent
# runs at equal time; the cost of polarisation and Mueller accumulation; what the planner's
# exact skips save; and the planner's decisions (fast model first, then the brute-force pilot)
# for every campaign entry at each tolerance.
#
#   snakemake --cores 2 accuracy                        # default preset (about 10 min)
#   snakemake --cores 2 accuracy --config preset=smoke  # plumbing check
#
# Settings: the `accuracy` section of the preset (configs/campaign/*.yaml, described in
# workflow/schemas/config.schema.yaml), e.g. --config "accuracy={skip_photons: 20000}".

ACC = config["accuracy"]
ACCURACY_CASES = {scene: float(theta) for scene, theta in ACC["cases"].items()}
# the realisation study runs the campaign's own scenes: those of its scenes the preset simulates
REALISATION_SIMS = [s for s in config["realisation"]["sims"] if s in CAMPAIGN]
if int(ACC["sensor"]) % int(ACC["grid"]):
    _config_error("accuracy.grid", f"{ACC['grid']} does not divide accuracy.sensor {ACC['sensor']}")


rule accuracy_study:
    """All accuracy-time experiments of one scene (one core; runs in-process)."""
    input:
        scene="configs/scenes/{accscene}.yaml",
    output:
        csv=f"{OUT}/accuracy/{{accscene}}/study.csv",
        json=f"{OUT}/accuracy/{{accscene}}/study.json",
    params:
        settings=ACC,
        theta_deg=lambda w: ACCURACY_CASES[w.accscene],
    wildcard_constraints:
        accscene="|".join(ACCURACY_CASES),
    threads: 1
    resources:
        mem_mb=6000,
        runtime=ACC["runtime_min"],
    conda:
        "../envs/simcore.yaml"
    log:
        f"{OUT}/logs/accuracy_{{accscene}}.log",
    script:
        "../scripts/accuracy_study.py"


rule accuracy_report:
    """Curves and the per-scene table of the accuracy-time study."""
    localrule: True
    input:
        studies=expand(f"{OUT}/accuracy/{{s}}/study.json", s=ACCURACY_CASES),
    output:
        figure=report(f"{OUT}/accuracy/accuracy_time.png", caption="../report/accuracy.rst",
                      category="6. Accuracy and cost", subcategory="accuracy vs time"),
        csv=f"{OUT}/accuracy/accuracy_summary.csv",
        md=f"{OUT}/accuracy/accuracy_summary.md",
    params:
        campaign_photons=int(SIM["photons_per_chunk"]) * int(TARGETS["initial_chunks"]),
    conda:
        "../envs/simcore.yaml"
    log:
        f"{OUT}/logs/accuracy_report.log",
    script:
        "../scripts/accuracy_report.py"


rule planner_scene:
    """The planner's plan for one campaign scene at every campaign angle and tolerance: the fast
    model first (with its model-discrepancy margin measured on the other simulations), the
    brute-force pilot where it does not decide."""
    input:
        scene=f"{OUT}/scenes/campaign/{{scene}}.yaml",
        margin=f"{OUT}/smith/fast_margin.json",
    output:
        f"{OUT}/accuracy/planner/{{scene}}.json",
    params:
        settings=ACC,
        thetas_deg=lambda wc: [wfcommon.theta_degrees(t) for t in CAMPAIGN[wc.scene]],
        targets=TARGETS,
        cells=ANALYSIS["cells"],
        headline=ANALYSIS["headline"],
    wildcard_constraints:
        scene="|".join(CAMPAIGN) or "none",
    threads: 1
    resources:
        mem_mb=6000,
        runtime=60,
    conda:
        "../envs/simcore.yaml"
    log:
        f"{OUT}/logs/planner/{{scene}}.log",
    script:
        "../scripts/planner_scene.py"


rule planner_decisions:
    """The planner's decisions for every campaign entry at each tolerance: which runs may skip
    polarisation, which model decided, and on what bound, beside the campaign's brute-force interval."""
    localrule: True
    input:
        decisions=expand(f"{OUT}/accuracy/planner/{{scene}}.json", scene=CAMPAIGN),
        campaign=f"{OUT}/summary/summary_by_angle.csv",
    output:
        csv=report(f"{OUT}/accuracy/planner_decisions.csv", caption="../report/planner.rst",
                   category="6. Accuracy and cost", subcategory="planner"),
        md=f"{OUT}/accuracy/planner_decisions.md",
    conda:
        "../envs/simcore.yaml"
    log:
        f"{OUT}/logs/planner_decisions.log",
    script:
        "../scripts/planner_decisions.py"


rule skip_cost:
    """Tracing time of one campaign scene with and without the planner's exact skips."""
    input:
        scene=f"{OUT}/scenes/campaign/{{scene}}.yaml",
    output:
        f"{OUT}/accuracy/skips/{{scene}}.json",
    params:
        theta_deg=ACC["theta_deg"],
        photons=ACC["skip_photons"],
        repeats=ACC["skip_repeats"],
    threads: 1
    resources:
        mem_mb=6000,
        runtime=30,
    conda:
        "../envs/simcore.yaml"
    log:
        f"{OUT}/logs/skip_cost/{{scene}}.log",
    script:
        "../scripts/skip_cost.py"


rule skip_savings:
    """The time the exact skips save across the campaign (measured speed-ups x campaign times)."""
    localrule: True
    input:
        costs=expand(f"{OUT}/accuracy/skips/{{scene}}.json", scene=CAMPAIGN),
        merged=[path for sim in CAMPAIGN for path in campaign_merged(sim)],
    output:
        csv=report(f"{OUT}/accuracy/skip_savings.csv", caption="../report/skip_savings.rst",
                   category="6. Accuracy and cost", subcategory="planner"),
        md=f"{OUT}/accuracy/skip_savings.md",
    params:
        theta_deg=ACC["theta_deg"],
        photons=ACC["skip_photons"],
    conda:
        "../envs/simcore.yaml"
    log:
        f"{OUT}/logs/skip_savings.log",
    script:
        "../scripts/skip_savings.py"


rule accuracy:
    """Target: the accuracy-time study, the planner's decisions and what the exact skips save."""
    input:
        rules.accuracy_report.output,
        rules.planner_decisions.output,
        rules.skip_savings.output,


rule realisation:
    """Does the surface realisation matter for ADM? One entry on independent mesh seeds (docs/statistics.md)."""
    input:
        scene=f"{OUT}/scenes/campaign/{{scene}}.yaml",
    output:
        json=f"{OUT}/accuracy/realisation/{{scene}}.json",
    params:
        settings=config["realisation"],
        targets=TARGETS,
        cells=ANALYSIS["cells"],
        headline=ANALYSIS["headline"],
        chunk_photons=SIM["chunk_photons"],
        batches=BATCHES,
        event_mixture=lambda wc: event_mixture(wc.scene),
        photons_per_chunk=SIM["photons_per_chunk"],
    wildcard_constraints:
        scene="|".join(REALISATION_SIMS) or "none",
    threads: 1
    resources:
        mem_mb=4000,
        runtime=120,
    conda:
        "../envs/simcore.yaml"
    log:
        f"{OUT}/logs/realisation/{{scene}}.log",
    script:
        "../scripts/realisation.py"


rule realisation_table:
    """The realisation study of every scene it names, as one table."""
    localrule: True
    input:
        expand(f"{OUT}/accuracy/realisation/{{scene}}.json", scene=REALISATION_SIMS),
    output:
        md=report(f"{OUT}/accuracy/realisation.md", caption="../report/realisation.rst",
                  category="6. Accuracy and cost", subcategory="surface realisation"),
    conda:
        "../envs/simcore.yaml"
    log:
        f"{OUT}/logs/realisation_table.log",
    script:
        "../scripts/realisation_table.py"
