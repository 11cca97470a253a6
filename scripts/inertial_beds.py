"""Whole beds of a sweep config under the inertial model, each through check().

    python scripts/inertial_beds.py jobs/fig2.yaml 0,1,2      # replicas 0..2 of every case
    python scripts/inertial_beds.py jobs/fig4.yaml 0 1        # replica 0 of case 1 only

Builds replica R of each case of the config exactly as the sweep seeds it, with motion:
inertial (the config's inertial block, if any, else its defaults), and prints per packing:
the case, replica, spheres, CPU seconds, check()'s problems (or ok) and the counters per
sphere; a DepositionError is printed with its sphere and position (replay it with
scripts/inertial_replay.py --config ... --replica R --sphere N --locals).
"""

from __future__ import annotations

import dataclasses
import sys
import time

import numpy as np

from packbed.campaign import seed_entropy
from packbed.check import check
from packbed.config import expand_cases, load_config
from packbed.packing import DepositionError, build_packing


def main(argv=None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    cfg = load_config(argv[0])
    replicas = [int(s) for s in argv[1].split(",")]
    cases = expand_cases(cfg)
    if len(argv) > 2:
        cases = [cases[int(s)] for s in argv[2].split(",")]
    for case in cases:
        spec = dataclasses.replace(case.packing_spec(), motion="inertial")
        for replica in replicas:
            rng = np.random.default_rng(np.random.SeedSequence(seed_entropy(cfg, case, replica)))
            started = time.process_time()
            try:
                packing = build_packing(spec, rng)
            except DepositionError as exc:
                print(case.label, replica, "DepositionError:", exc, flush=True)
                continue
            cpu = time.process_time() - started
            report = check(packing)
            per_sphere = {k: round(v / packing.n_spheres, 2) for k, v in packing.counters.items()}
            print(case.label, replica, packing.n_spheres, f"{cpu:.1f} s",
                  report.problems or "ok", per_sphere, flush=True)


if __name__ == "__main__":
    main()
