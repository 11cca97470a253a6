"""Build one packing from the command line and write it for a look in ParaView or other tools.

    python -m packbed.pack --radii 0.05 --K 0 --seed 1 -o bed.h5
    python -m packbed.pack --radii 0.05 0.005 --fractions 0.76 0.24 --K 0.3 -o binary.h5
    python -m packbed.pack --config my.yaml [--case I] [--replica R] -o bed.h5

With --config, the packing is exactly the one a sweep of that config builds and analyses as case
I, replica R (its parameters, Hamaker adhesion included, and its seed
SeedSequence([base_seed, I, R])). The options that set parameters are made from the engine's
parameter tree (packbed.params): one per leaf, named by it, with its doc, unit and default.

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

from packbed import params as tree
from packbed.check import check
from packbed.packing import (
    DepositionError,
    PackingSpec,
    build_packing,
    memory_problem,
    report_hint,
)


def _scalar(text: str):
    """A command-line value as YAML would read it: an integer, a number or a string (the
    parameter's own check then accepts or refuses it, naming its key path)."""
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _help(f: dataclasses.Field) -> str:
    """An option's help from its leaf: doc, unit, what is allowed and the default."""
    unit = f" [{f.metadata['unit']}]" if f.metadata["unit"] != "1" else ""
    default = tree.default_of(f)
    shown = "required" if default is tree.REQUIRED else f"default {tree.show(default)}"
    return f"{f.metadata['doc']}{unit}; {f.metadata['check'].allowed} ({shown})"


def _variant_help(path: str, variant: type) -> str:
    """A variant option's help: the block's doc, each value it takes with its doc and unit, and
    the keys left at their defaults."""
    def unit(g: dataclasses.Field) -> str:
        return f" [{g.metadata['unit']}]" if g.metadata["unit"] != "1" else ""

    fields = dataclasses.fields(variant)
    taken = "; ".join(f"{g.name.upper()}: {g.metadata['doc']}{unit(g)}"
                      for g in fields if g.default is tree.REQUIRED)
    rest = ", ".join(f"{g.name} = {tree.show(tree.default_of(g))}{unit(g)}"
                     for g in fields if g.default is not tree.REQUIRED)
    return (f"{path}: {variant.__doc__.splitlines()[0]} {taken}"
            + (f"; the other keys at their defaults: {rest}" if rest else ""))


def spec_options() -> list[tuple[str, str, dataclasses.Field | type]]:
    """(option, key path, leaf field or variant dataclass) of every option that sets a
    PackingSpec parameter: one per leaf (--radii, --K, --lx, --max-spheres), named by it, and
    one per variant block taking its required leaves in order (--lognormal, --hamaker)."""
    out = []
    for f in dataclasses.fields(PackingSpec):
        if tree.is_block(f):
            for g in dataclasses.fields(f.metadata["block"]):
                out.append((_flag(g.name), tree.leaf_path(f.name, g), g))
            for name, variant in f.metadata["variants"].items():
                out.append((_flag(name), f"{f.name}.{name}", variant))
        else:
            out.append((_flag(f.name), tree.leaf_path("", f), f))
    return out


# Options of earlier versions, refused with their new names.
_RENAMED = {"--radius": "--radii", "--box": "--lx, --ly and --height"}


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m packbed.pack", description=__doc__.splitlines()[0]
    )
    for option, path, leaf in spec_options():
        if isinstance(leaf, type):
            required = [g for g in dataclasses.fields(leaf) if g.default is tree.REQUIRED]
            parser.add_argument(
                option, type=_scalar, nargs=len(required),
                metavar=tuple(g.name.upper() for g in required),
                help=_variant_help(path, leaf))
        else:
            parser.add_argument(option, type=_scalar,
                                nargs="+" if leaf.metadata["vector"] else None,
                                metavar=leaf.name.upper(), help=f"{path}: {_help(leaf)}")
    parser.add_argument("--seed", type=int, help="random seed (default 0)")
    parser.add_argument("--config", metavar="CONFIG.yaml",
                        help="build a packing of this sweep config instead (replaces the "
                             "options above but --max-memory)")
    parser.add_argument("--case", type=int, help="--config: the case index (default 0)")
    parser.add_argument("--replica", type=int, help="--config: the replica (default 0)")
    parser.add_argument("-o", "--output", required=True, metavar="FILE.h5",
                        help="the packing file to write (HDF5), with FILE.xdmf beside it")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing file")
    parser.add_argument("--no-check", action="store_true", help="skip the independent check")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    return parser


def _dest(option: str) -> str:
    return option[2:].replace("-", "_")


# The options that define a packing by hand, which --config replaces (a memory limit changes
# no packing).
_HAND_OPTIONS = (*(_dest(option) for option, _, _ in spec_options() if option != "--max-memory"),
                 "seed")


def _from_config(args) -> tuple[PackingSpec, np.random.Generator, dict]:
    """Spec, random stream and file attributes of packing (case, replica) of a sweep config."""
    from packbed.campaign import seed_entropy
    from packbed.config import ConfigError, expand_cases, load_config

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
        spec = dataclasses.replace(spec, max_memory=args.max_memory)
    return spec, rng, attrs


def _block(f: dataclasses.Field, args):
    """The value of block field f of PackingSpec from the options: its variant's, if that
    option is given, else the block of the leaf options given (the rest take their defaults)."""
    cls = f.metadata["block"]
    leaves = {g.name: getattr(args, g.name) for g in dataclasses.fields(cls)
              if getattr(args, g.name) is not None}
    for name, variant in f.metadata["variants"].items():
        values = getattr(args, name)
        if values is not None:
            if leaves:
                raise ValueError(f"{_flag(name)} replaces "
                                 + ", ".join(_flag(k) for k in leaves))
            required = [g.name for g in dataclasses.fields(variant)
                        if g.default is tree.REQUIRED]
            return variant(**dict(zip(required, values, strict=True)))
    if f.name == "sizes" and "radii" in leaves and "fractions" not in leaves:
        leaves["fractions"] = [1.0 / len(leaves["radii"])] * len(leaves["radii"])
    return cls(**leaves)


def _spec(args) -> PackingSpec:
    """The PackingSpec of the hand options: each leaf given, the others at their defaults
    (--radii without --fractions: equal fractions)."""
    if args.case is not None or args.replica is not None:
        raise ValueError("--case and --replica go with --config")
    kwargs = {}
    for f in dataclasses.fields(PackingSpec):
        if tree.is_block(f):
            kwargs[f.name] = _block(f, args)
        elif getattr(args, f.name) is not None:
            kwargs[f.name] = getattr(args, f.name)
    return PackingSpec(**kwargs)


def main(argv: list[str] | None = None) -> int:
    """Parse the arguments, build, check and write the packing; returns the exit status."""
    given = sys.argv[1:] if argv is None else argv
    for old, new in _RENAMED.items():
        if any(a == old or a.startswith(old + "=") for a in given):
            print(f"packbed.pack: {old} is now {new}", file=sys.stderr)
            return 2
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
    checked = ("check() passed (no overlap, inside the container, every sphere held)"
               if report is not None else "not checked (--no-check)")
    per_stage = packing.stage_counts()
    stages = ("" if per_stage.size == 1 else
              "; fed in stages: " + " then ".join(f"{n} spheres" for n in per_stage))
    print(
        f"{packing.n_spheres} spheres ({', '.join(f'{n} {name}' for name, n in counts.items())}"
        f"{stages}), stopped: {packing.stop_reason}, "
        f"{packing.seconds:.2f} s deposition, {time.perf_counter() - started:.2f} s in all; "
        f"{checked}; wrote {out} and {out.rsplit('.', 1)[0]}.xdmf"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
