"""SHA-256 of the positions, radii, status and supports of a few beds, one line each.

Run before and after a change that must leave packings bit-identical (the search grid, say) and
compare the lines: python scripts/packing_hashes.py [--quick]
"""

import argparse
import hashlib
import time

import numpy as np

from packbed.packing import Box, ConstantAdhesion, DiscreteSizes, PackingSpec, build_packing

BEDS = {
    "mono-r0.02-K0": PackingSpec(sizes=DiscreteSizes((0.02,), (1.0,))),
    "mono-r0.02-K0.3": PackingSpec(
        sizes=DiscreteSizes((0.02,), (1.0,)), adhesion=ConstantAdhesion(0.3)
    ),
    "mono-r0.05": PackingSpec(sizes=DiscreteSizes((0.05,), (1.0,))),
    "binary-fig4": PackingSpec(sizes=DiscreteSizes((0.05, 0.005), (0.76, 0.24))),
    "thin-r0.0005": PackingSpec(sizes=DiscreteSizes((0.0005,), (1.0,)), max_spheres=200_000),
    "sparse-binary-wide": PackingSpec(
        sizes=DiscreteSizes((0.0003, 0.00015), (0.5, 0.5)), box=Box(1.0, 0.5, 0.02),
        adhesion=ConstantAdhesion(0.3), max_spheres=50_000,
    ),
}
QUICK = ("mono-r0.02-K0", "mono-r0.02-K0.3", "mono-r0.05")


def digest(packing) -> str:
    h = hashlib.sha256()
    for array in (packing.centers, packing.radii, packing.status, packing.supports):
        h.update(np.ascontiguousarray(array).tobytes())
    return h.hexdigest()[:16]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="only the three small mono beds")
    args = parser.parse_args()
    for name, spec in BEDS.items():
        if args.quick and name not in QUICK:
            continue
        for seed in (3, 11):
            started = time.perf_counter()
            packing = build_packing(spec, np.random.default_rng(seed))
            print(f"{name:22s} seed {seed:2d}  {packing.n_spheres:8d} spheres  {digest(packing)}"
                  f"  ({time.perf_counter() - started:.1f} s)", flush=True)


if __name__ == "__main__":
    main()
