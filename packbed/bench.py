"""Deposition benchmark: one JSON line per case, JIT compile time left out.

    python -m packbed.bench                 # the four cases of issue 2, each in its own process
    python -m packbed.bench --case mono     # one case
    python -m packbed.bench --scaling       # spheres/s from 1e4 to 1e7 spheres
    python -m packbed.bench --refcounts     # reference-count operations left in the kernels

Each case runs in a fresh process so that peak_rss_mb is that case's own; bytes_per_sphere is the
growth of the resident set over the warmed-up interpreter, divided by the number of spheres. The
timed build is repeated (--repeat, default 3, 1 for the two largest cases) with the same seed:
spheres_per_s is from the median time, spheres_per_s_best from the shortest, since a shared
machine makes single timings vary by 10 % or more.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import subprocess
import sys
import tempfile
import time

import numpy as np

from packbed.packing import Box, ConstantAdhesion, DiscreteSizes, PackingSpec, build_packing

_R1 = 0.05
CASES = {
    "mono": (DiscreteSizes((0.01,), (1.0,)), 0.0),
    "mono-k0.3": (DiscreteSizes((0.01,), (1.0,)), 0.3),
    "binary": (DiscreteSizes((_R1, _R1 / 10), (0.76, 0.24)), 0.0),
    "four-fraction": (DiscreteSizes((_R1, _R1 / 10, _R1 / 20, _R1 / 30), (0.25,) * 4), 0.3),
}
# Monodisperse K = 0 beds of about 1e4 ... 1e7 spheres in the unit cube (N ~ 0.55 / (4/3 pi r^3)).
SCALING = {
    f"mono-1e{k}": (DiscreteSizes((0.01 * (10**k / 1.3e5) ** (-1 / 3),), (1.0,)), 0.0)
    for k in (4, 5, 6, 7)
}
ALL = {**CASES, **SCALING}
# Cases that take a minute or more: timed once unless --repeat says otherwise.
LARGE = {"four-fraction", "mono-1e7"}


def _rss_mb() -> float:
    """Peak resident set of this process so far, in MB (Linux reports kB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _current_rss_mb() -> float:
    with open("/proc/self/statm") as statm:
        pages = int(statm.read().split()[1])
    return pages * resource.getpagesize() / 2**20


def run_case(name: str, seed: int = 0, repeat: int | None = None) -> dict:
    """Build the named case after a small warm-up packing (which compiles the kernels)."""
    sizes, k = ALL[name]
    repeat = repeat or (1 if name in LARGE else 3)
    adhesion = ConstantAdhesion(k)
    warm = PackingSpec(sizes=sizes, adhesion=adhesion, max_spheres=200)
    build_packing(warm, np.random.default_rng(seed))
    base_mb = _current_rss_mb()
    spec = PackingSpec(sizes=sizes, box=Box(), adhesion=adhesion)
    seconds, walls = [], []
    packing = None
    for _ in range(repeat):
        del packing  # one packing alive at a time, so the peak is one packing's
        started = time.perf_counter()
        packing = build_packing(spec, np.random.default_rng(seed))
        walls.append(time.perf_counter() - started)
        seconds.append(packing.seconds)
    peak_mb = _rss_mb()
    median = float(np.median(seconds))
    return {
        "case": name,
        "n_spheres": packing.n_spheres,
        "seconds": round(median, 4),
        "spheres_per_s": round(packing.n_spheres / median),
        "spheres_per_s_best": round(packing.n_spheres / min(seconds)),
        "repeats": repeat,
        "peak_rss_mb": round(peak_mb, 1),
        "bytes_per_sphere": round((peak_mb - base_mb) * 2**20 / packing.n_spheres, 1),
        "events_per_sphere": round(packing.counters["events"] / packing.n_spheres, 2),
        "wall_seconds": round(float(np.median(walls)), 3),
        "K": k,
        "radii": list(sizes.radii),
    }


# Set in the child process that --refcounts starts with an empty numba cache.
_FRESH_CACHE = "PACKBED_BENCH_FRESH_NUMBA_CACHE"


def _demangled_path(mangled: str) -> str:
    """Dotted path of an Itanium-mangled numba function name ('7packbed7kernels...B3v..')."""
    parts, i = [], 0
    while i < len(mangled) and mangled[i].isdigit():
        j = i
        while mangled[j].isdigit():
            j += 1
        length = int(mangled[i:j])
        parts.append(mangled[j : j + length])
        i = j + length
    return ".".join(parts)


def kernel_refcounts() -> dict[str, dict[str, int]]:
    """Calls of NRT_incref and NRT_decref (numba's atomic reference counts) left in the optimised
    code of the deposition kernel, per packbed function in it (inlined callees count in their
    caller); incref_after_entry leaves out those of the function's first block, which run once
    per call rather than per pass of a loop. Needs the kernels compiled in this process: numba
    shows no code for functions loaded from its cache, so main runs this with an empty
    NUMBA_CACHE_DIR."""
    from packbed.kernels.deposition import deposit

    build_packing(PackingSpec(sizes=CASES["mono"][0], max_spheres=50), np.random.default_rng(0))
    counts: dict[str, dict[str, int]] = {}
    for ir in deposit.inspect_llvm().values():
        for definition in re.split(r"\n(?=define )", ir):
            match = re.match(r"define [^@]*@_ZN(\S+?)\(", definition)
            name = _demangled_path(match.group(1)) if match else ""
            if name.startswith("packbed."):
                entry = counts.setdefault(
                    name, {"incref": 0, "decref": 0, "incref_after_entry": 0}
                )
                entry["incref"] += definition.count("call void @NRT_incref(")
                entry["decref"] += definition.count("call void @NRT_decref(")
                first_branch = re.search(r"\n  (br|ret|switch) ", definition)
                later = definition[first_branch.end():] if first_branch else ""
                entry["incref_after_entry"] += later.count("call void @NRT_incref(")
    return counts


def _print_refcounts() -> int:
    """Print {"refcounts": kernel_refcounts()} from a child process with an empty numba cache."""
    if os.environ.get(_FRESH_CACHE):
        print(json.dumps({"refcounts": kernel_refcounts()}), flush=True)
        return 0
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache, _FRESH_CACHE: "1"}
        command = [sys.executable, "-m", "packbed.bench", "--refcounts"]
        return subprocess.run(command, env=env, check=False).returncode


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m packbed.bench", description=__doc__.splitlines()[0]
    )
    parser.add_argument(
        "--case",
        choices=sorted(ALL),
        action="append",
        help="case to run (repeatable; default: the four issue-2 cases)",
    )
    parser.add_argument("--scaling", action="store_true", help="run the 1e4..1e7 series")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeat", type=int, default=None,
                        help="timed builds per case (default 3; 1 for the two largest)")
    parser.add_argument("--refcounts", action="store_true",
                        help="print the reference-count operations left in the kernels (JSON; "
                        "compiles them afresh, about 20 s)")
    args = parser.parse_args(argv)
    if args.repeat is not None and args.repeat < 1:
        parser.error(f"--repeat must be at least 1, got {args.repeat}")
    if args.refcounts:
        return _print_refcounts()
    names = args.case or (sorted(SCALING) if args.scaling else list(CASES))
    if len(names) == 1:
        print(json.dumps(run_case(names[0], args.seed, args.repeat)), flush=True)
        return 0
    for name in names:  # one process per case: each peak RSS is the case's own
        command = [sys.executable, "-m", "packbed.bench", "--case", name, "--seed", str(args.seed)]
        if args.repeat is not None:
            command += ["--repeat", str(args.repeat)]
        done = subprocess.run(command, check=False)
        if done.returncode:
            return done.returncode
    return 0


if __name__ == "__main__":
    sys.exit(main())
