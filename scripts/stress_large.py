"""Build full-size beds of the paper's kind (10^5-10^6 spheres each) and run check() on each.

The engine's rare degenerate cases (fines at a wall, near-coplanar wedges, grazing re-entries)
show up once in 10^5-10^6 spheres, so small packings miss them; this soak test takes minutes:
    python scripts/stress_large.py --seeds 4
Prints one line per packing (spheres, degenerate solves, blocked arcs, seconds) and exits 1 if any
packing failed to build or to pass check().
"""

import argparse
import sys
import time

import numpy as np

from packbed.check import check
from packbed.packing import (
    Box,
    ConstantAdhesion,
    DepositionError,
    DiscreteSizes,
    LogNormalSizes,
    PackingSpec,
    build_packing,
)

BEDS = {
    "binary-10 K=0": (DiscreteSizes((0.05, 0.005), (0.76, 0.24)), Box(), ConstantAdhesion(0.0)),
    "binary-20 K=0": (DiscreteSizes((0.05, 0.0025), (0.76, 0.24)), Box(0.5, 0.5, 0.5),
                      ConstantAdhesion(0.0)),
    "binary-30 K=0": (DiscreteSizes((0.05, 0.05 / 30), (0.7, 0.3)), Box(0.4, 0.4, 0.4),
                      ConstantAdhesion(0.0)),
    "binary-10 K=0.3 K_wall=1": (DiscreteSizes((0.05, 0.005), (0.76, 0.24)), Box(),
                                 ConstantAdhesion(0.3, 1.0)),
    "mono K=0 K_wall=1": (DiscreteSizes((0.01,), (1.0,)), Box(), ConstantAdhesion(0.0, 1.0)),
    "lognormal K=0": (LogNormalSizes(0.02, 0.4, 0.005, 0.05), Box(), ConstantAdhesion(0.0)),
    "four-fraction K=0": (DiscreteSizes((0.05, 0.005, 0.0025, 0.05 / 30), (0.25,) * 4),
                          Box(0.4, 0.4, 0.4), ConstantAdhesion(0.0)),
}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=4, help="packings per bed (default 4)")
    parser.add_argument("--base-seed", type=int, default=99)
    args = parser.parse_args(argv)
    failures = 0
    for name, (sizes, box, adhesion) in BEDS.items():
        spec = PackingSpec(sizes=sizes, box=box, adhesion=adhesion)
        for seed in range(args.seeds):
            started = time.perf_counter()
            rng = np.random.default_rng(np.random.SeedSequence([args.base_seed, seed]))
            try:
                packing = build_packing(spec, rng)
                report = check(packing)
                outcome = "ok" if report.ok else "FAILED check: " + "; ".join(report.problems)
                figures = (f"{packing.n_spheres} spheres, "
                           f"{packing.counters['degenerate_solves']} degenerate solves, "
                           f"{packing.counters['blocked_arcs']} blocked arcs")
            except DepositionError as exc:
                outcome, figures = f"FAILED to build: {exc}", ""
            failures += outcome != "ok"
            print(f"{name}, seed {seed}: {outcome} {figures} "
                  f"({time.perf_counter() - started:.1f} s)", flush=True)
    print(f"{failures} failed")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
