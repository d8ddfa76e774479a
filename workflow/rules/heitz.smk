# The Heitz 2016 energy-split comparison (paper §4.1, Tables 1-2): every entry of
# reference_data/heitz_energy_tables.csv at every mesh factor of heitz.mesh_factors.


rule heitz_table:
    """Our non-polarised energy split vs Heitz's and the paper's tables (+ convergence)."""
    localrule: True
    input:
        reference="reference_data/heitz_energy_tables.csv",
        # the energy split lives in the chunk summaries: they are merged in-process
        # (simcore.analysis.merge.merge_summaries), no sensor images needed
        chunks=heitz_chunks,
    output:
        csv=f"{OUT}/heitz/heitz_comparison.csv",
        md=f"{OUT}/heitz/heitz_comparison.md",
        convergence=f"{OUT}/heitz/heitz_convergence.csv",
        figure=report(
            f"{OUT}/heitz/heitz_comparison.png",
            caption="../report/heitz.rst",
            category="1. Validation",
            subcategory="Heitz 2016 energy split",
        ),
    params:
        entries=HEITZ_ENTRIES,
        variants=HEITZ_VARIANTS,
        chunks=HEITZ["chunks"],
        main_variant=f"f{float(HEITZ['main_mesh_factor']):g}",
        max_se=HEITZ.get("max_se", 0.002),
    conda:
        "../envs/simcore.yaml"
    log:
        f"{OUT}/logs/heitz_table.log",
    script:
        "../scripts/heitz_table.py"


rule heitz:
    """Target: the Heitz comparison only."""
    input:
        heitz_outputs(),
