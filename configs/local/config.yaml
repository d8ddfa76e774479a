# Snakemake profile for runs on one machine (scripts/campaign.sh, .ci/run):
#
#   snakemake --profile configs/local --cores 2 [--config preset=smoke]
#
# Snakemake's job rate limiter (default 100 jobs per 1 s) re-arms a re-evaluation of every ready
# job one timespan after each scheduling pass, so a 2-core run with hundreds of waiting jobs runs
# tens of passes per job: with the default window, 18.3 % of the default campaign's CPU went to the
# scheduler on 963d085 (CHANGELOG.md); with this one its share is in reports/provenance.json
# (`parts`, from scripts/snakemake_cpu.py). A 10-s window runs far fewer passes; the cost is that
# Snakemake may wait up to one window before it exits. The cluster profile (configs/slurm) keeps
# its own submission rate.
max-jobs-per-timespan: "1000/10s"
# The greedy job selector instead of the ILP one (Snakemake's default when pulp is installed): the
# ILP solves a program in a CBC child process at every scheduling pass, to save temporary files and
# balance resources this workflow does not declare. On the smoke campaign part (435 jobs) it cost
# 27.2 s of scheduler CPU against 13.7 s with greedy and 9 s more in solver processes, 7 % of the run's
# CPU outside the chunks (c5d18c8, CHANGELOG.md).
scheduler: greedy
