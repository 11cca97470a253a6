"""Peak memory of a sweep's packing (build, check() and analysis) against its estimate.

Each case runs in a fresh process: a 200-sphere build, check and analysis load the kernels, the
peak resident size (Linux VmHWM) is reset, then the bed is built, checked and analysed as a
sweep does (packbed.campaign.build_and_analyse's steps); the growth of the peak after each phase is
printed beside packbed.packing.memory_estimate (build and check) and
packbed.analysis.packing_memory (with the analysis), as one JSON line per case
(docs/performance.md).

    python scripts/memory_with_check.py
"""

import json
import subprocess
import sys

from packbed.bench import machine

CASES = {  # name: (radii, volume fractions, max_spheres or None)
    "thin-r0.0005-1.5M": ((0.0005,), (1.0,), 1_500_000),
    "thin-r0.0001-200k": ((0.0001,), (1.0,), 200_000),
    "fines-r2e-5-2000": ((2e-5,), (1.0,), 2000),
    "mono-r0.01": ((0.01,), (1.0,), None),
    "mono-r0.005": ((0.005,), (1.0,), None),
    "binary-fig4": ((0.05, 0.005), (0.76, 0.24), None),
}

_CHILD = """
import json, sys
import numpy as np
from packbed.analysis import analyse, packing_memory
from packbed.check import check
from packbed.config import expand_cases, load_config
from packbed.packing import build_packing

def peak():
    with open("/proc/self/status") as status:
        return int(next(l for l in status if l.startswith("VmHWM:")).split()[1]) * 1024

def case_of(radii, fractions, limit):
    sizes = f"sizes: {{radii: {list(radii)}, fractions: {list(fractions)}}}"
    stopping = f"stopping: {{max_spheres: {json.dumps(limit)}}}"
    return expand_cases(load_config(f"{sizes}\\n{stopping}\\n"))[0]

radii, fractions, limit = json.loads(sys.argv[1])
warm = case_of(radii, fractions, 200)
packing = build_packing(warm.packing_spec(), np.random.default_rng(0))
analyse(warm, packing, check(packing).contacts)
case = case_of(radii, fractions, limit)
del packing
with open("/proc/self/clear_refs", "w") as reset:
    reset.write("5")
before = peak()
packing = build_packing(case.packing_spec(), np.random.default_rng(1))
built = peak() - before
report = check(packing)
assert report.ok
checked = peak() - before
analyse(case, packing, report.contacts)
analysed = peak() - before
estimate = packing_memory(case)
print(json.dumps({"spheres": packing.n_spheres, "estimated_spheres": estimate.spheres,
                  "build_MB": round(built / 1e6, 1), "build_and_check_MB": round(checked / 1e6, 1),
                  "with_analysis_MB": round(analysed / 1e6, 1),
                  "estimate_MB": round(estimate.bytes / 1e6, 1),
                  "check_estimate_MB": round(estimate.check_bytes / 1e6, 1),
                  "analysis_estimate_MB": round(estimate.analysis_bytes / 1e6, 1)}))
"""


def main() -> None:
    where = machine()
    for name, case in CASES.items():
        done = subprocess.run([sys.executable, "-c", _CHILD, json.dumps(case)], check=True,
                              capture_output=True, text=True)
        row = {"case": name, **json.loads(done.stdout), **where}
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
