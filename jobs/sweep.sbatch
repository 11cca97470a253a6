#!/bin/bash
# A packbed sweep on a SLURM cluster: one MPI rank per core, stopped cleanly before the time
# limit and requeued to resume until every packing is done.
#
#   cd packbed && sbatch jobs/sweep.sbatch jobs/fig3.yaml             # writes fig3.h5 here
#   sbatch --nodes=4 --time=2-00:00:00 jobs/sweep.sbatch my.yaml results/my.h5
#
# SLURM sends SIGUSR1 to this script 10 minutes before the time limit (--signal=B:USR1@600);
# the script touches the stop file OUT.h5.stop, which rank 0 of the sweep checks every second
# (a file, not a signal passed on: it cannot be lost while Python or MPI is still starting);
# the ranks finish the packings in hand, save them and exit with status 75; the script then
# requeues the job, and the next run picks up where this one stopped (--resume is always given:
# it starts afresh when there is nothing to resume). SIGTERM (scancel, or the time limit itself)
# reaches every rank from SLURM directly, so the script does not pass it on; it only touches the
# stop file too, and does not requeue: a cancelled job stays cancelled. Every finished packing
# is on disk at once (OUT.h5.partial/), so even a node failure loses only the packings in hand.
# Size the signal margin to the longest packing of the sweep (--dry-run); see docs/cluster.md.
#
#SBATCH --job-name=packbed
#SBATCH --nodes=1
#SBATCH --ntasks-per-node=32
#SBATCH --cpus-per-task=1
#SBATCH --hint=nomultithread
#SBATCH --mem-per-cpu=4G
#SBATCH --time=24:00:00
#SBATCH --signal=B:USR1@600
#SBATCH --requeue
#SBATCH --open-mode=append
#SBATCH --output=packbed-%x-%j.log

set -uo pipefail

CONFIG=${1:?usage: sbatch jobs/sweep.sbatch CONFIG.yaml [OUT.h5]}
OUT=${2:-$(basename "${CONFIG%.*}").h5}
MAX_RESTARTS=${PACKBED_MAX_RESTARTS:-50}
STOP_FILE=$OUT.stop
rm -f "$STOP_FILE"
# The traps first: SLURM may signal early (it checks the signal times only every few seconds).
requeue=0
stop_sweep() {
    echo "$(date -Is) $1 received: asking the sweep to stop after the packings in hand"
    touch "$STOP_FILE"
}
trap 'requeue=1; stop_sweep USR1' USR1
trap 'stop_sweep TERM' TERM

# One thread per rank: the ranks are the parallelism.
export NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1

# The environment packbed is installed in (adapt to the cluster), e.g.
#   module load python/3.11
#   source "$HOME/venvs/packbed/bin/activate"

# mpiexec of the mpich wheel starts its ranks through SLURM itself; with an mpi4py built on the
# cluster's MPI use srun instead: PACKBED_LAUNCHER=srun sbatch jobs/sweep.sbatch ...
if [ "${PACKBED_LAUNCHER:-mpiexec}" = srun ]; then
    LAUNCH=(srun --mpi="${PACKBED_SRUN_MPI:-pmix}" --cpu-bind=cores --kill-on-bad-exit=1)
else
    LAUNCH=(mpiexec -n "$SLURM_NTASKS")
fi

echo "$(date -Is) job $SLURM_JOB_ID (restart ${SLURM_RESTART_COUNT:-0}): $SLURM_NTASKS ranks on" \
     "$SLURM_JOB_NUM_NODES node(s): $CONFIG -> $OUT"

"${LAUNCH[@]}" python -m packbed.sweep "$CONFIG" -o "$OUT" --resume --stop-file "$STOP_FILE" &
pid=$!
# A trapped signal interrupts `wait`; wait again until the sweep has really ended.
while :; do
    wait "$pid"
    rc=$?
    kill -0 "$pid" 2>/dev/null || break
done

rm -f "$STOP_FILE"
if [ "$rc" -eq 75 ] && [ "$requeue" -eq 1 ]; then
    if [ "${SLURM_RESTART_COUNT:-0}" -ge "$MAX_RESTARTS" ]; then
        echo "$(date -Is) stopped, and already requeued $MAX_RESTARTS times: not requeueing"
    else
        echo "$(date -Is) stopped before the time limit: requeueing job $SLURM_JOB_ID to resume"
        scontrol requeue "$SLURM_JOB_ID"
    fi
fi
echo "$(date -Is) sweep exited with status $rc"
exit "$rc"
