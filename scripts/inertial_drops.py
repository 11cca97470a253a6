"""Drop single spheres with the first inertial settle step onto small beds and print what the
event loop did (the counts quoted in docs/inertial.md).

Run: PYTHONPATH=.:tests python scripts/inertial_drops.py
"""

import numpy as np
from engine_helpers import make_packing
from inertial_helpers import drop_inertial
from test_inertial_settle import TRIANGLE

from packbed.kernels import deposition as dep
from packbed.kernels import inertial

NAMES = {dep.ON_BOTTOM: "floor", dep.STUCK: "stuck", dep.RESTED: "rested", dep.FAILED: "FAILED"}


def _line(label, status, counts, shared):
    print(f"{label:34s} {NAMES[status]:7s} events {shared[dep.COUNT_EVENTS]:3d}  impacts "
          f"{counts[inertial.COUNT_IMPACTS]:3d}  lift-offs {counts[inertial.COUNT_LIFT_OFFS]:2d}  "
          f"turns {counts[inertial.COUNT_TURNS]:2d}  pendulum {counts[inertial.COUNT_PENDULUM]:3d}"
          f"  collapse {counts[inertial.COUNT_COLLAPSE]:2d}  rest rule "
          f"{counts[inertial.COUNT_REST_RULE]}")


def main():
    r = TRIANGLE[0, 2]
    for height in (0.0, 0.05, 0.3):
        for offset in (0.004, 0.012, 0.02):
            status, _, _, counts, shared = drop_inertial(
                TRIANGLE, [r, r, r], r, 0.5 + offset, 0.5 + 0.3 * offset, release_height=height)
            _line(f"pocket h={height} offset={offset}", status, counts, shared)
    bed = make_packing((0.03,), (1.0,), k=0.0, box=(0.3, 0.3, 0.15), seed=2)
    for k, height in ((0.0, 0.0), (0.0, 0.1), (0.3, 0.0), (0.3, 0.1)):
        rng = np.random.default_rng(7)
        totals = {}
        for _ in range(12):
            x, y = rng.uniform(0.03, 0.27, size=2)
            status, _, _, _, _ = drop_inertial(
                bed.centers, bed.radii, 0.03, x, y, box=(0.3, 0.3, 1.0), k=k,
                release_height=height, seed=int(rng.integers(1000)))
            totals[NAMES[status]] = totals.get(NAMES[status], 0) + 1
        print(f"bed of {len(bed.radii)}, K={k}, h={height}: 12 drops {totals}")


if __name__ == "__main__":
    main()
