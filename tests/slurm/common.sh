# Settings shared by start_cluster.sh and stop_cluster.sh (sourced, not run): where the one-node
# cluster keeps its state, the ports its daemons listen on, and how long a start or stop may take.
STATE="${GESTURE_SLURM_DIR:-/tmp/gesture-slurm}"
CLUSTER_NAME=gesture
SLURMCTLD_PORT="${GESTURE_SLURMCTLD_PORT:-6817}"
SLURMD_PORT="${GESTURE_SLURMD_PORT:-6818}"
SLURMDBD_PORT="${GESTURE_SLURMDBD_PORT:-6819}"
MARIADB_PORT="${GESTURE_MARIADB_PORT:-3307}"
# Seconds a daemon may take to come up or to go after SIGTERM (then SIGKILL), and between polls.
WAIT_S=60
POLL_S=0.5
# The daemons in the order they start (they stop in the reverse order); each has $STATE/run/NAME.pid.
DAEMONS=(munged mariadbd slurmdbd slurmctld slurmd)
export SLURM_CONF="$STATE/etc/slurm.conf"

PATH="$PATH:/usr/sbin"
# Who starts and stops: a stop ends only the daemons the start of the same owner started.
OWNER="${GESTURE_SLURM_OWNER:-$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd -P)}"

# owned NAME: whether this owner's start started NAME ($STATE/run/NAME.owner).
owned() {
    [[ "$(cat "$STATE/run/$1.owner" 2>/dev/null)" == "$OWNER" ]]
}

# alive NAME: whether $STATE/run/NAME.pid names a live process running the program NAME (Debian's
# slurmctld is a link to slurmctld-wlm: links are followed).
alive() {
    local pid_file="$STATE/run/$1.pid" pid
    [[ -s "$pid_file" ]] || return 1
    pid="$(tr -dc 0-9 <"$pid_file")"
    [[ -n "$pid" && -e "/proc/$pid" ]] || return 1
    [[ "$(readlink -f "/proc/$pid/exe" 2>/dev/null)" == "$(readlink -f "$(command -v "$1")")" ]]
}

# wait_until DESCRIPTION COMMAND...: poll COMMAND until it succeeds; after WAIT_S, exit 1 naming it.
wait_until() {
    local description="$1" deadline=$((SECONDS + WAIT_S))
    shift
    until "$@" >/dev/null 2>&1; do
        if ((SECONDS > deadline)); then
            echo "error: $description did not happen within ${WAIT_S} s (logs: $STATE/log/)" >&2
            exit 1
        fi
        sleep "$POLL_S"
    done
}
