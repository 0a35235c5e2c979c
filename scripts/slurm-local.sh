#!/usr/bin/env bash
# A one-node Slurm on localhost for trying and testing `jamflow slurm` (README, "Running on a
# cluster"; tests/slurm.rs), without systemd.
#
#   scripts/slurm-local.sh start    install slurm-wlm and munge if missing (apt-get, as root),
#                                   start munged, slurmctld and slurmd; prints `export SLURM_CONF=...`
#   scripts/slurm-local.sh stop     cancel its jobs, end only the daemons it started (pid files)
#   scripts/slurm-local.sh status   which of its daemons run, and the node's state
#   scripts/slurm-local.sh env      print `export SLURM_CONF=...` for sbatch, squeue, scontrol
#
# Everything lives in $JAMFLOW_SLURM_DIR (default /tmp/jamflow-slurm): slurm.conf, the pid files
# of what this script started, logs, the controller's state and slurmd's spool. The node offers
# $JAMFLOW_SLURM_CPUS cores (default: 2, or fewer if the machine has fewer), so jobs never
# oversubscribe a small machine. The daemons listen on ports 16817/16818, not Slurm's defaults,
# so they do not collide with a site's Slurm. `start` on a running cluster only checks it.
# munged uses the standard socket /run/munge/munge.socket.2; a munged already answering there is
# used as it is and left running by `stop`.
set -euo pipefail
# The daemons, runuser and mungekey live in /usr/sbin, which a non-login PATH may lack.
export PATH=$PATH:/usr/sbin:/sbin

dir=${JAMFLOW_SLURM_DIR:-/tmp/jamflow-slurm}
conf=$dir/slurm.conf
munge_socket=/run/munge/munge.socket.2
ctld_port=16817
slurmd_port=16818

die() { echo "slurm-local: $*" >&2; exit 1; }
say() { echo "slurm-local: $*" >&2; }

# The pid in pid file $1 if that process is alive and is the program $2 (a pid that was reused
# by another program does not count).
live_pid() {
  local pid
  [ -s "$1" ] || return 1
  pid=$(tr -dc 0-9 < "$1")
  [ -n "$pid" ] && [ -r "/proc/$pid/comm" ] && [ "$(cat "/proc/$pid/comm")" = "$2" ] && echo "$pid"
}

# Wait up to $1 seconds for the command "${@:2}" to succeed.
wait_for() {
  local t=$1; shift
  for _ in $(seq $((t * 4))); do
    "$@" > /dev/null 2>&1 && return 0
    sleep 0.25
  done
  return 1
}

# The last lines of each log, for a failure message.
show_logs() {
  local f
  for f in "$@"; do
    [ -f "$f" ] && { echo "--- last lines of $f" >&2; tail -n 15 "$f" >&2; }
  done
  return 0
}

install_packages() {
  local missing=()
  for p in munged mungekey slurmctld slurmd sbatch squeue scontrol; do
    command -v "$p" > /dev/null 2>&1 || missing+=("$p")
  done
  [ ${#missing[@]} -eq 0 ] && return 0
  [ "$(id -u)" = 0 ] || die "missing ${missing[*]}; install the Debian packages slurm-wlm and munge (as root: apt-get install slurm-wlm munge) or run this script as root"
  command -v apt-get > /dev/null || die "missing ${missing[*]} and no apt-get to install slurm-wlm and munge with"
  say "installing slurm-wlm and munge (missing: ${missing[*]})"
  # Package scripts must not start the daemons through an init system: this script starts
  # them itself. policy-rc.d exit code 101 = "action forbidden" (invoke-rc.d's contract).
  local policy=/usr/sbin/policy-rc.d own_policy=0
  if [ ! -e "$policy" ]; then
    printf '#!/bin/sh\nexit 101\n' > "$policy" && chmod 755 "$policy" && own_policy=1
  fi
  local rc=0
  { DEBIAN_FRONTEND=noninteractive apt-get update -qq &&
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends slurm-wlm munge; } > "$dir/apt.log" 2>&1 || rc=$?
  [ "$own_policy" = 1 ] && rm -f "$policy"
  [ "$rc" = 0 ] || { show_logs "$dir/apt.log"; die "apt-get failed (exit $rc); its output is in $dir/apt.log"; }
}

munge_works() { munge -n -S "$munge_socket" | unmunge -S "$munge_socket"; }

start_munge() {
  if munge_works > /dev/null 2>&1; then
    live_pid "$dir/munged.pid" munged > /dev/null || say "using the munged already running on $munge_socket (not started here, so stop leaves it)"
    return 0
  fi
  id munge > /dev/null 2>&1 || die "no user munge (the munge package creates it)"
  local key=/etc/munge/munge.key
  if [ ! -s "$key" ]; then
    mkdir -p /etc/munge
    mungekey --create --keyfile="$key"
  fi
  # munged refuses keys and directories that others could read or write.
  chown munge:munge /etc/munge "$key"
  chmod 0700 /etc/munge
  chmod 0400 "$key"
  mkdir -p /run/munge /var/lib/munge /var/log/munge
  chown munge:munge /run/munge /var/lib/munge /var/log/munge
  chmod 0755 /run/munge
  rm -f /run/munge/munged.pid
  runuser -u munge -- /usr/sbin/munged --socket="$munge_socket" --pid-file=/run/munge/munged.pid 9>&- < /dev/null > "$dir/log/munged.stderr" 2>&1 \
    || { show_logs "$dir/log/munged.stderr" /var/log/munge/munged.log; die "munged did not start"; }
  wait_for 10 munge_works || { show_logs /var/log/munge/munged.log; die "munged started but $munge_socket does not answer"; }
  cp /run/munge/munged.pid "$dir/munged.pid"
}

# slurm.conf of the one node: the settings a daemon without systemd, cgroups or a database needs.
write_conf() {
  local host cpus
  host=$(hostname -s)
  cpus=${JAMFLOW_SLURM_CPUS:-$(( $(nproc) < 2 ? $(nproc) : 2 ))}
  mkdir -p "$dir/state" "$dir/spool" "$dir/log"
  cat > "$conf" <<EOF
# Written by scripts/slurm-local.sh: a one-node cluster on localhost.
ClusterName=jamflow-local
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$munge_socket
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
# No cgroups, no accounting daemon, no mail on this machine.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MailProg=/bin/true
MpiDefault=none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
# A job whose afterok upstream failed ends (DependencyNeverSatisfied) instead of pending forever;
# jobs start as soon as they are eligible.
DependencyParameters=kill_invalid_depend
SchedulerParameters=batch_sched_delay=0,bf_interval=1
# Finished jobs stay visible to squeue and scontrol for an hour (there is no accounting).
MinJobAge=3600
ReturnToService=2
# The node is what this file says (fewer cores than the machine has), not what slurmd detects.
SlurmdParameters=config_overrides
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus State=UNKNOWN
PartitionName=local Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
}

node_idle() { sinfo -h -N -o '%t' | grep -qx 'idle\|mix\|alloc'; }

start() {
  mkdir -p "$dir"
  # One start or stop at a time (tests may start the cluster from several processes). The
  # daemons are started with this descriptor closed, or they would hold the lock for ever.
  exec 9> "$dir/lock"
  flock 9
  export SLURM_CONF=$conf
  if live_pid "$dir/slurmctld.pid" slurmctld > /dev/null && live_pid "$dir/slurmd.pid" slurmd > /dev/null && munge_works > /dev/null 2>&1 && node_idle; then
    say "already running ($dir)"
    echo "export SLURM_CONF=$conf"
    return 0
  fi
  [ "$(id -u)" = 0 ] || die "start needs root: it installs packages, starts munged as user munge and the Slurm daemons as root"
  # A half-started or stale cluster: end what this script started and begin afresh (old jobs
  # point at directories that no longer exist).
  stop_daemons
  local port
  for port in $ctld_port $slurmd_port; do
    if (exec 3<> "/dev/tcp/127.0.0.1/$port") 2> /dev/null; then
      die "port $port on 127.0.0.1 is in use, by a Slurm of another JAMFLOW_SLURM_DIR or another program; stop that first"
    fi
  done
  mkdir -p "$dir/log"
  install_packages
  start_munge
  rm -rf "$dir/state" "$dir/spool"
  write_conf
  local t0=$SECONDS
  /usr/sbin/slurmctld -f "$conf" 9>&- < /dev/null > "$dir/log/slurmctld.stderr" 2>&1 || { show_logs "$dir/log/slurmctld.stderr" "$dir/log/slurmctld.log"; die "slurmctld did not start"; }
  wait_for 30 scontrol ping || { show_logs "$dir/log/slurmctld.log"; die "slurmctld does not answer scontrol ping after 30 s"; }
  /usr/sbin/slurmd -f "$conf" 9>&- < /dev/null > "$dir/log/slurmd.stderr" 2>&1 || { show_logs "$dir/log/slurmd.stderr" "$dir/log/slurmd.log"; die "slurmd did not start"; }
  wait_for 30 node_idle || { sinfo -N -l >&2 || true; show_logs "$dir/log/slurmctld.log" "$dir/log/slurmd.log"; die "the node is not idle 30 s after slurmd started"; }
  say "one-node Slurm up in $((SECONDS - t0)) s: $(sinfo -h -N -o '%N %c CPUs, %t'); logs in $dir/log"
  echo "export SLURM_CONF=$conf"
}

# End the daemons whose pid files this script's directory holds: TERM to all at once (each
# takes a second or two to shut down), then KILL to any still there after 15 s.
stop_daemons() {
  local name pid pids=()
  for name in slurmd slurmctld munged; do
    if pid=$(live_pid "$dir/$name.pid" "$name"); then
      kill -TERM "$pid" 2> /dev/null || true
      pids+=("$name:$pid")
    fi
    rm -f "$dir/$name.pid"
  done
  for np in "${pids[@]}"; do
    name=${np%%:*} pid=${np#*:}
    if ! wait_for 15 sh -c "! kill -0 $pid"; then
      say "$name ($pid) ignored TERM for 15 s: killing it"
      kill -KILL "$pid" 2> /dev/null || true
    fi
    say "stopped $name ($pid)"
  done
}

stop() {
  [ -d "$dir" ] || { say "nothing to stop ($dir does not exist)"; return 0; }
  exec 9> "$dir/lock"
  flock 9
  export SLURM_CONF=$conf
  if live_pid "$dir/slurmctld.pid" slurmctld > /dev/null; then
    # Running jobs would outlive slurmd (their slurmstepd): cancel them first.
    local jobs
    jobs=$(squeue -h -o %A 2> /dev/null | tr '\n' ' ')
    if [ -n "${jobs// /}" ]; then
      say "cancelling jobs $jobs"
      # shellcheck disable=SC2086
      scancel $jobs || true
      wait_for 15 sh -c '[ -z "$(squeue -h -t running,completing -o %A)" ]' || say "jobs still running after 15 s"
    fi
  fi
  stop_daemons
}

status() {
  export SLURM_CONF=$conf
  local name pid
  for name in munged slurmctld slurmd; do
    if pid=$(live_pid "$dir/$name.pid" "$name"); then echo "$name: running ($pid)"; else echo "$name: not started here"; fi
  done
  munge_works > /dev/null 2>&1 && echo "munge: answers on $munge_socket" || echo "munge: no answer on $munge_socket"
  sinfo -h -N -o 'node: %N %c CPUs, %t' 2> /dev/null || echo "node: no controller answers ($conf)"
}

case "${1:-}" in
  start) start ;;
  stop) stop ;;
  status) status ;;
  env) echo "export SLURM_CONF=$conf" ;;
  *) die "usage: $0 start|stop|status|env" ;;
esac
