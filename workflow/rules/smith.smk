# The fast model beside the brute force: the position-free polarised Smith layered
# model (`simcore run --model smith`) on every campaign entry, compared with the campaign's
# heightfield results (target smith_compare), and the decision map of where polarisation
# matters (target decision_map).
#
#   snakemake --cores 2 smith_compare decision_map                        # default preset
#   snakemake --cores 2 smith_compare decision_map --config preset=smoke  # plumbing check
#
# Settings: the `smith` and `decision_map` sections of the preset (configs/campaign/*.yaml,
# described in workflow/schemas/config.schema.yaml).

rule smith_entry:
    """One campaign entry by the fast model, answered to the campaign's targets (or its photon cap)."""
    input:
        scene=f"{OUT}/scenes/campaign/{{scene}}.yaml",
    output:
        smith_entry_path("{scene}", "{theta}"),
    params:
        theta_deg=lambda wc: wfcommon.theta_degrees(wc.theta),
        seed=lambda wc: wfcommon.chunk_seed(wc.scene, wc.theta, 0),
        settings=SMITH,
        targets=TARGETS,
        cells=ANALYSIS["cells"],
        headline=ANALYSIS["headline"],
        max_interactions=SIM.get("max_interactions", 256),
    wildcard_constraints:
        scene="|".join(CAMPAIGN) or "none",
    threads: 1
    resources:
        mem_mb=3000,
        runtime=60,
    conda:
        "../envs/simcore.yaml"
    log:
        f"{OUT}/logs/smith/{{scene}}/theta{{theta}}.log",
    script:
        "../scripts/smith_entry.py"


rule smith_compare:
    """Brute force vs fast model on every campaign entry: energy splits, max ADM / MDM with
    intervals, CPU time at equal interval width, rank correlation; table and scatter plot."""
    localrule: True
    input:
        smith=lambda wc: [smith_entry_path(s, t) for s, t in campaign_pairs()],
        estimates=lambda wc: [estimate_path(s, t, final_chunks(s, t)) for s, t in campaign_pairs()],
        merged=lambda wc: [f"{merged_dir('campaign', s, t)}/summary.json" for s, t in campaign_pairs()],
    output:
        csv=report(f"{OUT}/smith/smith_compare.csv", caption="../report/smith_compare.rst",
                   category="7. Fast model", subcategory="brute force vs fast model", labels={"table": "every entry"}),
        md=f"{OUT}/smith/smith_compare.md",
        json=f"{OUT}/smith/smith_compare.json",
        figure=report(f"{OUT}/smith/smith_compare.png", caption="../report/smith_scatter.rst",
                      category="7. Fast model", subcategory="brute force vs fast model", labels={"table": "figure: scatter"}),
    params:
        entries=lambda wc: [entry_key(s, t) for s, t in campaign_pairs()],
        bootstrap=SMITH["bootstrap"],
        levels=DMAP["levels"],
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    conda:
        "../envs/simcore.yaml"
    log:
        f"{OUT}/logs/smith_compare.log",
    script:
        "../scripts/smith_compare.py"


rule fast_margin:
    """The fast model's model-discrepancy margin, each simulation's measured on the other
    simulations' entries (the planner's fast-model skips use it)."""
    localrule: True
    input:
        compare=f"{OUT}/smith/smith_compare.csv",
    output:
        json=f"{OUT}/smith/fast_margin.json",
        md=f"{OUT}/smith/fast_margin.md",
    params:
        tolerances=config["accuracy"]["tolerances"],
    conda:
        "../envs/simcore.yaml"
    log:
        f"{OUT}/logs/fast_margin.log",
    script:
        "../scripts/fast_margin.py"


rule decision_slice:
    """One slice of the decision map: every (top alpha, bottom alpha) cell of one stack at one angle."""
    output:
        decision_slice_path("{stack}", "{theta}"),
    params:
        theta_deg=lambda wc: wfcommon.theta_degrees(wc.theta),
        layers=lambda wc: DMAP["stacks"][wc.stack],
        settings=DMAP,
        targets=TARGETS,
        headline=ANALYSIS["headline"],
        seed=lambda wc: wfcommon.chunk_seed(wc.stack, wc.theta, 0),
        max_interactions=SIM.get("max_interactions", 256),
    wildcard_constraints:
        stack="|".join(DMAP["stacks"]),
    threads: 1
    resources:
        mem_mb=2000,
        runtime=120,
    conda:
        "../envs/simcore.yaml"
    log:
        f"{OUT}/logs/decision_map/{{stack}}/theta{{theta}}.log",
    benchmark:
        f"{OUT}/benchmarks/decision_map/{{stack}}/theta{{theta}}.tsv"
    script:
        "../scripts/decision_slice.py"


rule decision_map:
    """Target: the decision map, heatmaps of max ADM with the decision contours and the paper's scenes."""
    localrule: True
    input:
        slices=expand(decision_slice_path("{stack}", "{theta}"), stack=DMAP["stacks"], theta=DMAP_THETAS),
        scenes=sorted(str(p.relative_to(workflow.basedir)) for p in wfcommon.SCENE_DIR.glob("sim*.yaml")),
    output:
        figure=report(f"{OUT}/decision_map/decision_map.png", caption="../report/decision_map.rst",
                      category="7. Fast model", subcategory="decision map", labels={"table": "figure: map"}),
        csv=report(f"{OUT}/decision_map/decision_map.csv", caption="../report/decision_map_table.rst",
                   category="7. Fast model", subcategory="decision map", labels={"table": "every cell"}),
        md=f"{OUT}/decision_map/decision_map.md",
    params:
        settings=DMAP,
        campaign=config["campaign"]["sims"],
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    conda:
        "../envs/simcore.yaml"
    log:
        f"{OUT}/logs/decision_map.log",
    script:
        "../scripts/decision_map.py"
