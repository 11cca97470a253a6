"""Peak memory of a build and of its check() against packbed.packing.memory_estimate.

Each case runs in a fresh process: a 200-sphere build and check load the kernels, the peak
resident size (Linux VmHWM) is reset, then the bed is built and checked; the growth of the peak
after each phase is printed beside the estimate, as one JSON line per case (docs/performance.md).

    python scripts/memory_with_check.py
"""

import json
import subprocess
import sys

from packbed.bench import machine

CASES = {  # name: (radii, volume fractions, max_spheres or None)
    "thin-r0.0005-1.5M": ((0.0005,), (1.0,), 1_500_000),
    "thin-r0.0001-200k": ((0.0001,), (1.0,), 200_000),
    "mono-r0.01": ((0.01,), (1.0,), None),
    "binary-fig4": ((0.05, 0.005), (0.76, 0.24), None),
}

_CHILD = """
import json, sys
import numpy as np
from packbed.check import check
from packbed.packing import Box, DiscreteSizes, PackingSpec, build_packing, memory_estimate

def peak():
    with open("/proc/self/status") as status:
        return int(next(l for l in status if l.startswith("VmHWM:")).split()[1]) * 1024

radii, fractions, limit = json.loads(sys.argv[1])
sizes = DiscreteSizes(tuple(radii), tuple(fractions))
check(build_packing(PackingSpec(sizes=sizes, max_spheres=200), np.random.default_rng(0)))
spec = PackingSpec(box=Box(), sizes=sizes, max_spheres=limit)
with open("/proc/self/clear_refs", "w") as reset:
    reset.write("5")
before = peak()
packing = build_packing(spec, np.random.default_rng(1))
built = peak() - before
assert check(packing).ok
whole = peak() - before
estimate = memory_estimate(spec)
print(json.dumps({"spheres": packing.n_spheres, "estimated_spheres": estimate.spheres,
                  "build_MB": round(built / 1e6, 1), "build_and_check_MB": round(whole / 1e6, 1),
                  "estimate_MB": round(estimate.bytes / 1e6, 1),
                  "check_estimate_MB": round(estimate.check_bytes / 1e6, 1)}))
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
