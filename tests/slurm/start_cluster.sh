#!/usr/bin/env bash
# Start a one-node SLURM cluster on this machine, for the tests of tests/test_slurm*.py and for trying
# `hydra/launcher=slurm` without a cluster (docs/cluster.md):
#   tests/slurm/start_cluster.sh            # installs what is missing (as root, with apt), starts
#   export SLURM_CONF=/tmp/gesture-slurm/etc/slurm.conf   # what sbatch, squeue, ... then read
#   tests/slurm/stop_cluster.sh             # ends the daemons this script started
# Everything lives in $GESTURE_SLURM_DIR (default /tmp/gesture-slurm): the munge key and socket, a
# MariaDB for the accounting that sacct (and so submitit) reads, slurmdbd, slurmctld and slurmd, their
# configs, pid files, spool and logs. The node has this machine's real CPUs and memory (`slurmd -C`).
# Partitions: `cpu` (the default) and `urgent`, whose jobs preempt those of `cpu` (partition
# priority): a preempted job gets SIGTERM, GRACE_S seconds later SIGKILL, and is requeued.
# Daemons run directly (no systemd). A second start finds them running and says so. Each daemon this
# start started gets $STATE/run/NAME.owner, naming $GESTURE_SLURM_OWNER (default: this checkout);
# stop_cluster.sh ends only the daemons its owner started.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
GRACE_S=30
# How long a job step's credential lives, which is also how long a requeued job waits before it may
# start again (Slurm's default: 120 s).
CRED_EXPIRE_S=10
MUNGE_SOCKET=/run/munge/munge.socket.2
# Memory a job gets per CPU when it asks for none (MB).
DEFAULT_MEM_PER_CPU_MB=1024
PACKAGES=(munge slurmctld slurmd slurm-client slurmdbd mariadb-server)
PROGRAMS=(munged slurmctld slurmd sbatch slurmdbd mariadbd)

install_missing() {
    local missing=()
    for program in "${PROGRAMS[@]}"; do
        command -v "$program" >/dev/null ||
            missing+=("$program")
    done
    if ((${#missing[@]} == 0)); then return; fi
    if [[ $EUID -ne 0 ]] || ! command -v apt-get >/dev/null; then
        echo "error: ${missing[*]} not installed, and installing needs root and apt-get (apt-get install ${PACKAGES[*]})" >&2
        exit 2
    fi
    echo "installing ${PACKAGES[*]} (for ${missing[*]})"
    # A policy-rc.d that refuses keeps the packages from starting their own daemons on install.
    local policy=/usr/sbin/policy-rc.d made_policy=0
    if [[ ! -e $policy ]]; then
        printf '#!/bin/sh\nexit 101\n' >"$policy" && chmod +x "$policy" && made_policy=1
    fi
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${PACKAGES[@]}" >/dev/null
    if ((made_policy)); then rm -f "$policy"; fi
}

# start NAME COMMAND...: run COMMAND (it writes $STATE/run/NAME.pid) unless NAME is running.
start() {
    local name="$1"
    shift
    if alive "$name"; then
        echo "$name already running (pid $(cat "$STATE/run/$name.pid"))"
        return
    fi
    STARTED+=("$name")
    "$@"
    wait_until "$name to write its pid file" alive "$name"
    # The owner file: the stop of this same owner (only) ends it.
    echo "$OWNER" >"$STATE/run/$name.owner"
    echo "$name started (pid $(cat "$STATE/run/$name.pid"))"
}

write_munge_key() {
    if [[ -s $STATE/munge/munge.key ]]; then return; fi
    mungekey --create --keyfile="$STATE/munge/munge.key" 2>/dev/null ||
        dd if=/dev/urandom of="$STATE/munge/munge.key" bs=1024 count=1 status=none
    chmod 0400 "$STATE/munge/munge.key"
}

# Slurm's clients talk to munged at its default socket (slurmdbd's ignore AuthInfo=socket=), so that
# is where ours listens; a munged already answering there (the machine's own) is used instead.
start_munged() {
    mkdir -p "$(dirname "$MUNGE_SOCKET")"
    munged --force --key-file="$STATE/munge/munge.key" --socket="$MUNGE_SOCKET" \
        --pid-file="$STATE/run/munged.pid" --log-file="$STATE/log/munged.log" --seed-file="$STATE/munge/seed"
}

munge_answers() {
    munge -n -S "$MUNGE_SOCKET" | unmunge -S "$MUNGE_SOCKET"
}

start_mariadbd() {
    if [[ ! -d $STATE/mariadb/data/mysql ]]; then
        mariadb-install-db --no-defaults --user=root --datadir="$STATE/mariadb/data" \
            --auth-root-authentication-method=socket --skip-test-db >"$STATE/log/mariadb-install.log" 2>&1
    fi
    setsid mariadbd --no-defaults --user=root --datadir="$STATE/mariadb/data" --skip-name-resolve \
        --bind-address=127.0.0.1 --port="$MARIADB_PORT" --socket="$STATE/mariadb/mariadb.sock" \
        --pid-file="$STATE/run/mariadbd.pid" --log-error="$STATE/log/mariadbd.log" </dev/null >/dev/null 2>&1 &
    wait_until "mariadbd to accept connections" mariadb --no-defaults -S "$STATE/mariadb/mariadb.sock" -e "select 1"
    mariadb --no-defaults -S "$STATE/mariadb/mariadb.sock" -e "
        CREATE USER IF NOT EXISTS 'slurm'@'127.0.0.1' IDENTIFIED BY 'slurm';
        GRANT ALL ON slurm_acct_db.* TO 'slurm'@'127.0.0.1';"
}

write_configs() {
    local node cpus memory
    node="$(hostname -s)"
    # `slurmd -C`: this machine's CPUs, boards, sockets, cores, threads and RealMemory (MB).
    cpus="$(slurmd -C | head -1 | sed -e 's/^NodeName=[^ ]* //')"
    memory="$(sed -n 's/.*RealMemory=\([0-9]*\).*/\1/p' <<<"$cpus")"
    cat >"$STATE/etc/slurm.conf" <<EOF
# Written by tests/slurm/start_cluster.sh: a one-node cluster on $node ($cpus).
ClusterName=$CLUSTER_NAME
SlurmctldHost=$node(127.0.0.1)
SlurmctldPort=$SLURMCTLD_PORT
SlurmdPort=$SLURMD_PORT
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=cred_expire=$CRED_EXPIRE_S
StateSaveLocation=$STATE/spool/ctld
SlurmdSpoolDir=$STATE/spool/d
SlurmctldPidFile=$STATE/run/slurmctld.pid
SlurmdPidFile=$STATE/run/slurmd.pid
SlurmctldLogFile=$STATE/log/slurmctld.log
SlurmdLogFile=$STATE/log/slurmd.log
# No cgroups (a container without systemd): processes are tracked through /proc.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=none
ReturnToService=2
SchedulerType=sched/backfill
# Scheduling passes every few seconds (defaults: 60 s, backfill 30 s), so that a requeued job starts soon.
SchedulerParameters=sched_interval=2,bf_interval=2
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
DefMemPerCPU=$DEFAULT_MEM_PER_CPU_MB
AccountingStorageType=accounting_storage/slurmdbd
AccountingStorageHost=localhost
AccountingStoragePort=$SLURMDBD_PORT
JobAcctGatherType=jobacct_gather/none
PreemptType=preempt/partition_prio
PreemptMode=REQUEUE
# A job asking for more than a partition or its nodes have (CPUs, nodes, memory) is refused at sbatch,
# not left pending forever.
EnforcePartLimits=ALL
NodeName=$node NodeAddr=127.0.0.1 $cpus State=UNKNOWN
PartitionName=cpu Nodes=$node Default=YES MaxTime=INFINITE State=UP PriorityTier=1 PreemptMode=REQUEUE GraceTime=$GRACE_S
PartitionName=urgent Nodes=$node MaxTime=INFINITE State=UP PriorityTier=2 PreemptMode=OFF
EOF
    sed -i "/^NodeName/s/ UpTime=[^ ]*//; /^# Written/s/ UpTime=[^ )]*//" "$STATE/etc/slurm.conf"
    cat >"$STATE/etc/slurmdbd.conf" <<EOF
AuthType=auth/munge
DbdHost=localhost
DbdPort=$SLURMDBD_PORT
SlurmUser=root
PidFile=$STATE/run/slurmdbd.pid
LogFile=$STATE/log/slurmdbd.log
StorageType=accounting_storage/mysql
StorageHost=127.0.0.1
StoragePort=$MARIADB_PORT
StorageUser=slurm
StoragePass=slurm
StorageLoc=slurm_acct_db
EOF
    chmod 0600 "$STATE/etc/slurmdbd.conf"
    echo "node $node: $cpus (RealMemory $memory MB)"
}

register_cluster() {
    sacctmgr -n -P list cluster format=cluster | grep -qx "$CLUSTER_NAME" ||
        sacctmgr -i add cluster "$CLUSTER_NAME" >/dev/null
}

node_idle() {
    sinfo -h -N -o %t | grep -qE '^(idle|mix|alloc)'
}

install_missing
mkdir -p "$STATE"/{etc,run,log,munge,mariadb,spool/ctld,spool/d}
chmod 0700 "$STATE/munge"
STARTED=()
write_munge_key
alive slurmctld || write_configs
if ! alive munged && munge_answers >/dev/null 2>&1; then
    echo "a munged not started here answers at $MUNGE_SOCKET: using it"
else
    start munged start_munged
fi
start mariadbd start_mariadbd
start slurmdbd slurmdbd
wait_until "slurmdbd to answer" sacctmgr -n list cluster
register_cluster
start slurmctld slurmctld -f "$SLURM_CONF"
start slurmd slurmd -f "$SLURM_CONF" -N "$(hostname -s)"
wait_until "the node to be up in sinfo" node_idle
if ((${#STARTED[@]} == 0)); then
    echo "the cluster is already running: nothing started (stop it with tests/slurm/stop_cluster.sh)"
fi
sinfo
echo "export SLURM_CONF=$SLURM_CONF"
