"""Build replicas of one case of a sweep config exactly as the sweep does and check() each.

    python scripts/config_replicas.py CONFIG [--case I] [--replicas LO:HI]

One line per replica (spheres, ok or the problems, a hash of the centres, level snaps, seconds)
and the number that failed; for measuring an engine defect's rate on a user's config and for
comparing the packings before and after an engine change. Exits 1 if any failed.
"""

import argparse
import hashlib
import sys
import time

import numpy as np

from packbed.campaign import seed_entropy
from packbed.check import check
from packbed.config import expand_cases, load_config
from packbed.packing import DepositionError, build_packing


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("config")
    parser.add_argument("--case", type=int, default=0)
    parser.add_argument("--replicas", default="0:20", help="LO:HI, HI excluded (default 0:20)")
    args = parser.parse_args(argv)
    cfg = load_config(args.config)
    case = expand_cases(cfg)[args.case]
    spec = case.packing_spec()
    lo, hi = (int(v) for v in args.replicas.split(":"))
    failed = 0
    for replica in range(lo, hi):
        started = time.perf_counter()
        rng = np.random.default_rng(np.random.SeedSequence(seed_entropy(cfg, case, replica)))
        try:
            packing = build_packing(spec, rng)
        except DepositionError as exc:
            failed += 1
            print(f"{replica} engine failure: {exc}", flush=True)
            continue
        report = check(packing)
        failed += not report.ok
        digest = hashlib.sha256(np.ascontiguousarray(packing.centers).tobytes()).hexdigest()[:16]
        verdict = "ok" if report.ok else "FAIL " + "; ".join(report.problems)
        print(f"{replica} {packing.n_spheres} {verdict} {digest} "
              f"snaps {packing.counters['level_snaps']} {time.perf_counter() - started:.1f} s",
              flush=True)
    print(f"failed {failed} of {hi - lo}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
