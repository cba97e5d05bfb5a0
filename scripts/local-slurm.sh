#!/usr/bin/env bash
# A single-node Slurm on this machine, for the farm test and for a workstation:
#   local-slurm.sh start    install slurm-wlm and munge if missing, write the configuration,
#                           start munged, slurmctld and slurmd, wait until the node is idle
#   local-slurm.sh stop     stop the three daemons this script started
#   local-slurm.sh status   print their state; exit 0 when the node takes jobs, 1 otherwise
#   local-slurm.sh env      print the line that points Slurm's commands at this cluster
# Everything lives in one state folder the script owns, $ICHEAT_SLURM_DIR (default
# /var/lib/icheat-slurm): the munge key and socket, slurm.conf (this host's CPUs and memory
# from `slurmd -C`), the controller's and the node's spool, pid and log files. It never
# touches /etc/slurm or the system's munged (its own socket and ports, 6917 and 6918, so a
# system Slurm can run beside it). Every command is idempotent. Needs root (the daemons run
# as root); as another user it prints the command to run and exits 1.
set -eu
here="$(cd "$(dirname "$0")" && pwd)"
state="${ICHEAT_SLURM_DIR:-/var/lib/icheat-slurm}"
conf="$state/slurm.conf"
socket="$state/munge/munge.socket"
cmd="${1:-}"

usage() { echo "usage: local-slurm.sh start|stop|status|env" >&2; exit 2; }
case "$cmd" in start|stop|status|env) ;; *) usage ;; esac

if [ "$cmd" = env ]; then echo "export SLURM_CONF=$conf"; exit 0; fi
if [ "$(id -u)" != 0 ]; then
  echo "local-slurm: the daemons run as root; run: sudo $0 $cmd" >&2
  exit 1
fi
export SLURM_CONF="$conf"

alive() { [ -s "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null; }
node_state() { [ -f "$conf" ] && timeout 5 sinfo -h -N -o %T 2>/dev/null | head -1 || true; }

# Stops the daemon whose pid file is $1 (only that pid) and waits for it to exit.
stop_pid() {
  alive "$1" || { rm -f "$1"; return 0; }
  local pid; pid="$(cat "$1")"
  kill "$pid"
  for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
  kill -0 "$pid" 2>/dev/null && kill -9 "$pid"
  rm -f "$1"
}

write_conf() {
  local host node
  host="$(hostname -s)"
  # `slurmd -C` prints this node's line of slurm.conf (CPUs, sockets, cores, threads,
  # RealMemory in MiB); its second line is the uptime. The daemons talk over the loopback
  # address, so the host name need not resolve.
  node="$(slurmd -C | head -1)"
  cat > "$conf.tmp" <<CONF
# Written by scripts/local-slurm.sh: a one-node cluster on $host.
ClusterName=icheat-local
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=6917
SlurmdPort=6918
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$socket
StateSaveLocation=$state/ctld
SlurmdSpoolDir=$state/d
SlurmctldPidFile=$state/slurmctld.pid
SlurmdPidFile=$state/slurmd.pid
SlurmctldLogFile=$state/slurmctld.log
SlurmdLogFile=$state/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/affinity
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
SchedulerType=sched/backfill
# Start a dependent job within a second of its dependency ending (the defaults batch and
# defer scheduling for throughput, about 3 s per dependency level).
SchedulerParameters=batch_sched_delay=0,sched_min_interval=100000
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
ReturnToService=2
MinJobAge=600
SlurmdTimeout=60
$node NodeAddr=127.0.0.1 State=UNKNOWN
PartitionName=farm Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
  if cmp -s "$conf.tmp" "$conf"; then rm "$conf.tmp"; else mv "$conf.tmp" "$conf"; fi
}

start() {
  if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    bash "$here/install-deps.sh" --farm
  fi
  mkdir -p "$state/munge" "$state/ctld" "$state/d"
  chmod 700 "$state" "$state/munge"
  [ -s "$state/munge/munge.key" ] || mungekey --create --keyfile="$state/munge/munge.key"
  chmod 600 "$state/munge/munge.key"
  if ! alive "$state/munge/munged.pid"; then
    munged --force --socket="$socket" --key-file="$state/munge/munge.key" \
      --pid-file="$state/munge/munged.pid" --log-file="$state/munge/munged.log" \
      --seed-file="$state/munge/munged.seed"
  fi
  local before; before="$(cat "$conf" 2>/dev/null || true)"
  write_conf
  if [ "$before" != "$(cat "$conf")" ]; then
    # A new configuration (another host, more memory): restart the Slurm daemons on it.
    stop_pid "$state/slurmd.pid"; stop_pid "$state/slurmctld.pid"
  fi
  alive "$state/slurmctld.pid" || slurmctld -f "$conf"
  alive "$state/slurmd.pid" || slurmd -f "$conf"
  local s=""
  for _ in $(seq 150); do
    s="$(node_state)"
    case "$s" in
      idle*|mixed*|allocated*|completing*) echo "local-slurm: running ($s); $(bash "$0" env)"; return 0 ;;
      down*|drain*) scontrol update nodename="$(hostname -s)" state=resume 2>/dev/null || true ;;
    esac
    sleep 0.2
  done
  echo "local-slurm: the node did not come up (state '$s'); see $state/slurmctld.log and $state/slurmd.log" >&2
  return 1
}

case "$cmd" in
  start) start ;;
  stop)
    stop_pid "$state/slurmd.pid"
    stop_pid "$state/slurmctld.pid"
    if alive "$state/munge/munged.pid"; then munged --stop --socket="$socket" >/dev/null || stop_pid "$state/munge/munged.pid"; fi
    echo "local-slurm: stopped" ;;
  status)
    for d in munge/munged slurmctld slurmd; do
      if alive "$state/$d.pid"; then echo "$(basename $d): running, pid $(cat "$state/$d.pid")"; else echo "$(basename $d): stopped"; fi
    done
    s="$(node_state)"
    echo "node: ${s:-unreachable}"
    case "$s" in idle*|mixed*|allocated*|completing*) bash "$0" env; exit 0 ;; *) exit 1 ;; esac ;;
esac
