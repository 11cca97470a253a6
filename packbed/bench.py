"""Deposition benchmark: one JSON line per case, JIT compile time left out.

    python -m packbed.bench                 # the four cases of issue 2, each in its own process
    python -m packbed.bench --case mono     # one case
    python -m packbed.bench --scaling       # spheres/s from 1e4 to 1e7 spheres
    python -m packbed.bench --memory        # peak memory of thin layers of fines (issue 9)
    python -m packbed.bench --refcounts     # reference-count operations left in the kernels
    python -m packbed.bench --compare-targets --case mono   # host vs generic, side by side

Each case runs in a fresh process so that peak_rss_mb is that case's own; bytes_per_sphere is the
growth of the resident set over the warmed-up interpreter, divided by the number of spheres. The
timed build is repeated (--repeat, default 3, 1 for the two largest cases) with the same seed:
spheres_per_s is from the median time, spheres_per_s_best from the shortest, since a shared
machine makes single timings vary by 10 % or more; spheres_per_cpu_s is from the median CPU time
of the process (cpu_seconds), which other jobs on the machine disturb less than wall time.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

from packbed.packing import (
    Box,
    ConstantAdhesion,
    DiscreteSizes,
    PackingSpec,
    Tube,
    build_packing,
    memory_estimate,
)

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
# Thin layers of 200,000 fines on a floor far wider than they cover (issue 9: the grids were
# dense over the box, 658 MB for r = 0.0005 and 58 GiB refused for r = 0.0001): the memory must
# follow the spheres. name: (sizes, K, box, max_spheres).
THIN = {
    "thin-r0.0005": (DiscreteSizes((0.0005,), (1.0,)), 0.0, Box(), 200_000),
    "thin-r0.0001": (DiscreteSizes((0.0001,), (1.0,)), 0.0, Box(), 200_000),
    "thin-r0.0001-wide": (DiscreteSizes((0.0001,), (1.0,)), 0.0, Box(10.0, 10.0, 1.0), 200_000),
}
# The inertial model (motion: inertial, released at the top) on the mono and binary cases.
INERTIAL = {"mono-inertial": CASES["mono"], "binary-inertial": CASES["binary"]}
# The mono case in a tube of the unit cube's cross-section area (D = 2 / sqrt(pi)): spheres/s in
# a tube against the box (issue 14: within 1.5 times). name: (sizes, K, container, max_spheres).
TUBES = {
    "mono-tube": (DiscreteSizes((0.01,), (1.0,)), 0.0, Tube(diameter=2.0 / math.sqrt(math.pi),
                                                          height=1.0), None),
}
CONTAINERS = {**THIN, **TUBES}
ALL = {**CASES, **SCALING, **{name: case[:2] for name, case in CONTAINERS.items()}, **INERTIAL}
# Cases that take a minute or more: timed once unless --repeat says otherwise.
LARGE = {"four-fraction", "mono-1e7", *INERTIAL}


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
    box, max_spheres = CONTAINERS[name][2:] if name in CONTAINERS else (Box(), None)
    repeat = repeat or (1 if name in LARGE else 3)
    adhesion = ConstantAdhesion(k)
    motion = "inertial" if name in INERTIAL else "quasistatic"
    warm = PackingSpec(sizes=sizes, box=box, adhesion=adhesion, max_spheres=200, motion=motion)
    build_packing(warm, np.random.default_rng(seed))
    base_mb = _current_rss_mb()
    spec = PackingSpec(sizes=sizes, box=box, adhesion=adhesion, max_spheres=max_spheres,
                       motion=motion)
    seconds, walls, cpus = [], [], []
    packing = None
    for _ in range(repeat):
        del packing  # one packing alive at a time, so the peak is one packing's
        started, cpu_started = time.perf_counter(), time.process_time()
        packing = build_packing(spec, np.random.default_rng(seed))
        cpus.append(time.process_time() - cpu_started)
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
        # CPU time of the process: on a shared machine less disturbed by other jobs than wall time
        "cpu_seconds": round(float(np.median(cpus)), 4),
        "spheres_per_cpu_s": round(packing.n_spheres / float(np.median(cpus))),
        "K": k,
        "motion": motion,
        "radii": list(sizes.radii),
        "container": type(box).__name__,
        "box": box.as_array().tolist(),  # the container's bounding box (lx, ly, height)
        "estimated_bytes_per_sphere": round(memory_estimate(spec).bytes / packing.n_spheres, 1),
        "machine": machine(),
    }


def machine() -> dict:
    """What a figure was measured on: CPU model, the compile target numba used, versions. Figures
    from different CPUs or targets are not comparable (issue 9)."""
    import platform

    import llvmlite
    import numba
    from llvmlite import binding

    model, family = platform.processor() or "unknown", "?"
    try:
        with open("/proc/cpuinfo") as cpuinfo:
            first = cpuinfo.read().split("\n\n")[0]
        fields = {
            key.strip(): value.strip()
            for key, value in (line.split(":", 1) for line in first.splitlines() if ":" in line)
        }
        model = fields.get("model name", model)
        family = f"{fields.get('cpu family', '?')}/{fields.get('model', '?')}"
    except OSError:
        pass
    return {
        "cpu": model,
        "cpu_family_model": family,
        "host_target": binding.get_host_cpu_name(),
        "compile_target": numba.config.CPU_NAME or binding.get_host_cpu_name(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "llvmlite": llvmlite.__version__,
    }


# CPUs the reference-count guard compiles for (compile only: code for a CPU this one is not is
# never run). "host" is this machine's own target.
REFCOUNT_TARGETS = (
    "host", "generic", "haswell", "skylake-avx512", "icelake-server", "znver2", "znver3", "znver4"
)
# Set in the child process that --refcounts starts for one target with an empty numba cache.
_FRESH_CACHE = "PACKBED_BENCH_FRESH_NUMBA_CACHE"
# What LLVM says of a CPU name it does not know (e.g. znver4 before LLVM 16, numba < 0.62): it
# would compile generic code, so that target is reported as unknown rather than inspected.
_UNKNOWN_CPU = "is not a recognized processor for this target"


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
    per call rather than per pass of a loop; calls counts the calls of other packbed functions
    that were not inlined (each keeps the caller's counts). The kernel is compiled for its
    argument types without running, so any CPU target can be inspected; numba shows no code for
    functions loaded from its cache, so this needs an empty NUMBA_CACHE_DIR."""
    from packbed.kernels.filling import deposit
    from packbed.packing import deposit_signature

    deposit.compile(deposit_signature(PackingSpec(sizes=CASES["binary"][0])))
    counts: dict[str, dict[str, int]] = {}
    for ir in deposit.inspect_llvm().values():
        for definition in re.split(r"\n(?=define )", ir):
            match = re.match(r"define [^@]*@_ZN(\S+?)\(", definition)
            name = _demangled_path(match.group(1)) if match else ""
            if name.startswith("packbed."):
                entry = counts.setdefault(
                    name, {"incref": 0, "decref": 0, "incref_after_entry": 0, "calls": 0}
                )
                entry["incref"] += definition.count("call void @NRT_incref(")
                entry["decref"] += definition.count("call void @NRT_decref(")
                first_branch = re.search(r"\n  (br|ret|switch) ", definition)
                later = definition[first_branch.end():] if first_branch else ""
                entry["incref_after_entry"] += later.count("call void @NRT_incref(")
                entry["calls"] += len(re.findall(r"call [^@]*@_ZN7packbed", definition))
    return counts


def refcounts_by_target(
    targets=REFCOUNT_TARGETS, keep_caches: str | None = None
) -> dict[str, dict]:
    """kernel_refcounts() for each CPU target, each in a child process with an empty numba cache
    and NUMBA_CPU_NAME set (with NUMBA_CPU_FEATURES empty: the named CPU's own features), as many
    at a time as there are cores. A target this LLVM does not know gives {"unknown_cpu": why}.
    With keep_caches, each target's cache is keep_caches/<target> (emptied first) and is kept: a
    later process with that NUMBA_CACHE_DIR and NUMBA_CPU_NAME loads the code instead of
    compiling it again (the tests run the generic target's packings so)."""
    from concurrent.futures import ThreadPoolExecutor

    from llvmlite import binding

    def inspect(target: str, caches: str) -> dict:
        env = {**_target_environment(target, os.path.join(caches, target)), _FRESH_CACHE: "1"}
        done = subprocess.run(
            [sys.executable, "-m", "packbed.bench", "--refcounts"],
            env=env, capture_output=True, text=True, check=False,
        )
        if _UNKNOWN_CPU in done.stderr:
            llvm = ".".join(map(str, binding.llvm_version_info))
            return {"unknown_cpu": f"LLVM {llvm} does not know the CPU {target}"}
        if done.returncode:
            raise RuntimeError(f"--refcounts for target {target} failed:\n{done.stderr}")
        return json.loads(done.stdout)

    with tempfile.TemporaryDirectory() as scratch, ThreadPoolExecutor(os.cpu_count()) as pool:
        caches = keep_caches or scratch
        for target in targets:
            shutil.rmtree(os.path.join(caches, target), ignore_errors=True)
        found = pool.map(lambda target: inspect(target, caches), targets)
        return dict(zip(targets, found, strict=True))


def _print_refcounts(targets, keep_caches: str | None) -> int:
    """Print {"refcounts": {target: {"machine": ..., "kernels": ...}}} (JSON, one line)."""
    if os.environ.get(_FRESH_CACHE):
        print(json.dumps({"machine": machine(), "kernels": kernel_refcounts()}), flush=True)
        return 0
    print(json.dumps({"refcounts": refcounts_by_target(targets, keep_caches)}), flush=True)
    return 0


def _target_environment(target: str, cache_dir: str) -> dict:
    """Environment of a child process that compiles for target ("host": this CPU) into its own
    numba cache (a cache holds one target's code)."""
    env = {**os.environ, "NUMBA_CACHE_DIR": cache_dir}
    env.pop("NUMBA_CPU_NAME", None)
    env.pop("NUMBA_CPU_FEATURES", None)
    if target != "host":
        env.update(NUMBA_CPU_NAME=target, NUMBA_CPU_FEATURES="")
    return env


def compare_targets(name: str, targets: tuple[str, ...], rounds: int, seed: int) -> list[dict]:
    """Run one case compiled for each target (host and generic by default), the targets
    alternating over `rounds` rounds in one run, so that the figures are side by side on one
    machine at one time; each child compiles once (left out of its timing) and builds `repeat`
    times."""
    lines = []
    with tempfile.TemporaryDirectory() as caches:
        for round_ in range(rounds):
            for target in targets:
                env = _target_environment(target, os.path.join(caches, target))
                done = subprocess.run(
                    [sys.executable, "-m", "packbed.bench", "--case", name, "--seed", str(seed)],
                    env=env, capture_output=True, text=True, check=True,
                )
                line = json.loads(done.stdout)
                line["target_requested"] = target
                line["round"] = round_
                lines.append(line)
                print(json.dumps(line), flush=True)
    return lines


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
    parser.add_argument("--memory", action="store_true",
                        help="run the thin-layer cases (" + ", ".join(THIN) + "): peak memory")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeat", type=int, default=None,
                        help="timed builds per case (default 3; 1 for the two largest)")
    parser.add_argument("--refcounts", action="store_true",
                        help="print the reference-count operations left in the kernels for each "
                        "CPU target (JSON; compiles them afresh, about 20 s per target)")
    parser.add_argument("--keep-caches", metavar="DIR",
                        help="with --refcounts: keep each target's compiled kernels in "
                        "DIR/<target>, a numba cache (NUMBA_CACHE_DIR) that a later run for that "
                        "target (NUMBA_CPU_NAME) loads instead of compiling")
    parser.add_argument("--target", action="append", choices=REFCOUNT_TARGETS,
                        help="with --refcounts or --compare-targets: a CPU target to compile "
                        "for (repeatable; default: all of " + ", ".join(REFCOUNT_TARGETS)
                        + " for --refcounts, host and generic for --compare-targets)")
    parser.add_argument("--compare-targets", action="store_true",
                        help="run the case (default mono) compiled for each --target (default: "
                        "host and generic), alternating, --rounds times: one JSON line each")
    parser.add_argument("--rounds", type=int, default=3, help="with --compare-targets")
    args = parser.parse_args(argv)
    if args.rounds < 1:
        parser.error(f"--rounds must be at least 1, got {args.rounds}")
    if args.compare_targets:
        targets = tuple(args.target or ("host", "generic"))
        compare_targets((args.case or ["mono"])[0], targets, args.rounds, args.seed)
        return 0
    if args.repeat is not None and args.repeat < 1:
        parser.error(f"--repeat must be at least 1, got {args.repeat}")
    if args.refcounts:
        return _print_refcounts(tuple(args.target or REFCOUNT_TARGETS), args.keep_caches)
    names = args.case or (
        sorted(SCALING) if args.scaling else list(THIN) if args.memory else list(CASES)
    )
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
