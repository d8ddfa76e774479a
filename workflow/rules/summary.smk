# Summary tables (per simulation x angle and per simulation), the trends of the paper's §5.4, and a
# figure comparing our maxima with the paper's Tables 3-4.


rule summary:
    """Every entry's answer with its interval, the verdict on the paper, threshold curves, cost, trends."""
    localrule: True
    input:
        unpack(campaign_benchmarks),  # benchmarks: every campaign job's benchmark file (the entries' cost)
        stats=[s for sim in CAMPAIGN for s in difference_stats(sim)],
        rounds=round_files(),
        paper="reference_data/paper_table34.csv",
        scenes=[f"configs/scenes/{sim}.yaml" for sim in CAMPAIGN],
    output:
        by_angle=report(
            f"{OUT}/summary/summary_by_angle.csv",
            caption="../report/summary_table.rst",
            category="0. Summary",
            labels={"table": "every entry"},
        ),
        verdict=report(
            f"{OUT}/summary/verdict.csv",
            caption="../report/verdict.rst",
            category="0. Summary",
            labels={"table": "verdict on the paper"},
        ),
        trends=report(
            f"{OUT}/summary/trends.csv",
            caption="../report/trends.rst",
            category="0. Summary",
            labels={"table": "trends of the paper (§5.4)"},
        ),
        counts=f"{OUT}/summary/status_counts.json",
        md=f"{OUT}/summary/summary.md",
        figure=report(
            f"{OUT}/summary/summary.png",
            caption="../report/summary.rst",
            category="0. Summary",
            labels={"table": "figure: ours vs paper"},
        ),
        thresholds=report(
            f"{OUT}/summary/threshold_dependence.png",
            caption="../report/threshold_dependence.rst",
            category="0. Summary",
            labels={"table": "figure: threshold dependence"},
        ),
        cost=report(
            f"{OUT}/summary/cost.png",
            caption="../report/cost.rst",
            category="0. Summary",
            labels={"table": "figure: what each answer cost"},
        ),
    params:
        headline=ANALYSIS["headline"],
        thresholds=ANALYSIS["thresholds"],
        curve_thresholds=ANALYSIS["curve_thresholds"],
        cells=ANALYSIS["cells"],
        targets=TARGETS,
        preset=config["preset"],
    conda:
        "../envs/simcore.yaml"
    log:
        f"{OUT}/logs/summary.log",
    script:
        "../scripts/summary.py"


rule campaign_summary:
    """Target: the campaign part (simulations through to the summary), without the validations."""
    input:
        rules.summary.output,
        rules.stability.output,
