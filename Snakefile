# The campaign (paper §5) and its validations (paper §4) as one workflow (see workflow/README.md).
#
#   snakemake --cores 2                        # preset `default`: campaign, validations, studies
#   snakemake --cores 2 --config preset=smoke  # a few minutes
#   snakemake --cores 2 heitz                  # only the Heitz comparison
#   snakemake --cores 2 pbrdf                  # Mitsuba 3 tables of the simulations (not in `all`)
#   snakemake --report report.html             # HTML report of the finished run
#
# The preset (configs/campaign/<preset>.yaml) is deep-merged with --config values and
# validated against workflow/schemas/config.schema.yaml before anything runs.

from snakemake.utils import min_version

min_version("9.0")


include: "workflow/rules/common.smk"
include: "workflow/rules/simulate.smk"
include: "workflow/rules/allocate.smk"
include: "workflow/rules/heitz.smk"
include: "workflow/rules/analysis.smk"
include: "workflow/rules/summary.smk"
include: "workflow/rules/scatmech_common.smk"
include: "workflow/rules/scatmech.smk"
include: "workflow/rules/ellipsometry_common.smk"
include: "workflow/rules/ellipsometry.smk"
include: "workflow/rules/accuracy.smk"
include: "workflow/rules/smith_common.smk"
include: "workflow/rules/smith.smk"
include: "workflow/rules/pbrdf_common.smk"
include: "workflow/rules/pbrdf.smk"


report: "workflow/report/workflow.rst"


rule all:
    input:
        summary_outputs(),
        campaign_figures(),
        heitz_outputs(),
        scatmech_outputs(),
        ellipsometry_outputs(),
        rules.accuracy_report.output,
        rules.planner_decisions.output,
        rules.skip_savings.output,
        rules.realisation_table.output,
        rules.smith_compare.output,
        rules.decision_map.output,
    default_target: True
