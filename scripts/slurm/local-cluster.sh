#!/usr/bin/env bash
# A real single-node Slurm on localhost, for testing the recipe (and trying it out): munged on
# its own socket, slurmctld and slurmd, all state, spool and logs under one folder.
#
#   scripts/slurm/local-cluster.sh start [DIR]   # prints `export SLURM_CONF=DIR/slurm.conf`
#   scripts/slurm/local-cluster.sh stop [DIR]
#
# DIR defaults to $RASR_SLURM_DIR or /tmp/rasr-slurm. Needs root (the daemons run as root) and
# Debian's slurm-wlm and munge (scripts/install-deps.sh). No cgroups: proctrack/linuxproc and
# task/none. Ports: $RASR_SLURM_PORT (slurmctld) and the next one (slurmd), default 16817.
set -euo pipefail
action=${1:-}
dir=${2:-${RASR_SLURM_DIR:-/tmp/rasr-slurm}}
port=${RASR_SLURM_PORT:-16817}

die() { echo "local-cluster: $*" >&2; exit 1; }

stop() {
  [ -d "$dir" ] || return 0
  if [ -f "$dir/slurm.conf" ] && command -v scontrol >/dev/null; then
    SLURM_CONF="$dir/slurm.conf" timeout 5 scontrol shutdown >/dev/null 2>&1 || true
  fi
  # Each daemon by the pid it wrote, never by name.
  for name in slurmd slurmctld munged; do
    pidfile="$dir/$name.pid"
    [ -f "$pidfile" ] || continue
    pid=$(cat "$pidfile" 2>/dev/null || true)
    if [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null; then
      kill "$pid" 2>/dev/null || true
      for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
      kill -9 "$pid" 2>/dev/null || true
    fi
    rm -f "$pidfile"
  done
}

start() {
  [ "$(id -u)" -eq 0 ] || die "must run as root (slurmd starts the job steps as their users)"
  for tool in munged mungekey slurmctld slurmd sbatch sinfo scontrol; do
    command -v "$tool" >/dev/null || die "$tool not found: install slurm-wlm and munge (scripts/install-deps.sh)"
  done
  stop
  # Whatever fails from here on, nothing is left running.
  trap stop EXIT
  rm -rf "$dir"
  mkdir -p "$dir/state" "$dir/spool" "$dir/munge"
  chmod 700 "$dir" "$dir/munge"
  mungekey --create --keyfile="$dir/munge/munge.key" --force >/dev/null
  chmod 600 "$dir/munge/munge.key"
  munged --socket="$dir/munge/munge.socket" --key-file="$dir/munge/munge.key" --pid-file="$dir/munged.pid" \
    --log-file="$dir/munge/munged.log" --seed-file="$dir/munge/munged.seed" --force \
    || die "munged failed to start: $(tail -5 "$dir/munge/munged.log" 2>/dev/null)"

  local host cpus mem
  host=$(hostname -s)
  cpus=$(nproc)
  mem=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 / 2 ))
  cat > "$dir/slurm.conf" <<CONF
ClusterName=rasrlocal
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$port
SlurmdPort=$((port + 1))
AuthType=auth/munge
AuthInfo=socket=$dir/munge/munge.socket
CredType=cred/munge
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/slurmctld.log
SlurmdLogFile=$dir/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
SchedulerType=sched/builtin
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
SlurmdTimeout=30
NodeName=rasrnode NodeHostname=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=local Nodes=rasrnode Default=YES MaxTime=INFINITE State=UP
CONF
  export SLURM_CONF="$dir/slurm.conf"
  slurmctld -c -f "$SLURM_CONF" || die "slurmctld failed to start: $(tail -5 "$dir/slurmctld.log" 2>/dev/null)"
  slurmd -f "$SLURM_CONF" -N rasrnode || die "slurmd failed to start: $(tail -5 "$dir/slurmd.log" 2>/dev/null)"
  for _ in $(seq 150); do
    state=$(sinfo -h -N -o %T 2>/dev/null | head -1 || true)
    case "$state" in idle*|mix*|alloc*) trap - EXIT; echo "export SLURM_CONF=$SLURM_CONF"; return 0 ;; esac
    sleep 0.2
  done
  echo "local-cluster: node state '${state:-none}' after 30 s; slurmctld.log:" >&2
  tail -20 "$dir/slurmctld.log" >&2 || true
  echo "local-cluster: slurmd.log:" >&2
  tail -20 "$dir/slurmd.log" >&2 || true
  exit 1
}

case "$action" in
  start) start ;;
  stop) stop ;;
  *) echo "usage: $0 start|stop [DIR]" >&2; exit 2 ;;
esac
