"""Build many small packings over seeds, K and size mixtures and run check() on each.

A soak test for the engine's degenerate cases, too long for the test suite:
    python scripts/stress_check.py --seeds 50
Prints one line per failing packing and a summary; exits 1 if any failed.
"""

import argparse
import sys

import numpy as np

from packbed.check import check
from packbed.packing import (
    Box,
    ConstantAdhesion,
    DepositionError,
    DiscreteSizes,
    PackingSpec,
    build_packing,
)

MIXTURES = {
    "mono": (DiscreteSizes((0.03,), (1.0,)), Box(0.4, 0.4, 0.4)),
    "binary-10": (DiscreteSizes((0.05, 0.005), (0.76, 0.24)), Box(0.3, 0.3, 0.2)),
    "binary-3": (DiscreteSizes((0.03, 0.01), (0.5, 0.5)), Box(0.3, 0.3, 0.3)),
    "four-fraction": (
        DiscreteSizes((0.05, 0.005, 0.0025, 0.05 / 30), (0.25,) * 4),
        Box(0.15, 0.15, 0.11),
    ),
}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--first-seed", type=int, default=0)
    args = parser.parse_args(argv)
    failures = 0
    total = 0
    for seed in range(args.first_seed, args.first_seed + args.seeds):
        for name, (sizes, box) in MIXTURES.items():
            for k in (0.0, 0.1, 0.3, 0.7, 1.0):
                spec = PackingSpec(sizes=sizes, box=box, adhesion=ConstantAdhesion(k))
                total += 1
                try:
                    packing = build_packing(spec, np.random.default_rng(seed))
                except DepositionError as exc:
                    failures += 1
                    print(f"FAIL {name} K={k} seed={seed}: {exc}", flush=True)
                    continue
                report = check(packing)
                if not report.ok:
                    failures += 1
                    print(f"FAIL {name} K={k} seed={seed}: {report.problems}", flush=True)
    print(f"{total - failures} passed, {failures} failed")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
