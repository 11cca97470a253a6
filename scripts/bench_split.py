"""Per-packing split of a sweep: build, check() and analysis, timed as the sweep runs them.

Calls packbed.campaign.build_and_analyse for a few replicas of one case of each config, with the
functions it calls (build_packing, contact_pairs, check, analyse) wrapped in timers, so the same
script measures any version of the code (run it with PYTHONPATH set to the tree to measure).
The first replica compiles the kernels and is left out; each phase's figure is the median over
the timed replicas, in CPU seconds of this process (time.process_time: on a shared machine far
steadier than wall time, which is reported too as *_wall_s). Prints one JSON line per config,
or with --markdown a table row.

    python scripts/bench_split.py [--replicas 3] [--markdown] [CONFIG[:CASE] ...]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from packbed import campaign
from packbed.bench import machine
from packbed.config import expand_cases, load_config

DEFAULT_CONFIGS = ("jobs/bench-16.yaml", "jobs/bench-16-binary.yaml", "jobs/fig4.yaml:0")
# The functions build_and_analyse calls, by their names in packbed.campaign, and the phase each
# is counted in. A version that does not call one of them (or not from campaign) reports 0 for it.
PHASES = {"build_packing": "build", "contact_pairs": "search", "check": "check",
          "analyse": "analysis"}


def _timed(clock: dict, phase: str, function):
    """function, adding the CPU and wall seconds each call takes to clock[phase]."""
    def wrapper(*args, **kwargs):
        cpu, wall = time.process_time(), time.perf_counter()
        try:
            return function(*args, **kwargs)
        finally:
            clock[phase] += np.array([time.process_time() - cpu, time.perf_counter() - wall])
    return wrapper


def split(config: str, case_index: int, replicas: int) -> dict:
    """Median seconds per phase over `replicas` timed packings (replicas 1.., after replica 0)."""
    cfg = load_config(config)
    case = expand_cases(cfg)[case_index]
    clock = {phase: np.zeros(2) for phase in PHASES.values()}
    originals = {name: getattr(campaign, name) for name in PHASES if hasattr(campaign, name)}
    rows, spheres = [], []
    try:
        for name, function in originals.items():
            setattr(campaign, name, _timed(clock, PHASES[name], function))
        for replica in range(replicas + 1):
            for phase in clock:
                clock[phase] = np.zeros(2)
            packing, _, _ = campaign.build_and_analyse(cfg, case, replica)
            if replica:
                rows.append(dict(clock))
                spheres.append(packing.n_spheres)
    finally:
        for name, function in originals.items():
            setattr(campaign, name, function)
    median = {phase: np.median([row[phase] for row in rows], axis=0) for phase in clock}
    verify = median["search"][0] + median["check"][0] + median["analysis"][0]
    return {"config": config, "case": case_index, "label": case.label,
            "spheres": int(np.median(spheres)), "replicas": replicas,
            **{f"{phase}_s": round(float(value[0]), 4) for phase, value in median.items()},
            **{f"{phase}_wall_s": round(float(value[1]), 4) for phase, value in median.items()},
            "check_analysis_s": round(verify, 4),
            "ratio_to_build": round(verify / median["build"][0], 3), "machine": machine()}


def markdown_row(line: dict) -> str:
    """One row of docs/performance.md's per-packing split table: CPU ms (wall ms) per phase."""
    def ms(phase: str) -> str:
        return f"{1000 * line[phase + '_s']:.0f} ({1000 * line[phase + '_wall_s']:.0f})"

    return (f"| `{line['config']}` case {line['case']} | {line['spheres']:,} | {ms('build')} | "
            f"{ms('search')} | {ms('check')} | {ms('analysis')} | "
            f"{line['ratio_to_build']:.2f} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("configs", nargs="*", default=list(DEFAULT_CONFIGS),
                        help="config files, each optionally :CASE (default case 0)")
    parser.add_argument("--replicas", type=int, default=3, help="timed packings per config")
    parser.add_argument("--markdown", action="store_true", help="print table rows, not JSON")
    args = parser.parse_args()
    if args.replicas < 1:
        parser.error(f"--replicas must be at least 1, got {args.replicas}")
    if args.markdown:
        print("| config | spheres | build | shared contact search | check | analysis | "
              "(search + check + analysis) / build, CPU |")
        print("| --- | ---: | ---: | ---: | ---: | ---: | ---: |")
    for item in args.configs:
        config, _, index = item.partition(":")
        line = split(config, int(index or 0), args.replicas)
        print(markdown_row(line) if args.markdown else json.dumps(line), flush=True)
    if args.markdown:
        print(f"\nCPU: {line['machine']['cpu']} ({line['machine']['cpu_family_model']}), "
              f"target {line['machine']['compile_target']}, numba {line['machine']['numba']}")


if __name__ == "__main__":
    main()
