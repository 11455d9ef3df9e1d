#!/usr/bin/env bash
# Stop the one-node cluster of tests/slurm/start_cluster.sh: cancel its jobs, then end the daemons it
# started, each by the pid in its $STATE/run/NAME.pid (SIGTERM, after WAIT_S seconds SIGKILL), in the
# reverse order of their start. Only daemons whose $STATE/run/NAME.owner names this owner
# ($GESTURE_SLURM_OWNER, default: this checkout) are stopped, and their jobs cancelled only where it
# owns slurmctld: a cluster another checkout (or a developer) started is left alone; its state folder is kept
# (the munge key, the accounting database), so that a later start reuses it.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"

no_jobs() {
    [[ -z "$(squeue -h -o %A)" ]]
}

stop() {
    local name="$1" pid
    if ! alive "$name"; then
        echo "$name not running"
        return
    fi
    if ! owned "$name"; then
        echo "$name left running: not started by $OWNER"
        return
    fi
    pid="$(cat "$STATE/run/$name.pid")"
    kill -TERM "$pid"
    local deadline=$((SECONDS + WAIT_S))
    while [[ -e /proc/$pid ]] && ((SECONDS <= deadline)); do sleep "$POLL_S"; done
    if [[ -e /proc/$pid ]]; then kill -KILL "$pid"; fi
    rm -f "$STATE/run/$name.pid" "$STATE/run/$name.owner"
    echo "$name stopped (pid $pid)"
}

if alive slurmctld && owned slurmctld && alive slurmd; then
    squeue -h -o %A | xargs -r scancel
    wait_until "the cluster's jobs to end" no_jobs
fi
for ((index = ${#DAEMONS[@]} - 1; index >= 0; index--)); do
    stop "${DAEMONS[index]}"
done
