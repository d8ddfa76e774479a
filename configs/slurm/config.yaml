# Snakemake profile for a SLURM cluster (snakemake-executor-plugin-slurm, in the `workflow` extra):
#
#   snakemake --profile configs/slurm --config preset=paper
#
# Before the first run set your partition (and account) under default-resources below; see
# "Running on a cluster" in workflow/README.md. Edit them here: --default-resources on the command
# line replaces this whole default-resources mapping. Every job is one core (threads: 1,
# cpus_per_task: 1); simulate jobs declare mem_mb and runtime (minutes) computed from the mesh size
# and the photons of their chunk (workflow/rules/common.smk: sim_mem_mb, sim_runtime_min; tune them
# with the `resources` section of the campaign preset). Tested end to end on a local single-node
# SLURM by scripts/slurm_smoke.sh, with slurm_partition replaced by that cluster's `local`.
executor: slurm
jobs: 400                  # simultaneously submitted jobs
cores: 1                   # cores of the submitting (login) node for local rules
latency-wait: 120          # shared file systems are slow to show new files
retries: 2                 # simulate's mem_mb and runtime grow with the attempt
rerun-incomplete: true
keep-going: true
printshellcmds: true
max-jobs-per-second: 10
max-status-checks-per-second: 1
default-resources:
  slurm_partition: "compute"   # site specific
  # slurm_account: "myaccount"  # site specific (omit: the user's default account)
  mem_mb: 2000
  runtime: 30
  cpus_per_task: 1
# Many short jobs cost more in queueing than in work: the simulations are grouped, N independent
# jobs of a kind to one SLURM job run one after the other on one core (the group's runtime request
# is the sum of its members'): the campaign's chunks and the fast model's entries in group `campaign`, the small fixed-size
# Heitz, SCATMECH, ellipsometry and skip-cost chunks in group `sim`. Snakemake 9.27 merges groups
# again at every DAG update, so a group can hold up to about the square of its group-components
# (64 members with 8 were seen); hence the small number for the campaign, whose rounds come from
# the checkpoint `allocate`. The rules that read the checkpoint's allocation (merge, difference,
# and after them the tables and figures) run on the submitting node (`localrule: True` in the rule
# files): a group formed before a checkpoint update keeps a stale copy of such a job (input
# "<TBD>") beside the updated one and the run records a wrong input set for it, so that a dry run
# afterwards wanted to redo 5-7 of the 64 campaign merges. They take seconds each. So do the
# interval estimates between allocation rounds (they feed `allocate`, which also runs there).
groups:
  - simulate_campaign=campaign
  - simulate=sim
  - scatmech_simulate=sim
  - ellipsometry_simulate=sim
  - skip_cost=sim
  - smith_entry=campaign
  - scatmech_compare=analysis
group-components:
  - campaign=3
  - sim=8
  - analysis=8
set-resources:
  heitz_table:
    mem_mb: 4000
    runtime: 30
  summary:
    mem_mb: 4000
