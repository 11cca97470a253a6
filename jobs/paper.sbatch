#!/bin/bash
# The paper's cases as a SLURM job array: one array task per config, each its own resumable
# sweep (jobs/sweep.sbatch does the work, including the requeue before the time limit).
#
#   cd packbed && mkdir -p results && sbatch jobs/paper.sbatch
#   sbatch --array=3 --time=2-00:00:00 jobs/paper.sbatch      # only the four-fraction bed
#
#SBATCH --job-name=packbed-paper
#SBATCH --array=0-3
#SBATCH --nodes=1
#SBATCH --ntasks-per-node=32
#SBATCH --cpus-per-task=1
#SBATCH --hint=nomultithread
#SBATCH --mem-per-cpu=4G
#SBATCH --time=12:00:00
#SBATCH --signal=B:USR1@600
#SBATCH --requeue
#SBATCH --open-mode=append
#SBATCH --output=packbed-%x-%A_%a.log

CASES=(fig2 fig3 fig4 four-fraction)
NAME=${CASES[$SLURM_ARRAY_TASK_ID]}
cd "$SLURM_SUBMIT_DIR" || exit 1
# exec keeps this shell's process, so SLURM's USR1 reaches sweep.sbatch's trap.
exec bash jobs/sweep.sbatch "jobs/$NAME.yaml" "results/$NAME.h5"
