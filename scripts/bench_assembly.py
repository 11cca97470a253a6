"""Rank 0's final assembly at scale: 100,000 short packings from 16 ranks (docs/performance.md).

Computing 100,000 packings takes hours on two cores, so this fills the checkpoint store as a
16-rank run would have left it: N records in 16 logs, written by CheckpointStore.save from 16
processes, each record with the arrays of one of a few real packings of the config. Then it runs
the sweep with --resume, which finds every packing and only assembles the results file. Printed:
the time to save the records (fsync each), the store's file count and size, and for the assembly,
in one process and under `mpiexec -n RANKS`, the wall time and rank 0's peak memory.

    python scripts/bench_assembly.py [--packings 100000] [--ranks 16] [--dir /tmp/bench]
"""

from __future__ import annotations

import argparse
import multiprocessing
import resource
import shutil
import subprocess
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

from packbed import __version__, campaign, sweep
from packbed.config import config_fingerprint, expand_cases, load_config
from packbed.io import CheckpointStore, read_results

CONFIG = """\
name: assembly
replicas: {n}
box: {{lx: 1.5, ly: 1.5, height: 1.5}}
sizes: {{radii: [0.1]}}
analysis: {{n_points: 51}}
"""
DISTINCT = 8  # real packings whose arrays the records repeat


def _fill_log(directory: Path, config: Path, n: int, ranks: int, rank: int) -> None:
    """Rank rank's log: its share of the N records, as the rank would have saved them."""
    cfg = load_config(config)
    case = expand_cases(cfg)[0]
    built = [campaign.build_and_analyse(cfg, case, r)[1:] for r in range(DISTINCT)]
    store = CheckpointStore.for_output(directory / "out.h5")
    store.start_log(0, rank)
    for replica in range(rank, n, ranks):
        arrays, meta = built[replica % DISTINCT]
        store.save(0, replica, {**meta, "replica": replica, "rank": rank, "session": 0}, arrays)


def fill(directory: Path, config: Path, n: int, ranks: int) -> float:
    """Write the store of a finished-but-not-assembled run, one process per rank as in a real
    run (their fsyncs overlap); return the seconds of the saves."""
    cfg = load_config(config)
    store = CheckpointStore.for_output(directory / "out.h5")
    store.create({"packbed_version": __version__, "config_fingerprint": config_fingerprint(cfg),
                  "config_source": cfg.source, "n_packings": n,
                  "sessions": [{"started": datetime.now(timezone.utc).isoformat(),
                                "n_ranks": ranks, "slurm_job_id": ""}]})
    started = time.perf_counter()
    with multiprocessing.get_context("spawn").Pool(ranks) as pool:
        pool.starmap(_fill_log, [(directory, config, n, ranks, rank) for rank in range(ranks)])
    return time.perf_counter() - started


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--packings", type=int, default=100_000)
    parser.add_argument("--ranks", type=int, default=16)
    parser.add_argument("--dir", type=Path, default=Path("/tmp/packbed-bench-assembly"))
    args = parser.parse_args()
    shutil.rmtree(args.dir, ignore_errors=True)
    args.dir.mkdir(parents=True)
    config = args.dir / "assembly.yaml"
    config.write_text(CONFIG.format(n=args.packings))
    seconds = fill(args.dir, config, args.packings, args.ranks)
    store = CheckpointStore.for_output(args.dir / "out.h5")
    size = sum(p.stat().st_size for p in store.files())
    print(f"saved {args.packings:,} records in {seconds:.1f} s "
          f"from {args.ranks} processes ({args.packings / seconds:,.0f} per s, fsync each); store: "
          f"{len(list(store.directory.iterdir()))} files, {size / 1e6:,.1f} MB")
    shutil.copytree(store.directory, args.dir / "copy.partial")

    started = time.perf_counter()
    code = sweep.main([str(config), "-o", str(args.dir / "out.h5"), "--resume", "-q"])
    wall = time.perf_counter() - started
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    assert code == sweep.EXIT_OK, code
    assert read_results(args.dir / "out.h5")["/run@attrs"]["n_packings_this_session"] == 0
    print(f"assembly in one process: {wall:.1f} s, peak memory {peak:,.0f} MB (this process, "
          f"not the fill's), results file {(args.dir / 'out.h5').stat().st_size / 1e6:.1f} MB")

    (args.dir / "copy.partial").rename(args.dir / "mpi.h5.partial")
    started = time.perf_counter()
    done = subprocess.run(
        ["mpiexec", "-n", str(args.ranks), "/usr/bin/time", "-f", "maxrss %M", sys.executable,
         "-m", "packbed.sweep", str(config), "-o", str(args.dir / "mpi.h5"), "--resume", "-q"],
        capture_output=True, text=True, check=True)
    wall = time.perf_counter() - started
    peaks = sorted(int(line.split()[1]) / 1024 for line in done.stderr.splitlines()
                   if line.startswith("maxrss"))
    print(f"assembly under mpiexec -n {args.ranks}: {wall:.1f} s from launch to exit; peak memory "
          f"per rank {peaks[0]:,.0f} to {peaks[-1]:,.0f} MB (the largest is rank 0's)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
