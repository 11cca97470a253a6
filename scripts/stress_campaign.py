"""Search for beds the engine cannot build: many seeds over the regimes issue 8 names.

    python scripts/stress_campaign.py --seeds 200 [--regime NAME ...] [--jsonl out.jsonl]

Regimes: few fines (0.1-5 % by volume) at size ratios 10-100, which put fines on the floor and
along the walls; lattice-like floor layers (spheres just under a diameter apart, cut short by
max_spheres); boxes one to three diameters wide (columns); log-normal sizes with sigma up to 2;
each at K = 0 and K = 0.3. Every packing goes through check(). One JSON line per regime (built,
engine failures, check failures, spheres, seconds, the first failing seeds) and a table at the end;
exits 1 if anything failed. Record the machine with the figures (docs/performance.md).
"""

from __future__ import annotations

import argparse
import json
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

_R = 0.05


def _fines(ratio: float, fraction: float, height: float = 0.25) -> tuple:
    return DiscreteSizes((_R, _R / ratio), (1.0 - fraction, fraction)), Box(0.4, 0.4, height), None


REGIMES = {
    **{
        f"fines-r{ratio}-{percent}pc": _fines(ratio, percent / 100)
        for ratio in (10, 30, 100)
        for percent in (0.1, 1, 5)
    },
    # The bed of an outside try that stalled (seed 2): a taller box, more fines per packing.
    "fines-r100-0.1pc-tall": _fines(100, 0.1 / 100, height=0.4),
    # A sand filter with fines at the scale of an outside tester's (sand2.yaml: radii 0.4 and
    # 0.04 mm, 2 %, 20 x 20 x 10 mm): the small boxes above lower no sphere to an equator.
    "sand-r10-2pc": (DiscreteSizes((_R, _R / 10), (0.98, 0.02)), Box(2.5, 2.5, 1.25), None),
    # A first layer of spheres stopped early: the floor is a loose square-ish lattice.
    "floor-layer": (DiscreteSizes((_R,), (1.0,)), Box(0.4, 0.4, 0.4), 12),
    **{
        f"column-{width}d": (DiscreteSizes((_R,), (1.0,)), Box(2 * _R * width, 2 * _R * width, 1.0),
                             None)
        for width in (1, 1.5, 2, 3)
    },
    **{
        f"lognormal-s{sigma}": (
            LogNormalSizes(median_radius=0.02, sigma=sigma, r_min=0.004, r_max=0.05),
            Box(0.3, 0.3, 0.2),
            None,
        )
        for sigma in (0.5, 1.0, 2.0)
    },
}


def run_regime(name: str, seeds: range, ks=(0.0, 0.3)) -> dict:
    """Build every (seed, K) of a regime and check it."""
    sizes, box, max_spheres = REGIMES[name]
    built = engine_failures = check_failures = spheres = 0
    failing: list[str] = []
    started = time.perf_counter()
    for seed in seeds:
        for k in ks:
            spec = PackingSpec(sizes=sizes, box=box, adhesion=ConstantAdhesion(k),
                               max_spheres=max_spheres)
            try:
                packing = build_packing(spec, np.random.default_rng(seed))
            except DepositionError as exc:
                engine_failures += 1
                failing.append(f"seed {seed} K {k}: {exc}")
                continue
            built += 1
            spheres += packing.n_spheres
            report = check(packing)
            if not report.ok:
                check_failures += 1
                failing.append(f"seed {seed} K {k}: {'; '.join(report.problems)}")
    return {
        "regime": name,
        "packings": len(seeds) * len(ks),
        "built": built,
        "engine_failures": engine_failures,
        "check_failures": check_failures,
        "spheres": spheres,
        "seconds": round(time.perf_counter() - started, 1),
        "first_failures": failing[:5],
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=50)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--regime", action="append", choices=sorted(REGIMES))
    parser.add_argument("--jsonl", help="also append each regime's line to this file")
    args = parser.parse_args(argv)
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    rows = []
    for name in args.regime or list(REGIMES):
        row = run_regime(name, seeds)
        rows.append(row)
        line = json.dumps(row)
        print(line, flush=True)
        if args.jsonl:
            with open(args.jsonl, "a") as out:
                out.write(line + "\n")
    print(f"\n{'regime':<22}{'packings':>9}{'failed':>8}{'spheres':>11}{'seconds':>9}")
    for row in rows:
        failed = row["engine_failures"] + row["check_failures"]
        print(f"{row['regime']:<22}{row['packings']:>9}{failed:>8}{row['spheres']:>11}"
              f"{row['seconds']:>9}")
    return 1 if any(r["engine_failures"] or r["check_failures"] for r in rows) else 0


if __name__ == "__main__":
    sys.exit(main())
