"""The container kinds side by side: the box's speed against another tree's (the kind code's cost)
and a tube's against the box of the same cross-section area (issue 14: within 1.5 times).

    python scripts/bench_container_kinds.py --baseline /work/main [--rounds 2] [--markdown]

Each run is `python -m packbed.bench --case NAME` in its own process pinned to CPU 0 (taskset),
this tree's and the baseline's alternating, and the figure is spheres per CPU second
(spheres_per_cpu_s, the median of the bench's repeats), which other jobs on a shared machine
disturb less than wall time. Prints one JSON line per run, then the medians per (tree, case).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]


def _cpu_model() -> str:
    with open("/proc/cpuinfo") as f:
        return next((line.split(":", 1)[1].strip() for line in f if line.startswith("model name")),
                    "unknown")


def _run(tree: Path, case: str) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    done = subprocess.run(["taskset", "-c", "0", sys.executable, "-m", "packbed.bench", "--case",
                           case], cwd=tree, env=env, capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--baseline", type=Path, required=True, help="the tree to compare with")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--markdown", action="store_true", help="the medians as a table")
    args = parser.parse_args(argv)
    runs = [("this", HERE, "mono"), ("baseline", args.baseline, "mono"),
            ("this", HERE, "mono-tube")]
    found: dict[tuple[str, str], list[float]] = {}
    for _ in range(args.rounds):
        for label, tree, case in runs:
            out = _run(tree, case)
            print(json.dumps({"tree": label, "case": case, "n_spheres": out["n_spheres"],
                              "spheres_per_cpu_s": out["spheres_per_cpu_s"],
                              "cpu_seconds": out["cpu_seconds"]}), flush=True)
            found.setdefault((label, case), []).append(out["spheres_per_cpu_s"])
    print(f"CPU: {_cpu_model()}, each run pinned to CPU 0, {args.rounds} rounds")
    if args.markdown:
        print("| tree | case | spheres per CPU s (median of rounds) | rounds |")
        print("|---|---|---:|---|")
    for (label, case), values in found.items():
        median = statistics.median(values)
        if args.markdown:
            each = ", ".join(f"{v:,.0f}" for v in values)
            print(f"| {label} | {case} | {median:,.0f} | {each} |")
        else:
            print(json.dumps({"tree": label, "case": case, "median_spheres_per_cpu_s": median}))
    box = statistics.median(found[("this", "mono")])
    tube = statistics.median(found[("this", "mono-tube")])
    base = statistics.median(found[("baseline", "mono")])
    print(f"box this/baseline: {box / base:.3f}; tube/box (this tree): {tube / box:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
