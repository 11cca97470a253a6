#!/usr/bin/env bash
# A one-node SLURM on this machine, for testing the job scripts under SLURM itself.
#
#   scripts/slurm_cluster.sh start    # install (apt) if missing, start munged, slurmctld, slurmd
#   scripts/slurm_cluster.sh status   # exit 0 when the node answers and is usable
#   scripts/slurm_cluster.sh stop     # stop the daemons this script started
#
# Needs root (daemons, apt-get, /etc/slurm/slurm.conf). Idempotent: `start` on a running cluster
# only checks it. State, spool, logs and pid files live in $PACKBED_SLURM_DIR (default
# /tmp/packbed-slurm); slurm.conf is written to /etc/slurm/slurm.conf (where every SLURM command
# looks for it) and only replaced when this script wrote it. One deliberate difference from a
# production cluster: AuthInfo=cred_expire=10, so a requeued job is eligible to start again after
# about 10 s instead of SLURM's default 120 s (the time-limit tests requeue several times).
set -euo pipefail

DIR=${PACKBED_SLURM_DIR:-/tmp/packbed-slurm}
CONF=/etc/slurm/slurm.conf
MARK="# written by packbed scripts/slurm_cluster.sh"
HOST=$(hostname -s)
CPUS=$(nproc)

die() { echo "slurm_cluster.sh: $*" >&2; exit 1; }

running() {  # running NAME: the daemon whose pid file is $DIR/NAME.pid is alive
    [ -s "$DIR/$1.pid" ] && kill -0 "$(cat "$DIR/$1.pid")" 2>/dev/null
}

install_packages() {
    if command -v slurmctld >/dev/null && command -v slurmd >/dev/null \
            && command -v munged >/dev/null; then
        return
    fi
    command -v apt-get >/dev/null || die "slurm-wlm and munge are missing and there is no apt-get"
    echo "installing slurm-wlm and munge with apt-get"
    export DEBIAN_FRONTEND=noninteractive
    apt-get install -y -q slurm-wlm munge >"$DIR/apt.log" 2>&1 \
        || { apt-get update -q >>"$DIR/apt.log" 2>&1 \
             && apt-get install -y -q slurm-wlm munge >>"$DIR/apt.log" 2>&1; } \
        || die "apt-get install slurm-wlm munge failed: see $DIR/apt.log"
}

start_munge() {
    if [ ! -s /etc/munge/munge.key ]; then
        dd if=/dev/urandom bs=1 count=1024 of=/etc/munge/munge.key status=none
    fi
    chown munge:munge /etc/munge/munge.key && chmod 400 /etc/munge/munge.key
    if ! munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
        mkdir -p /run/munge && chown munge:munge /run/munge
        su -s /bin/sh munge -c "munged --force" \
            || die "munged did not start (see /var/log/munge/munged.log)"
        for _ in $(seq 50); do
            munge -n 2>/dev/null | unmunge >/dev/null 2>&1 && return
            sleep 0.1
        done
        die "munge does not answer after starting munged"
    fi
}

write_conf() {
    if [ -e "$CONF" ] && ! grep -qx "$MARK" "$CONF"; then
        die "$CONF exists and was not written by this script: not touching it"
    fi
    mkdir -p /etc/slurm "$DIR/state" "$DIR/spool"
    local memory
    memory=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 - 512 ))
    cat >"$CONF.tmp" <<EOF
$MARK
ClusterName=packbed
SlurmctldHost=$HOST
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=cred_expire=10
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
StateSaveLocation=$DIR/state
SlurmdSpoolDir=$DIR/spool
SlurmctldPidFile=$DIR/slurmctld.pid
SlurmdPidFile=$DIR/slurmd.pid
SlurmctldLogFile=$DIR/slurmctld.log
SlurmdLogFile=$DIR/slurmd.log
ReturnToService=2
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
KillWait=10
NodeName=$HOST CPUs=$CPUS RealMemory=$memory State=UNKNOWN
PartitionName=debug Nodes=$HOST Default=YES MaxTime=INFINITE OverSubscribe=NO State=UP
EOF
    mv "$CONF.tmp" "$CONF"
}

node_ready() {
    sinfo -h -n "$HOST" -o %t 2>/dev/null | grep -Eq '^(idle|mix|alloc)'
}

start() {
    [ "$(id -u)" -eq 0 ] || die "needs root (daemons, apt-get, $CONF)"
    mkdir -p "$DIR"
    # slurmd finds slurmctld by this name: make it resolve on machines (containers) where not.
    getent hosts "$HOST" >/dev/null || echo "127.0.0.1 $HOST" >>/etc/hosts
    install_packages
    start_munge
    write_conf
    running slurmctld || slurmctld || die "slurmctld did not start: see $DIR/slurmctld.log"
    running slurmd || slurmd || die "slurmd did not start: see $DIR/slurmd.log"
    for _ in $(seq 100); do
        if node_ready; then
            echo "SLURM up: node $HOST, $CPUS CPUs; logs in $DIR"
            return
        fi
        sleep 0.2
    done
    die "node $HOST not idle after 20 s: see $DIR/slurmctld.log and $DIR/slurmd.log"
}

stop() {
    local name pid
    for name in slurmd slurmctld; do
        if running "$name"; then
            pid=$(cat "$DIR/$name.pid")
            kill "$pid"
            for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
        fi
    done
    echo "SLURM stopped (munged left running; logs in $DIR)"
}

status() {
    running slurmctld || { echo "slurmctld not running"; return 1; }
    running slurmd || { echo "slurmd not running"; return 1; }
    node_ready || { echo "node $HOST not usable:"; sinfo -N; return 1; }
    sinfo -N
}

case "${1:-}" in
    start) start ;;
    stop) stop ;;
    status) status ;;
    *) echo "usage: $0 start|stop|status" >&2; exit 2 ;;
esac
