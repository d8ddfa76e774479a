#!/usr/bin/env bash
# A real single-node SLURM cluster on this machine, as a test fixture for the cluster profile
# (configs/slurm): Debian's slurm-wlm (slurmctld + slurmd), slurmdbd on a private MariaDB (the
# accounting that `sacct`, the executor plugin's job-status query, reads) and a private munged.
#
#   bash scripts/slurm_local.sh start    # install the Debian packages if missing, start, wait until the node is idle
#   bash scripts/slurm_local.sh stop     # stop every daemon this script started (by their pid files)
#   bash scripts/slurm_local.sh status   # exit 0 if the cluster answers and its node is usable
#
# Both start and stop are idempotent. Everything lives in one state directory, $SIMCORE_SLURM_DIR
# (default /var/tmp/simcore-slurm): configuration, spool, logs, the database, pid files. The one
# file outside it is the symlink /etc/slurm/slurm.conf -> $SIMCORE_SLURM_DIR/etc/slurm.conf, the
# path every SLURM client reads by default (as on a real cluster); it is needed because the
# executor's job step runs `srun` with every SLURM_* variable removed, SLURM_CONF included. The
# script refuses to replace an /etc/slurm/slurm.conf that is not its own symlink, and `stop`
# removes the symlink. Without systemd and cgroups: ProctrackType=proctrack/linuxproc,
# TaskPlugin=task/none, JobAcctGatherType=linux, the node as `slurmd -C` describes it, daemons
# forked into the background. All daemons listen on 127.0.0.1 only. Cluster `simcore`, one
# partition `local` (the default); jobs run as the user who submits them.
set -euo pipefail

STATE=${SIMCORE_SLURM_DIR:-/var/tmp/simcore-slurm}
CLUSTER=simcore
PARTITION=local
DB_PORT=${SIMCORE_SLURM_DB_PORT:-16819}
CTLD_PORT=${SIMCORE_SLURM_CTLD_PORT:-16817}
SLURMD_PORT=${SIMCORE_SLURM_SLURMD_PORT:-16818}
DBD_PORT=${SIMCORE_SLURM_DBD_PORT:-16820}
ETC=$STATE/etc
RUN=$STATE/run
LOG=$STATE/log
export SLURM_CONF=$ETC/slurm.conf
SYSTEM_CONF=/etc/slurm/slurm.conf
PACKAGES="slurm-wlm slurmdbd munge mariadb-server"

die() { echo "slurm_local: $*" >&2; exit 1; }

# pid of a daemon from its pid file, if that process is alive
alive_pid() {
  local pidfile=$1 pid
  [ -s "$pidfile" ] || return 1
  pid=$(cat "$pidfile")
  kill -0 "$pid" 2>/dev/null || return 1
  echo "$pid"
}

# wait_for SECONDS DESCRIPTION COMMAND...: poll COMMAND (each try at most 10 s) until it succeeds
wait_for() {
  local seconds=$1 what=$2 deadline
  shift 2
  deadline=$((SECONDS + seconds))
  while [ "$SECONDS" -lt "$deadline" ]; do
    if timeout 10 "$@" >/dev/null 2>&1; then return 0; fi
    sleep 0.5
  done
  die "$what did not come up within ${seconds} s (logs: $LOG)"
}

install_packages() {
  local missing=0 bin
  for bin in slurmctld slurmd slurmdbd sbatch sacct munged mariadbd mariadb-install-db; do
    command -v "$bin" >/dev/null 2>&1 || missing=1
  done
  [ "$missing" -eq 0 ] && return 0
  [ "$(id -u)" -eq 0 ] || die "needs root to install the Debian packages: apt-get install $PACKAGES"
  echo "slurm_local: installing $PACKAGES"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  # shellcheck disable=SC2086
  apt-get install -y -qq -o DPkg::Lock::Timeout=600 --no-install-recommends $PACKAGES >"$STATE/apt.log" 2>&1 \
    || { tail -20 "$STATE/apt.log" >&2; die "apt-get install $PACKAGES failed (log: $STATE/apt.log)"; }
}

write_config() {
  local node host
  host=$(hostname -s)
  # "NodeName=vm CPUs=2 Boards=1 SocketsPerBoard=1 CoresPerSocket=2 ThreadsPerCore=1 RealMemory=24105"
  node=$(slurmd -C | head -n 1)
  [[ $node == NodeName=* ]] || die "slurmd -C printed no node line: $node"
  cat >"$ETC/slurm.conf" <<EOF
# Written by scripts/slurm_local.sh (test fixture; not a template for a real cluster).
ClusterName=$CLUSTER
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$CTLD_PORT
SlurmdPort=$SLURMD_PORT
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$RUN/munge.socket
CredType=cred/munge
StateSaveLocation=$STATE/spool/ctld
SlurmdSpoolDir=$STATE/spool/slurmd
SlurmctldPidFile=$RUN/slurmctld.pid
SlurmdPidFile=$RUN/slurmd.pid
SlurmctldLogFile=$LOG/slurmctld.log
SlurmdLogFile=$LOG/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/linux
JobAcctGatherFrequency=30
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
SchedulerType=sched/backfill
MpiDefault=none
ReturnToService=2
SlurmdTimeout=120
InactiveLimit=0
KillWait=10
MinJobAge=300
AccountingStorageType=accounting_storage/slurmdbd
AccountingStorageHost=127.0.0.1
AccountingStoragePort=$DBD_PORT
AccountingStoragePass=$RUN/munge.socket
JobCompType=jobcomp/none
$node NodeAddr=127.0.0.1 State=UNKNOWN
PartitionName=$PARTITION Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
  cat >"$ETC/slurmdbd.conf" <<EOF
# Written by scripts/slurm_local.sh (test fixture).
AuthType=auth/munge
AuthInfo=socket=$RUN/munge.socket
DbdHost=localhost
DbdAddr=127.0.0.1
DbdPort=$DBD_PORT
SlurmUser=root
PidFile=$RUN/slurmdbd.pid
LogFile=$LOG/slurmdbd.log
StorageType=accounting_storage/mysql
StorageHost=127.0.0.1
StoragePort=$DB_PORT
StorageUser=slurm
StoragePass=simcore-local
StorageLoc=slurm_acct_db
EOF
  chmod 600 "$ETC/slurmdbd.conf"
}

link_system_conf() {
  if [ -L "$SYSTEM_CONF" ] && [ "$(readlink "$SYSTEM_CONF")" = "$SLURM_CONF" ]; then return 0; fi
  if [ -e "$SYSTEM_CONF" ] || [ -L "$SYSTEM_CONF" ]; then
    die "$SYSTEM_CONF exists and is not this fixture's symlink to $SLURM_CONF: refusing to replace it"
  fi
  mkdir -p "$(dirname "$SYSTEM_CONF")"
  ln -s "$SLURM_CONF" "$SYSTEM_CONF"
}

unlink_system_conf() {
  if [ -L "$SYSTEM_CONF" ] && [ "$(readlink "$SYSTEM_CONF")" = "$SLURM_CONF" ]; then rm -f "$SYSTEM_CONF"; fi
}

start_munge() {
  alive_pid "$RUN/munged.pid" >/dev/null && return 0
  if [ ! -s "$ETC/munge.key" ]; then
    (umask 077 && dd if=/dev/urandom of="$ETC/munge.key" bs=1024 count=1 status=none)
  fi
  chmod 400 "$ETC/munge.key"
  munged --force --socket="$RUN/munge.socket" --key-file="$ETC/munge.key" --pid-file="$RUN/munged.pid" \
    --log-file="$LOG/munged.log" --seed-file="$STATE/munge.seed"
  wait_for 20 munged bash -c "munge -n -S '$RUN/munge.socket' | unmunge -S '$RUN/munge.socket'"
}

DB_CLIENT=(mariadb --no-defaults --socket="$RUN/mariadb.sock" -u root)

start_mariadb() {
  if ! alive_pid "$RUN/mariadb.pid" >/dev/null; then
    if [ ! -d "$STATE/db/mysql" ]; then
      mariadb-install-db --no-defaults --datadir="$STATE/db" --user=root --skip-test-db \
        --auth-root-authentication-method=socket >"$LOG/mariadb-install.log" 2>&1 \
        || die "mariadb-install-db failed (log: $LOG/mariadb-install.log)"
    fi
    mariadbd --no-defaults --datadir="$STATE/db" --user=root --bind-address=127.0.0.1 --port="$DB_PORT" \
      --socket="$RUN/mariadb.sock" --pid-file="$RUN/mariadb.pid" --log-error="$LOG/mariadb.log" \
      --innodb-buffer-pool-size=64M --innodb-lock-wait-timeout=900 --max-connections=50 \
      </dev/null >>"$LOG/mariadb.out" 2>&1 &
    disown
    wait_for 60 MariaDB "${DB_CLIENT[@]}" -e "SELECT 1"
  fi
  "${DB_CLIENT[@]}" -e "CREATE DATABASE IF NOT EXISTS slurm_acct_db;
         CREATE USER IF NOT EXISTS 'slurm'@'127.0.0.1' IDENTIFIED BY 'simcore-local';
         CREATE USER IF NOT EXISTS 'slurm'@'localhost' IDENTIFIED BY 'simcore-local';
         GRANT ALL ON slurm_acct_db.* TO 'slurm'@'127.0.0.1';
         GRANT ALL ON slurm_acct_db.* TO 'slurm'@'localhost';"
}

start_slurmdbd() {
  if ! alive_pid "$RUN/slurmdbd.pid" >/dev/null; then
    slurmdbd
  fi
  wait_for 60 slurmdbd sacctmgr -n list cluster
  if [ -z "$(sacctmgr -n -P list cluster "$CLUSTER" format=cluster)" ]; then
    sacctmgr -i add cluster "$CLUSTER" >/dev/null
  fi
}

node_usable() {
  local state
  state=$(sinfo -h -N -p "$PARTITION" -o %t 2>/dev/null | head -n 1)
  [[ $state == idle* || $state == mix* || $state == alloc* ]]
}

start_slurm() {
  alive_pid "$RUN/slurmctld.pid" >/dev/null || slurmctld
  wait_for 60 slurmctld scontrol ping
  alive_pid "$RUN/slurmd.pid" >/dev/null || slurmd
  local i
  for ((i = 0; i < 120; i++)); do
    node_usable && return 0
    # a node left down/drained by an earlier unclean stop: give it back
    if sinfo -h -N -o %t 2>/dev/null | grep -qE "^(down|drain)"; then
      scontrol update nodename="$(hostname -s)" state=resume >/dev/null 2>&1 || true
    fi
    sleep 0.5
  done
  sinfo -N -l >&2 || true
  die "node not idle within 60 s (logs: $LOG)"
}

status() {
  [ -f "$SLURM_CONF" ] && [ -L "$SYSTEM_CONF" ] || return 1
  alive_pid "$RUN/slurmctld.pid" >/dev/null && alive_pid "$RUN/slurmd.pid" >/dev/null \
    && alive_pid "$RUN/slurmdbd.pid" >/dev/null && scontrol ping >/dev/null 2>&1 && node_usable
}

# stop_daemon NAME: SIGTERM the pid of its pid file, wait up to 30 s, then SIGKILL
stop_daemon() {
  local name=$1 pid i
  pid=$(alive_pid "$RUN/$name.pid") || { rm -f "$RUN/$name.pid"; return 0; }
  kill "$pid" 2>/dev/null || true
  for ((i = 0; i < 60; i++)); do
    kill -0 "$pid" 2>/dev/null || { rm -f "$RUN/$name.pid"; return 0; }
    sleep 0.5
  done
  echo "slurm_local: $name (pid $pid) ignored SIGTERM for 30 s; killing it" >&2
  kill -9 "$pid" 2>/dev/null || true
  rm -f "$RUN/$name.pid"
}

case "${1:-}" in
  start)
    mkdir -p "$ETC" "$RUN" "$LOG" "$STATE/spool/ctld" "$STATE/spool/slurmd" "$STATE/db"
    chmod 755 "$STATE" "$ETC" "$RUN"
    install_packages
    if status; then
      echo "slurm_local: already running (SLURM_CONF=$SLURM_CONF)"
      exit 0
    fi
    alive_pid "$RUN/slurmctld.pid" >/dev/null || write_config
    link_system_conf
    start_munge
    start_mariadb
    start_slurmdbd
    start_slurm
    echo "slurm_local: running: cluster $CLUSTER, partition $PARTITION, node $(hostname -s) (SLURM_CONF=$SLURM_CONF)"
    ;;
  stop)
    if [ -f "$SLURM_CONF" ] && alive_pid "$RUN/slurmctld.pid" >/dev/null; then
      scancel --full -u "$(id -un)" >/dev/null 2>&1 || true
    fi
    for daemon in slurmd slurmctld slurmdbd mariadb munged; do
      stop_daemon "$daemon"
    done
    unlink_system_conf
    echo "slurm_local: stopped"
    ;;
  status)
    if status; then
      echo "slurm_local: running (SLURM_CONF=$SLURM_CONF)"
    else
      echo "slurm_local: not running"
      exit 1
    fi
    ;;
  *)
    die "usage: bash scripts/slurm_local.sh start|stop|status"
    ;;
esac
