# scene -> simulate (per scene x theta x chunk) -> merge chunks.
#
# {mesh} is "campaign" (the preset's mesh/sensor overrides) or "f<factor>" (the scene's own
# meshes x factor, the Heitz convergence variants).  {theta} is in degrees ("60") or radians
# ("0.5rad", as in the Heitz tables).


rule scene:
    """The scene a simulate job runs: the source scene plus the preset's overrides."""
    input:
        "configs/scenes/{scene}.yaml",
    output:
        f"{OUT}/scenes/{{mesh}}/{{scene}}.yaml",
    params:
        mesh=lambda wc: mesh_settings(wc.mesh, wc.scene),
        sensor_resolution=lambda wc: sensor_override(wc.mesh),
        # the derived scene itself is a parameter: when simcore's defaults (patch size, mesh
        # resolutions) or the preset change it, this job and everything downstream reruns
        derived=lambda wc: derived_scene(wc.scene, wc.mesh),
    conda:
        "../envs/simcore.yaml"
    log:
        f"{OUT}/logs/scene/{{mesh}}/{{scene}}.log",
    localrule: True
    script:
        "../scripts/make_scene.py"


rule simulate_campaign:
    """One campaign chunk: the run of `simcore run` with a seed derived from (scene, theta, chunk) and the
    master seed (config `seed`); its
    independent batches (simulate.batches_per_chunk) binned to the analysis cells (cells.npz, the input
    of every interval) and halved (halves.npz) as it runs (workflow/scripts/simulate_chunk.py)."""
    input:
        scene=f"{OUT}/scenes/campaign/{{scene}}.yaml",
    output:
        summary=f"{OUT}/runs/campaign/{{scene}}/theta{{theta}}/chunk{{chunk}}/summary.json",
        exr=f"{OUT}/runs/campaign/{{scene}}/theta{{theta}}/chunk{{chunk}}/sensor.exr",
        cells=f"{OUT}/runs/campaign/{{scene}}/theta{{theta}}/chunk{{chunk}}/cells.npz",
        halves=f"{OUT}/runs/campaign/{{scene}}/theta{{theta}}/chunk{{chunk}}/halves.npz",
    params:
        theta_deg=lambda wc: wfcommon.theta_degrees(wc.theta),
        photons=SIM["photons_per_chunk"],
        chunk_photons=SIM["chunk_photons"],
        batches=BATCHES,
        event_mixture=lambda wc: event_mixture(wc.scene),
        seed=lambda wc: wfcommon.chunk_seed(wc.scene, wc.theta, int(wc.chunk), MASTER_SEED),
        max_interactions=SIM.get("max_interactions", 256),
        # the cells are part of the chunk's output: changing them reruns the chunks
        cells=ANALYSIS["cells"],
        extra_dtheta_deg=ANALYSIS.get("extra_dtheta_deg", []),
        extra_grids=ANALYSIS.get("extra_grids", []),
    threads: 1
    resources:
        mem_mb=lambda wc, attempt: sim_mem_mb(wc, attempt, "campaign"),
        runtime=lambda wc, attempt: sim_runtime_min(wc, attempt, "campaign"),
    conda:
        "../envs/simcore.yaml"
    log:
        f"{OUT}/logs/simulate/campaign/{{scene}}/theta{{theta}}/chunk{{chunk}}.log",
    benchmark:
        f"{OUT}/benchmarks/simulate/campaign/{{scene}}/theta{{theta}}/chunk{{chunk}}.tsv"
    script:
        "../scripts/simulate_chunk.py"


rule simulate:
    """One chunk of a Heitz mesh variant: `simcore run` with a seed derived from (scene, theta, chunk)."""
    input:
        scene=f"{OUT}/scenes/{{mesh}}/{{scene}}.yaml",
    output:
        summary=f"{OUT}/runs/{{mesh}}/{{scene}}/theta{{theta}}/chunk{{chunk}}/summary.json",
        exr=f"{OUT}/runs/{{mesh}}/{{scene}}/theta{{theta}}/chunk{{chunk}}/sensor.exr",
    wildcard_constraints:
        mesh=r"f[0-9.]+",
    params:
        theta_deg=lambda wc: repr(wfcommon.theta_degrees(wc.theta)),
        photons=lambda wc: photons_per_chunk(wc.mesh),
        seed=lambda wc: wfcommon.chunk_seed(wc.scene, wc.theta, int(wc.chunk)),
        max_interactions=SIM.get("max_interactions", 256),
    threads: 1
    resources:
        mem_mb=sim_mem_mb,
        runtime=sim_runtime_min,
    conda:
        "../envs/simcore.yaml"
    log:
        f"{OUT}/logs/simulate/{{mesh}}/{{scene}}/theta{{theta}}/chunk{{chunk}}.log",
    benchmark:
        f"{OUT}/benchmarks/simulate/{{mesh}}/{{scene}}/theta{{theta}}/chunk{{chunk}}.tsv"
    shell:
        "simcore run {input.scene} --theta {params.theta_deg} --photons {params.photons}"
        " --seed {params.seed} --max-interactions {params.max_interactions}"
        " --workers 1 --out $(dirname {output.summary}) > {log} 2>&1"


rule merge:
    """N_hit-weighted merge of the chunks (simcore/analysis/merge.py) + the two halves."""
    localrule: True
    input:
        unpack(chunk_inputs),
    output:
        summary=f"{OUT}/merged/{{mesh}}/{{scene}}/theta{{theta}}/summary.json",
        exr=f"{OUT}/merged/{{mesh}}/{{scene}}/theta{{theta}}/sensor.exr",
        halves=f"{OUT}/merged/{{mesh}}/{{scene}}/theta{{theta}}/halves.npz",
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    conda:
        "../envs/simcore.yaml"
    log:
        f"{OUT}/logs/merge/{{mesh}}/{{scene}}/theta{{theta}}.log",
    benchmark:
        f"{OUT}/benchmarks/merge/{{mesh}}/{{scene}}/theta{{theta}}.tsv"
    script:
        "../scripts/merge_chunks.py"
