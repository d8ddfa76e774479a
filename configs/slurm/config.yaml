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
# Many short jobs cost more in queueing than in work: the small fixed-size simulations (Heitz,
# SCATMECH, ellipsometry and skip-cost chunks) are grouped, N independent jobs of a kind to one
# SLURM job run one after the other on one core (the group's runtime request is the sum of its
# members'), and so are the SCATMECH comparisons. The campaign's chunks (simulate_campaign) and the
# fast model's entries (smith_entry) are submitted one SLURM job each: grouped, Snakemake 9.27 put
# 26 of the smoke preset's chunks and 16 of its fast-model entries into two group jobs each, so
# they ran twice and rewrote outputs that the interval estimates had already read (a dry run
# afterwards wanted to redo the estimates, allocation and merges); groups also grew past
# group-components at DAG updates (64 members with 8). The rules that read the checkpoint's
# allocation (merge, difference, and after them the tables and figures) run on the submitting node
# (`localrule: True` in the rule files): grouped, a group formed before the checkpoint update kept
# a stale copy of such a job (input "<TBD>") and the run recorded a wrong input set for it. They
# take seconds each. So do the interval estimates between allocation rounds (they feed `allocate`,
# which also runs there).
groups:
  - simulate=sim
  - scatmech_simulate=sim
  - ellipsometry_simulate=sim
  - skip_cost=sim
  - scatmech_compare=analysis
group-components:
  - sim=8
  - analysis=8
set-resources:
  heitz_table:
    mem_mb: 4000
    runtime: 30
  summary:
    mem_mb: 4000
