#!/usr/bin/env bash
# Stop the one-node cluster of tests/slurm/start_cluster.sh: cancel its jobs, then end the daemons it
# started, each by the pid in its $STATE/run/NAME.pid (SIGTERM, after WAIT_S seconds SIGKILL), in the
# reverse order of their start. Processes it did not start are left alone; its state folder is kept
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
    pid="$(cat "$STATE/run/$name.pid")"
    kill -TERM "$pid"
    local deadline=$((SECONDS + WAIT_S))
    while [[ -e /proc/$pid ]] && ((SECONDS <= deadline)); do sleep "$POLL_S"; done
    [[ -e /proc/$pid ]] && kill -KILL "$pid"
    rm -f "$STATE/run/$name.pid"
    echo "$name stopped (pid $pid)"
}

if alive slurmctld && alive slurmd; then
    squeue -h -o %A | xargs -r scancel
    wait_until "the cluster's jobs to end" no_jobs
fi
for ((index = ${#DAEMONS[@]} - 1; index >= 0; index--)); do
    stop "${DAEMONS[index]}"
done
