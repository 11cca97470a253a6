"""Tiny benchmark of the radial profile kernels (packbed.radial): time per profile of a bed.

A jittered cubic lattice of spheres (no overlaps) cut to the inside of a tube of radius 1 about
the z axis, profiled as cylinders, shells, vertical lines (azimuthal) and cross-sections
(height). Run: python scripts/bench_radial.py
"""

import argparse
import time

import numpy as np

from packbed import radial


def lattice_in_tube(per_side: int, height: float, seed: int = 0):
    """Spheres of radius 0.4 spacing on a cubic lattice, jittered by up to 0.1 spacing, kept
    where they lie inside the tube."""
    rng = np.random.default_rng(seed)
    spacing = 2.0 / per_side
    n_z = int(height / spacing)
    grid = np.meshgrid(np.arange(per_side), np.arange(per_side), np.arange(n_z), indexing="ij")
    idx = np.stack(grid, -1).reshape(-1, 3)
    centers = (idx + 0.5) * spacing + rng.uniform(-0.1, 0.1, idx.shape) * spacing
    centers[:, :2] -= 1.0
    r = 0.4 * spacing
    keep = np.hypot(centers[:, 0], centers[:, 1]) + r <= 1.0
    return centers[keep], np.full(int(keep.sum()), r)


def _timed(label, n, points, fn):
    fn()
    t0 = time.perf_counter()
    fn()
    dt = time.perf_counter() - t0
    print(f"{label:9s}: {points:5d} points x {n} spheres in {dt:.3f} s")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--per-side", type=int, default=40, help="lattice spheres per diameter")
    parser.add_argument("--height", type=float, default=4.0, help="bed height (tube radius 1)")
    args = parser.parse_args()
    c, r = lattice_in_tube(args.per_side, args.height)
    tube = {"axis": (0.0, 0.0), "tube_radius": 1.0}
    z = (0.5, args.height - 0.5)
    d = 2.0 * r[0]
    n = r.size
    dist = np.linspace(0.0, 1.0 / d, 401)
    _timed("surface", n, dist.size,
           lambda: radial.radial_profile(c, r, dist, z=z, **tube))
    shells = np.linspace(0.0, 1.0 / d, 41)
    _timed("shell", n, shells.size,
           lambda: radial.radial_profile(c, r, shells, z=z, kind="shell", bin_width_d=0.5, **tube))
    phis = np.linspace(0.0, 2.0 * np.pi, 720, endpoint=False)
    _timed("azimuthal", n, phis.size,
           lambda: radial.azimuthal_porosity(c, r, phis, rho=1.0 - 0.5 * d, z=z, **tube))
    heights = np.linspace(0.0, args.height, 1000)
    _timed("height", n, heights.size,
           lambda: radial.height_porosity(c, r, heights, **tube))


if __name__ == "__main__":
    main()
