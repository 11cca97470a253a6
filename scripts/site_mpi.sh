#!/usr/bin/env bash
# The site-MPI install of docs/cluster.md, section 1, reproduced on this machine and checked:
# Debian's MPICH from apt stands in for the cluster's MPI, mpi4py is compiled against it in a
# separate venv (the global environment keeps the mpich wheel), packbed is installed without the
# wheel, and a small sweep runs under the one-node SLURM of scripts/slurm_cluster.sh, launched by
# srun --mpi=pmi2; its results file must equal that of the wheel's plain mpiexec.
#
#   scripts/site_mpi.sh [VENV]     # as root; default VENV /tmp/packbed-site-venv
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
VENV=${1:-/tmp/packbed-site-venv}
WORK=$(mktemp -d)
PYTHON=${PYTHON:-python}

if ! command -v mpicc.mpich >/dev/null; then
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q mpich libmpich-dev >/dev/null
fi
started=$(date +%s)
"$PYTHON" -m venv "$VENV"
# The numerical stack at the versions of the global environment, so the results can be compared.
"$PYTHON" -m pip freeze | grep -iE '^(numpy|numba|llvmlite|h5py|pyyaml)==' >"$WORK/pins.txt"
"$VENV/bin/pip" install -q -r "$WORK/pins.txt"
MPICC=$(command -v mpicc.mpich) "$VENV/bin/pip" install -q --no-binary mpi4py mpi4py
"$VENV/bin/pip" install -q --no-deps -e "$ROOT"
echo "venv built in $(( $(date +%s) - started )) s"
if "$VENV/bin/pip" show mpich >/dev/null 2>&1; then
    echo "the mpich wheel is in $VENV: it would shadow the site MPI" >&2; exit 1
fi
library=$("$VENV/bin/python" -c "from mpi4py import MPI; print(MPI.Get_library_version())")
echo "$library" | head -2
echo "$library" | grep -q "MPICH Version:.*4\.0" \
    || { echo "mpi4py does not use Debian's MPICH 4.0" >&2; exit 1; }

cat >"$WORK/site.yaml" <<'EOF'
name: site
replicas: 10
sizes: {radii: [0.04]}
adhesion: {K: [0.0, 0.5]}
analysis: {n_points: 31}
EOF
PYTHONPATH=$ROOT mpiexec -n 2 "$PYTHON" -m packbed.sweep "$WORK/site.yaml" -o "$WORK/wheel.h5" -q
bash "$ROOT/scripts/slurm_cluster.sh" start
# Two ranks started by srun through PMI2 find each other in the site MPI:
env -u PYTHONPATH srun -n 2 --mpi=pmi2 "$VENV/bin/python" -c "from mpi4py import MPI; \
c = MPI.COMM_WORLD; print(f'rank {c.rank} of {c.size}:', MPI.Get_library_version().split(chr(10))[0])"
# The job sees only the venv: its python first on PATH, no PYTHONPATH into the global packages.
job=$(cd "$WORK" && env -u PYTHONPATH PATH="$VENV/bin:$PATH" PACKBED_LAUNCHER=srun \
      PACKBED_SRUN_MPI=pmi2 sbatch --parsable --wait --ntasks=2 --ntasks-per-node=2 \
      --mem-per-cpu=1G --output="$WORK/job-%j.log" "$ROOT/jobs/sweep.sbatch" site.yaml site.h5)
cat "$WORK/job-$job.log"
PYTHONPATH=$ROOT "$PYTHON" - "$WORK" <<'EOF'
import sys
from packbed.io import read_results, result_differences
work = sys.argv[1]
differences = result_differences(f"{work}/wheel.h5", f"{work}/site.h5")
run = read_results(f"{work}/site.h5")["/run@attrs"]
print(f"site-MPI job: {run['n_ranks']} ranks, {run['wall_seconds']:.1f} s; "
      f"differences from the wheel's mpiexec run: {differences or 'none'}")
sys.exit(1 if differences else 0)
EOF
rm -rf "$WORK"
