# Difference maps (per simulation x angle), then figures and renders (per simulation).


rule difference:
    """Intervals of the max ADM/MDM on the analysis cells from the batches (simcore/analysis/answer.py),
    and the maps, lobe geometry and single-scattering check on the map grid (simcore/analysis/difference.py)."""
    localrule: True
    input:
        summary=f"{OUT}/merged/campaign/{{scene}}/theta{{theta}}/summary.json",
        exr=f"{OUT}/merged/campaign/{{scene}}/theta{{theta}}/sensor.exr",
        halves=f"{OUT}/merged/campaign/{{scene}}/theta{{theta}}/halves.npz",
        cells=final_cells,
    output:
        stats=f"{OUT}/difference/{{scene}}/theta{{theta}}/stats.json",
        maps=f"{OUT}/difference/{{scene}}/theta{{theta}}/maps.npz",
    params:
        map_grid=ANALYSIS["map_grid"],
        extra_grids=ANALYSIS.get("extra_grids", []),
        extra_dtheta_deg=ANALYSIS.get("extra_dtheta_deg", []),
        cells=ANALYSIS["cells"],
        thresholds=ANALYSIS["thresholds"],
        curve_thresholds=ANALYSIS["curve_thresholds"],
        headline=ANALYSIS["headline"],
        targets=TARGETS,
        n_angles=lambda wc: len(CAMPAIGN[wc.scene]),
    threads: 1
    resources:
        mem_mb=3000,
        runtime=10,
    conda:
        "../envs/simcore.yaml"
    log:
        f"{OUT}/logs/difference/{{scene}}/theta{{theta}}.log",
    benchmark:
        f"{OUT}/benchmarks/difference/{{scene}}/theta{{theta}}.tsv"
    script:
        "../scripts/difference_maps.py"


rule figures:
    """ADM/MDM maps over the angles (paper Figs. 10 and 12) and the lobe images of one simulation."""
    localrule: True
    input:
        stats=lambda wc: difference_stats(wc.scene),
        maps=lambda wc: difference_maps(wc.scene),
    output:
        dm=report(
            f"{OUT}/figures/{{scene}}/dm_maps.png",
            caption="../report/dm_maps.rst",
            category="2. Difference maps",
            subcategory="{scene}",
            labels={"simulation": "{scene}", "figure": "ADM / MDM maps"},
        ),
        lobes=report(
            f"{OUT}/figures/{{scene}}/lobes.png",
            caption="../report/lobes.rst",
            category="3. BRDF lobes",
            subcategory="{scene}",
            labels={"simulation": "{scene}", "figure": "lobes"},
        ),
    params:
        headline=ANALYSIS["headline"],
        thetas=lambda wc: CAMPAIGN[wc.scene],
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    conda:
        "../envs/simcore.yaml"
    log:
        f"{OUT}/logs/figures/{{scene}}.log",
    script:
        "../scripts/figures.py"


rule render:
    """Spectral -> sRGB renders, polarised beside non-polarised (paper Fig. 11)."""
    localrule: True
    input:
        exrs=lambda wc: [f"{merged_dir('campaign', wc.scene, t)}/sensor.exr" for t in CAMPAIGN[wc.scene]],
        summaries=lambda wc: campaign_merged(wc.scene),
    output:
        report(
            f"{OUT}/figures/{{scene}}/render.png",
            caption="../report/render.rst",
            category="4. Renders",
            subcategory="{scene}",
            labels={"simulation": "{scene}", "figure": "render"},
        ),
    params:
        thetas=lambda wc: CAMPAIGN[wc.scene],
        exposure_percentile=config["render"].get("exposure_percentile", 99.5),
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    conda:
        "../envs/simcore.yaml"
    log:
        f"{OUT}/logs/render/{{scene}}.log",
    script:
        "../scripts/render.py"


rule differences:
    """Target: every difference statistic of the campaign."""
    input:
        [difference_stats(sim) for sim in CAMPAIGN],


rule campaign:
    """Target: every merged campaign run."""
    input:
        [campaign_merged(sim) for sim in CAMPAIGN],
