"""check() on binary and four-fraction beds in tubes (issue 14), K = 0, quasi-static.

The paper's mixtures (Dyachenko & Dyachenko 2016): binary r1/r2 = 10 with 24 vol% fines
(jobs/fig4.yaml), four fractions r1/r2 = 10, r1/r3 = 20, r1/r4 = 30 in equal volume fractions
(jobs/four-fraction.yaml), here with K = 0; r1 = 0.05, so the largest diameter d = 0.1. Each
tube is D = D/d times d wide and H = --height d high; a bed fills it until the first sphere that
would stick out (max_overflows = 0) or --max-spheres. Prints, per bed, the command that rebuilds
it (python -m packbed.pack), the sphere count by class, the build and check() times and check()'s
verdict (every problem it names, with the sphere index it gives); --json adds the rows to a JSON
file (replacing rows of the same bed), which scripts/tube_validation.py renders into
docs/validation-tubes.md.

    python scripts/tube_mixture_checks.py [--dd 3 5 20] [--height 3] [--seed 1]
                                          [--max-spheres N] [--mixtures binary four]
                                          [--json docs/validation/tube-mixture-checks.json]
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import time
from pathlib import Path

import numpy as np

from packbed.bench import machine
from packbed.check import check
from packbed.packing import ConstantAdhesion, DiscreteSizes, PackingSpec, Tube, build_packing

R1 = 0.05
MIXTURES = {
    "binary": ((R1, R1 / 10), (0.76, 0.24)),
    "four": ((R1, R1 / 10, R1 / 20, R1 / 30), (0.25, 0.25, 0.25, 0.25)),
}


def spec_of(mixture: str, dd: float, height_d: float, max_spheres: int | None) -> PackingSpec:
    """The PackingSpec of a bed of that mixture in a tube of D/d = dd, height_d d high."""
    radii, fractions = MIXTURES[mixture]
    d = 2.0 * max(radii)
    return PackingSpec(sizes=DiscreteSizes(radii, fractions),
                       box=Tube(diameter=round(dd * d, 12), height=round(height_d * d, 12)),
                       adhesion=ConstantAdhesion(0.0), max_spheres=max_spheres)


def command(spec: PackingSpec, seed: int) -> str:
    """The packbed.pack command that builds the same packing."""
    sizes, tube = spec.sizes, spec.box
    parts = ["python -m packbed.pack", "--radii", *map(repr, sizes.radii), "--fractions",
             *map(repr, sizes.fractions), "--tube", repr(tube.diameter), repr(tube.height),
             "--K 0", f"--seed {seed}"]
    if spec.max_spheres is not None:
        parts.append(f"--max-spheres {spec.max_spheres}")
    return " ".join(parts) + " -o bed.h5"


def diagnose(packing, problems: list[str]) -> list[dict]:
    """For each problem that names a sphere ("(first: i)"): that sphere's radius, status and
    supports, and each support's gap (a sphere's over the smaller radius, the wall's and the
    floor's over the sphere's radius)."""
    out = []
    for problem in problems:
        found = re.search(r"\(first: (\d+)\)", problem)
        if not found:
            continue
        i = int(found.group(1))
        c, r = packing.centers, packing.radii
        supports = []
        for s in packing.supports[i].tolist():
            if s >= 0:
                gap = float(np.linalg.norm(c[i] - c[s]) - r[i] - r[s])
                supports.append({"support": s, "radius": float(r[s]),
                                 "gap_over_smaller_radius": gap / float(min(r[i], r[s]))})
            elif s == packing.spec.box.walls[0].contact_id:
                wall = packing.spec.box.walls[0].name
                gap = packing.spec.box.wall_gaps(c[i:i + 1], r[i:i + 1])[wall][0]
                supports.append({"support": s, "wall": wall,
                                 "gap_over_radius": float(gap / r[i])})
            else:
                supports.append({"support": s})
        out.append({"sphere": i, "radius": float(r[i]), "status": int(packing.status[i]),
                    "supports": supports,
                    "text": ", ".join(_support_text(s) for s in supports)})
    return out


def run_one(mixture: str, dd: float, height_d: float, seed: int,
            max_spheres: int | None) -> dict:
    """Build, check and describe one bed."""
    spec = spec_of(mixture, dd, height_d, max_spheres)
    start = time.perf_counter()
    packing = build_packing(spec, np.random.default_rng(seed))
    built = time.perf_counter() - start
    start = time.perf_counter()
    report = check(packing)
    checked = time.perf_counter() - start
    return {"mixture": mixture, "dd": dd, "height_d": height_d, "seed": seed,
            "command": command(spec, seed), "n": packing.n_spheres,
            "by_class": np.bincount(packing.size_class, minlength=len(spec.sizes.radii)).tolist(),
            "stop": packing.stop_reason, "build_s": built, "check_s": checked,
            "ok": report.ok, "problems": list(report.problems),
            "diagnosis": diagnose(packing, list(report.problems))}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dd", type=float, nargs="+", default=[3.0, 5.0, 20.0])
    parser.add_argument("--height", type=float, default=3.0, help="tube height in d")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--max-spheres", type=int, default=None)
    parser.add_argument("--mixtures", nargs="+", choices=sorted(MIXTURES),
                        default=["binary", "four"])
    parser.add_argument("--json", type=Path, help="add the rows to this JSON file")
    args = parser.parse_args(argv)
    m = machine()
    print(f"CPU: {m['cpu']} (family/model {m['cpu_family_model']}, {m['host_target']})")
    failed = 0
    rows = []
    for mixture in args.mixtures:
        for dd in args.dd:
            row = run_one(mixture, dd, args.height, args.seed, args.max_spheres)
            failed += not row["ok"]
            rows.append(row)
            verdict = "check() ok" if row["ok"] else "check() FAILED: " + "; ".join(
                row["problems"])
            print(f"{mixture} D/d = {dd:g}, H = {args.height:g} d, seed {args.seed}: "
                  f"{row['n']} spheres {row['by_class']} ({row['stop']}), build "
                  f"{row['build_s']:.1f} s, check {row['check_s']:.2f} s: {verdict}\n"
                  f"  {row['command']}", flush=True)
            for found in row["diagnosis"]:
                print(f"  sphere {found['sphere']} (r = {found['radius']:.6g}): supports "
                      f"{found['text']}")
    if args.json:
        write_rows(args.json, rows)
    return 1 if failed else 0


def _support_text(support: dict) -> str:
    """One support of a diagnosed sphere in words, with its gap (the JSON row's text)."""
    if "gap_over_smaller_radius" in support:
        return (f"sphere {support['support']} (r = {support['radius']:.6g}, gap "
                f"{support['gap_over_smaller_radius']:.2g} of the smaller radius)")
    if "wall" in support:
        return f"the {support['wall']} wall (gap {support['gap_over_radius']:.2g} r)"
    return f"id {support['support']}"


def _key(row: dict) -> tuple:
    return row["mixture"], row["dd"], row["height_d"], row["seed"], row["command"]


def write_rows(path: Path, rows: list[dict]) -> None:
    """Add rows to the JSON file at path (a bed's earlier row replaced), with the machine."""
    earlier = json.loads(path.read_text())["beds"] if path.exists() else []
    mine = {_key(row) for row in rows}
    beds = [row for row in earlier if _key(row) not in mine] + rows
    beds.sort(key=lambda row: (row["mixture"], row["dd"], row["height_d"], row["seed"]))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"machine": machine(), "date": time.strftime("%Y-%m-%d"),
                                "beds": beds}, indent=1) + "\n")


if __name__ == "__main__":
    sys.exit(main())
