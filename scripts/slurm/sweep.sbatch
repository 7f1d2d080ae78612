#!/bin/bash
# A crto sweep as a Slurm job array: array task I of N runs shard I/N into
# the shared sweep folder. Near the time limit Slurm sends SIGTERM to this
# script (--signal=B:TERM@120); the sweep then stops its runs after their
# rollouts, and the task puts itself back in the queue, where it resumes
# the stopped runs and skips the completed ones.
#
#   sbatch --array=1-8 scripts/slurm/sweep.sbatch workflows/experiments/fig4.toml \
#       --set llm.base_url='"http://llm-node:8080/v1"'
#
# The arguments after the experiment file go to `crto sweep`.
#SBATCH --job-name=crto-sweep
#SBATCH --cpus-per-task=4
#SBATCH --time=12:00:00
#SBATCH --signal=B:TERM@120
#SBATCH --requeue
#SBATCH --output=slurm-%A_%a.out
set -u
experiment=$1
shift
crto=${CRTO:-crto}

"$crto" sweep "$experiment" \
    --shard "$SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT" \
    --set run.threads="${SLURM_CPUS_PER_TASK:-1}" \
    "$@" &
sweep=$!
# bash runs a trap only between commands, so the sweep runs in the
# background and the script waits for it.
stopped=""
trap 'stopped=1; kill -TERM "$sweep" 2>/dev/null' TERM
wait "$sweep"
status=$?
if [ -n "$stopped" ]; then
    # The signal interrupted the wait, not the sweep: wait for its end.
    wait "$sweep"
    status=$?
fi
if [ -n "$stopped" ] && [ "$status" -eq 143 ]; then
    echo "crto-sweep: stopped by SIGTERM; requeueing task $SLURM_ARRAY_TASK_ID" >&2
    scontrol requeue "${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}"
fi
exit "$status"
