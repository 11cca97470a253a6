"""Build one packing from the command line and write it for a look in ParaView or other tools.

    python -m packbed.pack --radius 0.05 --K 0 --seed 1 -o bed.h5
    python -m packbed.pack --radius 0.05 0.005 --fraction 0.76 0.24 --K 0.3 -o binary.h5

Writes FILE.h5 (datasets centers (N, 3) and radii (N,) at the root, in deposition order, inputs
and counts as attributes) and FILE.xdmf beside it, which ParaView opens directly.
"""

from __future__ import annotations

import argparse
import shlex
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
    report_hint,
)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m packbed.pack", description=__doc__.splitlines()[0]
    )
    sizes = parser.add_mutually_exclusive_group()
    sizes.add_argument(
        "--radius",
        type=float,
        nargs="+",
        metavar="R",
        help="radii of the size fractions (default: 0.05)",
    )
    sizes.add_argument(
        "--lognormal",
        type=float,
        nargs=4,
        metavar=("MEDIAN", "SIGMA", "RMIN", "RMAX"),
        help="log-normal radii by volume, truncated to [RMIN, RMAX]",
    )
    parser.add_argument(
        "--fraction",
        type=float,
        nargs="+",
        metavar="F",
        help="solid volume fraction of each radius (default: equal)",
    )
    parser.add_argument("--K", type=float, default=0.0, help="sphere-sphere adhesion (0..1)")
    parser.add_argument("--K-wall", type=float, default=0.0, help="sphere-wall adhesion (0..1)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument(
        "--box",
        type=float,
        nargs=3,
        default=(1.0, 1.0, 1.0),
        metavar=("LX", "LY", "H"),
        help="container and bed height (unit cube)",
    )
    parser.add_argument("--max-spheres", type=int, help="stop after this many spheres")
    parser.add_argument("--max-overflows", type=int, default=0, metavar="N",
                        help="drop up to N spheres in a row that would stick out above the bed "
                        "before it counts as full (default 0: full at the first; a monolayer in "
                        "a flat box needs a few hundred)")
    parser.add_argument("-o", "--output", required=True, metavar="FILE.h5")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing file")
    parser.add_argument("--no-check", action="store_true", help="skip the independent check")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    return parser


def _spec(args) -> PackingSpec:
    if args.lognormal is not None:
        if args.fraction is not None:
            raise ValueError("--fraction goes with --radius, not with --lognormal")
        sizes = LogNormalSizes(*args.lognormal)
    else:
        radii = tuple(args.radius or (0.05,))
        fractions = tuple(args.fraction or [1.0 / len(radii)] * len(radii))
        sizes = DiscreteSizes(radii, fractions)
    return PackingSpec(
        sizes=sizes,
        box=Box(*args.box),
        adhesion=ConstantAdhesion(args.K, args.K_wall),
        max_spheres=args.max_spheres,
        max_overflows=args.max_overflows,
    )


def main(argv: list[str] | None = None) -> int:
    """Parse the arguments, build, check and write the packing; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        spec = _spec(args)
    except ValueError as exc:
        print(f"packbed.pack: {exc}", file=sys.stderr)
        return 2
    from packbed.io import OutputExistsError, write_packing

    out = args.output
    if not args.overwrite:
        from pathlib import Path

        for path in (Path(out), Path(out).with_suffix(".xdmf")):
            if path.exists():
                print(
                    f"packbed.pack: {path} exists (use --overwrite to replace it)", file=sys.stderr
                )
                return 2
    started = time.perf_counter()

    def progress(n: int, seconds: float) -> None:
        if not args.quiet:
            rate = n / seconds if seconds > 0 else 0.0
            print(
                f"  {n:>12,d} spheres  {seconds:8.1f} s  {rate:>10,.0f} spheres/s",
                file=sys.stderr,
                flush=True,
            )

    try:
        packing = build_packing(spec, np.random.default_rng(args.seed), progress=progress)
    except DepositionError as exc:
        print(f"packbed.pack: {exc}. {report_hint()}", file=sys.stderr)
        return 1
    if not args.no_check:
        report = check(packing)
        if not report.ok:
            print(
                "packbed.pack: the packing failed its check: " + "; ".join(report.problems),
                file=sys.stderr,
            )
            return 1
    command = shlex.join([sys.executable, "-m", "packbed.pack", *(argv or sys.argv[1:])])
    try:
        write_packing(
            out, packing, command=command, overwrite=args.overwrite, attrs={"seed": args.seed}
        )
    except OutputExistsError as exc:
        print(f"packbed.pack: {exc}", file=sys.stderr)
        return 2
    counts = packing.status_counts()
    print(
        f"{packing.n_spheres} spheres ({counts['rested']} rested, {counts['stuck']} stuck, "
        f"{counts['bottom']} on the bottom), stopped: {packing.stop_reason}, "
        f"{packing.seconds:.2f} s deposition, {time.perf_counter() - started:.2f} s in all; "
        f"wrote {out} and {out.rsplit('.', 1)[0]}.xdmf"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
