"""Tiny benchmark of the exact profile kernels: prints points x spheres per second.

A jittered cubic lattice of about 100k spheres in the unit cube (no overlaps), profiled at a few
thousand positions along x, as planes and as slabs. Run: python scripts/bench_profiles.py
"""

import argparse
import time

import numpy as np

from packbed import profiles


def jittered_lattice(per_side: int, seed: int = 0):
    """Spheres of radius 0.4 spacing on a cubic lattice, each moved by up to 0.1 spacing."""
    rng = np.random.default_rng(seed)
    spacing = 1.0 / per_side
    idx = np.stack(np.meshgrid(*[np.arange(per_side)] * 3, indexing="ij"), -1).reshape(-1, 3)
    centers = (idx + 0.5) * spacing + rng.uniform(-0.1, 0.1, idx.shape) * spacing
    return centers, np.full(len(centers), 0.4 * spacing)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--per-side", type=int, default=46, help="lattice spheres per side")
    parser.add_argument("--points", type=int, default=2000, help="profile positions")
    args = parser.parse_args()
    centers, radii = jittered_lattice(args.per_side)
    box = (1.0, 1.0, 1.0)
    window = profiles.Window(z0=0.1, z1=0.9)
    x = np.linspace(0.0, 1.0, args.points)
    n = len(radii)
    for kind, extra in (("plane", {}), ("slab", {"bin_width": 1.0 / args.points})):
        profiles.porosity_profile(centers, radii, box, x[:2], window=window, kind=kind, **extra)
        t0 = time.perf_counter()
        profiles.porosity_profile(centers, radii, box, x, window=window, kind=kind, **extra)
        dt = time.perf_counter() - t0
        print(
            f"{kind:5s}: {args.points} points x {n} spheres in {dt:.3f} s = "
            f"{args.points * n / dt:.3g} points*spheres/s"
        )
    profiles.contact_pairs(centers[:10], radii[:10])
    t0 = time.perf_counter()
    pairs = profiles.contact_pairs(centers, radii, tol=0.05 / args.per_side)
    dt = time.perf_counter() - t0
    print(f"contacts: {n} spheres, {len(pairs)} pairs in {dt:.3f} s")


if __name__ == "__main__":
    main()
