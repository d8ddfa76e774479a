# Adaptive allocation (docs/statistics.md): after each simulation round, every entry's interval
# is estimated from the batches of its chunks; the checkpoint `allocate` gives the unanswered
# entries the chunks they are predicted to need for the next round.


rule estimate:
    """The headline interval of one entry from its first {n} chunks (simcore/analysis/answer.py), and
    the same from the first half of their batches (`_half`, the stability check of doubling the photons)."""
    localrule: True
    input:
        cells=lambda wc: [f"{d}/cells.npz" for d in campaign_chunk_dirs(wc.scene, wc.theta, wc.n)],
        summaries=lambda wc: [f"{d}/summary.json" for d in campaign_chunk_dirs(wc.scene, wc.theta, wc.n)],
    output:
        full=f"{OUT}/estimates/{{scene}}/theta{{theta}}/chunks{{n}}.json",
        half=f"{OUT}/estimates/{{scene}}/theta{{theta}}/chunks{{n}}_half.json",
    params:
        targets=TARGETS,
        cells=ANALYSIS["cells"],
        headline=ANALYSIS["headline"],
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    conda:
        "../envs/simcore.yaml"
    log:
        f"{OUT}/logs/estimate/{{scene}}/theta{{theta}}/chunks{{n}}.log",
    benchmark:
        f"{OUT}/benchmarks/estimate/{{scene}}/theta{{theta}}/chunks{{n}}.tsv"
    script:
        "../scripts/estimate.py"


checkpoint allocate:
    """Round {round}: every entry's status, and the chunks each gets in the next round."""
    localrule: True
    input:
        lambda wc: round_estimates(int(wc.round)),
    output:
        f"{OUT}/rounds/round{{round}}.json",
    params:
        round=lambda wc: int(wc.round),
        entries=lambda wc: [entry_key(s, t) for s, t in campaign_pairs()],
        photons_per_chunk=SIM["photons_per_chunk"],
        max_chunks=TARGETS["max_chunks"],
        entry_round_cpu_s=TARGETS["entry_round_cpu_s"],
        cost_model=TARGETS["cost_model"],
    wildcard_constraints:
        round=r"[0-9]+",
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    conda:
        "../envs/simcore.yaml"
    log:
        f"{OUT}/logs/allocate/round{{round}}.log",
    script:
        "../scripts/allocate.py"


rule stability:
    """Doubling the photons: each entry's headline interval from the first half of its final batches beside the final one."""
    localrule: True
    input:
        final=lambda wc: [estimate_path(s, t, final_chunks(s, t)) for s, t in campaign_pairs()],
        half=lambda wc: [estimate_path(s, t, final_chunks(s, t), half=True) for s, t in campaign_pairs()],
    output:
        csv=f"{OUT}/summary/stability.csv",
        md=f"{OUT}/summary/stability.md",
    params:
        entries=lambda wc: [entry_key(s, t) for s, t in campaign_pairs()],
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    conda:
        "../envs/simcore.yaml"
    log:
        f"{OUT}/logs/stability.log",
    script:
        "../scripts/stability.py"
