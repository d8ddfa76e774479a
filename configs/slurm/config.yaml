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
# No job groups. Every job is its own SLURM job. Grouping (`groups:`, `group-components:`) is
# unsafe in a workflow with a checkpoint on Snakemake 9.27 with this plugin: at each DAG update
# after a checkpoint, groups are formed again, also for jobs unrelated to the checkpoint, and a
# member can be submitted a second time in a new group (snakemake/snakemake#1628,
# snakemake/snakemake-executor-plugin-slurm#253). Seen here: grouped campaign chunks and fast-model
# entries ran twice and rewrote files that the interval estimates had already read; groups grew past
# group-components (64 members with 8); a group formed before the checkpoint update kept a stale
# copy of a job (input "<TBD>"); and in CI a grouped ellipsometry_simulate rewrote its summary.json
# after the figure had read it, so a dry run afterwards wanted to redo the figure. The rules that
# read the checkpoint's allocation (merge, difference, and after them the tables and figures), the
# interval estimates between allocation rounds and `allocate` itself run on the submitting node
# (`localrule: True` in the rule files); they take seconds each.
set-resources:
  heitz_table:
    mem_mb: 4000
    runtime: 30
  summary:
    mem_mb: 4000
