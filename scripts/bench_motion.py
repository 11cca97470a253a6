"""Spheres per CPU second of the two motion models on the same bed, side by side in one run.

    taskset -c 0 python scripts/bench_motion.py [--case mono] [--seed 0] [--max-spheres N]

Builds packbed.bench's case (default mono: r = 0.01, K = 0, the unit cube) with
motion: quasistatic and motion: inertial (released at the top, the paper's choice) in one
process after a warm-up of each (compilation left out), and prints one JSON line per model:
spheres, CPU seconds (process time; pin the process with taskset on a loaded machine), spheres
per CPU second, events and the inertial counters per sphere, and the CPU model.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from packbed.bench import CASES, machine
from packbed.packing import ConstantAdhesion, PackingSpec, build_packing


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--case", default="mono", choices=list(CASES))
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-spheres", type=int, help="stop both beds after this many spheres")
    args = p.parse_args(argv)
    sizes, k = CASES[args.case]
    for motion in ("quasistatic", "inertial"):
        spec = PackingSpec(sizes=sizes, adhesion=ConstantAdhesion(k), motion=motion,
                           max_spheres=args.max_spheres)
        build_packing(PackingSpec(sizes=sizes, adhesion=ConstantAdhesion(k), motion=motion,
                                  max_spheres=200), np.random.default_rng(args.seed))
        started = time.process_time()
        packing = build_packing(spec, np.random.default_rng(args.seed))
        cpu = time.process_time() - started
        n = packing.n_spheres
        print(json.dumps({
            "case": args.case, "motion": motion, "n_spheres": n, "cpu_seconds": round(cpu, 2),
            "spheres_per_cpu_s": round(n / cpu),
            "per_sphere": {name: round(count / n, 3) for name, count in packing.counters.items()},
            "cpu": machine().get("cpu"),
        }), flush=True)


if __name__ == "__main__":
    main()
