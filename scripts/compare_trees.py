"""Engine speed of two source trees side by side: `python -m packbed.bench` alternated between them.

Each run is a fresh process pinned to one core (`taskset -c CORE`), with PYTHONPATH and the
working directory set to its tree, so the numba cache and the code are that tree's; rounds
alternate old and new so that a change in the machine's load hits both. The figure compared is
spheres_per_cpu_s (CPU time of the process: on a shared machine steadier than wall time).
Prints a markdown table per case, then the machine (CPU model, numba, llvmlite, target).

    python scripts/compare_trees.py OLD_TREE NEW_TREE [--cases mono binary] [--rounds 3]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys


def bench(tree: str, case: str, repeat: int, core: int) -> dict:
    """One `python -m packbed.bench --case case` in tree, pinned to core: its JSON line."""
    env = {**os.environ, "PYTHONPATH": tree}
    done = subprocess.run(
        ["taskset", "-c", str(core), sys.executable, "-m", "packbed.bench", "--case", case,
         "--repeat", str(repeat)],
        cwd=tree, env=env, capture_output=True, text=True, check=True,
    )
    return json.loads(done.stdout.splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old")
    parser.add_argument("new")
    parser.add_argument("--cases", nargs="+", default=["mono", "binary"])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--repeat", type=int, default=3, help="builds per run (bench --repeat)")
    parser.add_argument("--core", type=int, default=0)
    args = parser.parse_args()
    machine = None
    for case in args.cases:
        print(f"\n`{case}`: spheres per CPU second (median of {args.repeat} builds per run)\n")
        print("| round | old | new | new / old |\n| ---: | ---: | ---: | ---: |")
        figures = {"old": [], "new": []}
        for round_ in range(1, args.rounds + 1):
            line = {}
            for label in ("old", "new"):
                result = bench(getattr(args, label), case, args.repeat, args.core)
                line[label] = result
                figures[label].append(result["spheres_per_cpu_s"])
                machine = result["machine"]
            if line["old"]["n_spheres"] != line["new"]["n_spheres"]:
                raise SystemExit(f"{case}: the trees build different beds "
                                 f"({line['old']['n_spheres']} / {line['new']['n_spheres']})")
            old, new = figures["old"][-1], figures["new"][-1]
            print(f"| {round_} | {old:,} | {new:,} | {new / old:.3f} |", flush=True)
        old, new = statistics.median(figures["old"]), statistics.median(figures["new"])
        print(f"| median | {old:,.0f} | {new:,.0f} | {new / old:.3f} |")
    print(f"\nmachine: {json.dumps(machine)}")


if __name__ == "__main__":
    main()
