"""Build one packing from the command line and write it for a look in ParaView or other tools.

    python -m packbed.pack --radius 0.05 --K 0 --seed 1 -o bed.h5
    python -m packbed.pack --radius 0.05 0.005 --fraction 0.76 0.24 --K 0.3 -o binary.h5
    python -m packbed.pack --config my.yaml [--case I] [--replica R] -o bed.h5

With --config, the packing is exactly the one a sweep of that config builds and analyses as case
I, replica R (its parameters, Hamaker adhesion included, and its seed
SeedSequence([base_seed, I, R])).

Writes FILE.h5 (datasets centers (N, 3) and radii (N,) at the root, in deposition order, inputs
and counts as attributes) and FILE.xdmf beside it, which ParaView opens directly.
"""

from __future__ import annotations

import argparse
import dataclasses
import shlex
import sys
import time
from pathlib import Path

import numpy as np

from packbed.check import check
from packbed.packing import (
    MOTION_MODELS,
    Box,
    ConstantAdhesion,
    DepositionError,
    DiscreteSizes,
    LogNormalSizes,
    PackingSpec,
    build_packing,
    memory_problem,
    parse_memory,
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
    parser.add_argument("--K", type=float, help="sphere-sphere adhesion (0..1, default 0)")
    parser.add_argument("--K-wall", type=float, help="sphere-wall adhesion: 0 or 1 (default 0)")
    parser.add_argument("--seed", type=int, help="random seed (default 0)")
    parser.add_argument(
        "--box",
        type=float,
        nargs=3,
        metavar=("LX", "LY", "H"),
        help="container and bed height (default: the unit cube)",
    )
    parser.add_argument("--max-spheres", type=int, help="stop after this many spheres")
    parser.add_argument("--max-memory", metavar="SIZE",
                        help="refuse a bed whose estimated memory is above SIZE (bytes, or e.g. "
                        "500MB, 2GiB; the memory available is always a limit)")
    parser.add_argument("--max-overflows", type=int, metavar="N",
                        help="drop up to N spheres in a row that would stick out above the bed "
                        "before it counts as full (default 0: full at the first; a monolayer in "
                        "a flat box needs a few hundred)")
    parser.add_argument("--max-events", type=int, metavar="N",
                        help="events a sphere may take to come to rest before the engine gives "
                        f"up with an error (default {PackingSpec.max_events_per_sphere})")
    parser.add_argument("--motion", choices=tuple(MOTION_MODELS),
                        help=f"the motion model (default {PackingSpec.motion})")
    parser.add_argument("--config", metavar="CONFIG.yaml",
                        help="build a packing of this sweep config instead (replaces the "
                             "options above)")
    parser.add_argument("--case", type=int, help="--config: the case index (default 0)")
    parser.add_argument("--replica", type=int, help="--config: the replica (default 0)")
    parser.add_argument("-o", "--output", required=True, metavar="FILE.h5")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing file")
    parser.add_argument("--no-check", action="store_true", help="skip the independent check")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    return parser


# The options that define a packing by hand, which --config replaces.
_HAND_OPTIONS = (
    "radius", "lognormal", "fraction", "K", "K_wall", "seed", "box", "max_spheres", "max_overflows",
    "max_events", "motion",
)


def _from_config(args) -> tuple[PackingSpec, np.random.Generator, dict]:
    """Spec, random stream and file attributes of packing (case, replica) of a sweep config."""
    from packbed.config import ConfigError, expand_cases, load_config
    from packbed.sweep import seed_entropy

    given = [f"--{name.replace('_', '-')}" for name in _HAND_OPTIONS
             if getattr(args, name) is not None]
    if given:
        raise ValueError(f"--config replaces {', '.join(given)}")
    try:
        cfg = load_config(Path(args.config))
        cases = expand_cases(cfg)
    except ConfigError as exc:
        raise ValueError(str(exc)) from None
    index = 0 if args.case is None else args.case
    if not 0 <= index < len(cases):
        raise ValueError(f"--case {index}: the config has cases 0..{len(cases) - 1}")
    case = cases[index]
    replica = 0 if args.replica is None else args.replica
    if not 0 <= replica < case.replicas:
        raise ValueError(f"--replica {replica}: case {index} has replicas "
                         f"0..{case.replicas - 1}")
    entropy = seed_entropy(cfg, case, replica)
    rng = np.random.default_rng(np.random.SeedSequence(entropy))
    attrs = {"seed_entropy": entropy, "config_source": cfg.source, "case": index,
             "length_unit": cfg.length_unit,
             "case_label": case.label, "replica": replica}
    spec = case.packing_spec()
    if args.max_memory is not None:
        spec = dataclasses.replace(spec, max_memory=parse_memory(args.max_memory))
    return spec, rng, attrs


def _spec(args) -> PackingSpec:
    if args.case is not None or args.replica is not None:
        raise ValueError("--case and --replica go with --config")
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
        box=Box(*(args.box or (1.0, 1.0, 1.0))),
        adhesion=ConstantAdhesion(args.K or 0.0, args.K_wall or 0.0),
        max_spheres=args.max_spheres,
        max_overflows=args.max_overflows or 0,
        **({} if args.max_events is None else {"max_events_per_sphere": args.max_events}),
        **({} if args.motion is None else {"motion": args.motion}),
        max_memory=None if args.max_memory is None else parse_memory(args.max_memory),
    )


def main(argv: list[str] | None = None) -> int:
    """Parse the arguments, build, check and write the packing; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        if args.config is not None:
            spec, rng, attrs = _from_config(args)
        else:
            spec = _spec(args)
            seed = args.seed or 0
            rng, attrs = np.random.default_rng(seed), {"seed": seed}
    except ValueError as exc:
        print(f"packbed.pack: {exc}", file=sys.stderr)
        return 2
    problem = memory_problem(spec)
    if problem is not None:
        print(f"packbed.pack: refused: {problem}", file=sys.stderr)
        return 2
    from packbed.io import LENGTH_UNIT, OutputExistsError, write_packing

    out = args.output
    if not Path(out).resolve().parent.is_dir():
        print(f"packbed.pack: {Path(out).parent} is not a directory: create it first",
              file=sys.stderr)
        return 2
    if not args.overwrite:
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
        packing = build_packing(spec, rng, progress=progress)
        report = None if args.no_check else check(packing)
    except DepositionError as exc:
        print(f"packbed.pack: {exc}. {report_hint(spec)}", file=sys.stderr)
        return 1
    except MemoryError as exc:
        # The estimate passed (it is checked above) but the machine ran out all the same.
        print(f"packbed.pack: out of memory ({exc or 'MemoryError'}) although the estimate "
              f"allowed it: {memory_problem(spec, available=0)}", file=sys.stderr)
        return 1
    if report is not None and not report.ok:
        print(
            "packbed.pack: the packing failed its check: " + "; ".join(report.problems),
            file=sys.stderr,
        )
        return 1
    command = shlex.join([sys.executable, "-m", "packbed.pack", *(argv or sys.argv[1:])])
    try:
        unit = attrs.pop("length_unit", LENGTH_UNIT)
        write_packing(out, packing, command=command, overwrite=args.overwrite, attrs=attrs,
                      length_unit=unit)
    except OutputExistsError as exc:
        print(f"packbed.pack: {exc}", file=sys.stderr)
        return 2
    counts = packing.status_counts()
    print(
        f"{packing.n_spheres} spheres ({', '.join(f'{n} {name}' for name, n in counts.items())}), "
        f"stopped: {packing.stop_reason}, "
        f"{packing.seconds:.2f} s deposition, {time.perf_counter() - started:.2f} s in all; "
        f"wrote {out} and {out.rsplit('.', 1)[0]}.xdmf"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
