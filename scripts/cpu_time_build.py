"""CPU time of build_packing for the benchmark's mono or binary bed: median and least of N builds.

On a shared, oversubscribed machine the wall time of a build says more about the other jobs than
about the code; the process's CPU time does not count the time it waited for a core. Compare two
trees by alternating them: for t in old new; do (cd $t && PYTHONPATH=$t python
scripts/cpu_time_build.py binary 3); done
"""

import sys
import time

import numpy as np

from packbed.bench import CASES
from packbed.packing import ConstantAdhesion, PackingSpec, build_packing


def main() -> None:
    case, builds = sys.argv[1], int(sys.argv[2])
    sizes, k = CASES[case]
    spec = PackingSpec(sizes=sizes, adhesion=ConstantAdhesion(k))
    build_packing(PackingSpec(sizes=sizes, max_spheres=200), np.random.default_rng(0))
    cpu, wall = [], []
    for _ in range(builds):
        c0, w0 = time.process_time(), time.perf_counter()
        packing = build_packing(spec, np.random.default_rng(0))
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
    print(f"{case} {packing.n_spheres} spheres  cpu median {np.median(cpu):.3f} s  least "
          f"{min(cpu):.3f} s  wall median {np.median(wall):.3f} s", flush=True)


if __name__ == "__main__":
    main()
