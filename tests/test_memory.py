"""Memory follows the bed, not the container: grids grown with the bed, refusal before work."""

import tracemalloc

import numpy as np
import pytest

import packbed.packing as packing_module
from packbed import campaign, sweep
from packbed.analysis import analyse, assembly_bytes, packing_memory, result_bytes
from packbed.check import check
from packbed.config import ConfigError, config_fingerprint, expand_cases, load_config
from packbed.kernels import grid
from packbed.pack import main as pack_main
from packbed.packing import (
    Box,
    ConstantAdhesion,
    DiscreteSizes,
    MemoryLimitError,
    PackingSpec,
    build_packing,
    format_bytes,
    memory_estimate,
    memory_problem,
    parse_memory,
)


def _record_grids(monkeypatch):
    """Wrap the deposition kernel to record (layout, head, column_top) of each call."""
    seen = []
    real = packing_module._fill.deposit

    def deposit(*args):
        seen.append((args[17].copy(), args[18].size, args[19].size))
        return real(*args)

    monkeypatch.setattr(packing_module._fill, "deposit", deposit)
    return seen


def test_a_thin_bed_on_a_wide_floor_allocates_little(monkeypatch):
    """20,000 fines on a 2 x 2 floor, 1 high: a grid dense over the box would have 7.8e9 cells
    of 4 bytes (cells of 2 diameters); the grids must hold a few bytes per sphere plus the
    columns' floor of _FLOOR_CELLS_MIN."""
    seen = _record_grids(monkeypatch)
    spec = PackingSpec(sizes=DiscreteSizes((0.0002,), (1.0,)), box=Box(2.0, 2.0, 1.0),
                       max_spheres=20_000)
    packing = build_packing(spec, np.random.default_rng(1))
    assert packing.n_spheres == 20_000
    layout, head_cells, columns = seen[-1]
    assert layout[0, grid.NZ] >= 100  # the box is over a hundred (coarse) layers high
    assert layout[0, grid.NZ_ALLOC] <= 3  # of which the bed needs a few
    grid_bytes = 4 * head_cells + 8 * columns
    assert grid_bytes <= 20 * 20_000 + 12 * packing_module._FLOOR_CELLS_MIN
    estimate = memory_estimate(spec)
    assert estimate.spheres == 20_000
    assert grid_bytes <= estimate.grid_bytes


def test_the_grid_grows_with_the_bed_and_leaves_no_trace(monkeypatch):
    """Layers allocated as the bed rises (several growths) give the packing of grids allocated
    over the whole box at once."""
    spec = PackingSpec(sizes=DiscreteSizes((0.05, 0.01), (0.6, 0.4)), box=Box(0.5, 0.5, 1.2),
                       adhesion=ConstantAdhesion(0.2))
    seen = _record_grids(monkeypatch)
    grown = build_packing(spec, np.random.default_rng(8))
    allocated = [layout[:, grid.NZ_ALLOC].tolist() for layout, _, _ in seen]
    assert len({tuple(a) for a in allocated}) >= 3, allocated
    assert allocated[-1] <= seen[-1][0][:, grid.NZ].tolist()
    monkeypatch.setattr(packing_module, "_grid_margin", lambda spec: spec.box.height)
    seen.clear()
    whole = build_packing(spec, np.random.default_rng(8))
    assert len(seen) == 1
    assert np.all(seen[0][0][:, grid.NZ_ALLOC] == seen[0][0][:, grid.NZ])
    np.testing.assert_array_equal(grown.centers, whole.centers)
    np.testing.assert_array_equal(grown.supports, whole.supports)


def _deposit_must_not_run(monkeypatch):
    def deposit(*args):
        raise AssertionError("the kernel ran for a refused packing")

    monkeypatch.setattr(packing_module._fill, "deposit", deposit)


def test_a_bed_over_max_memory_is_refused_before_any_work(monkeypatch):
    _deposit_must_not_run(monkeypatch)
    spec = PackingSpec(sizes=DiscreteSizes((0.01,), (1.0,)), max_memory=10**6)
    with pytest.raises(MemoryLimitError) as refused:
        build_packing(spec, np.random.default_rng(0))
    message = str(refused.value)
    assert "\n" not in message
    estimate = memory_estimate(spec)
    assert f"an estimated {estimate.spheres:,} spheres" in message
    assert "more than max_memory = 1 MB" in message
    assert memory_problem(PackingSpec(sizes=spec.sizes, max_memory=10**9)) is None


def test_a_bed_larger_than_the_machine_is_refused(monkeypatch):
    """Fines filling the unit cube: 1.4e11 spheres, terabytes, against the available memory."""
    _deposit_must_not_run(monkeypatch)
    spec = PackingSpec(sizes=DiscreteSizes((0.0001,), (1.0,)))
    with pytest.raises(MemoryError, match=r"needs about [0-9.]+ TB .* of memory available"):
        build_packing(spec, np.random.default_rng(0))
    assert "available" in memory_problem(spec, available=10**9)
    assert memory_problem(spec, available=10**15) is None


def test_pack_refuses_with_one_line(tmp_path, capsys, monkeypatch):
    _deposit_must_not_run(monkeypatch)
    out = tmp_path / "bed.h5"
    for extra, limit in ((["--max-memory", "2MiB"], "max_memory = 2.1 MB"), ([], "available")):
        code = pack_main(["--radii", "0.0001", "--max-spheres", "10000000000", *extra,
                          "-o", str(out), "--quiet"])
        err = capsys.readouterr().err
        assert code == 2
        (line,) = err.splitlines()
        assert line.startswith("packbed.pack: refused: the packing needs about ")
        assert "an estimated 10,000,000,000 spheres" in line
        assert limit in line
        assert not out.exists()


def test_memory_sizes_parse_with_units():
    assert parse_memory("512MB") == 512 * 10**6
    assert parse_memory("2 GiB") == 2 * 2**30
    assert parse_memory("1.5e9") == 1_500_000_000
    assert parse_memory(4096) == 4096
    for bad in ("2 XB", "-1GB", "", "0.1", "1.2.3", "."):
        with pytest.raises(ValueError, match="is not a memory size"):
            parse_memory(bad)
    with pytest.raises(ValueError, match="max_memory"):
        PackingSpec(max_memory=0)


def test_the_sweep_config_takes_max_memory_with_units():
    cfg = load_config("stopping: {max_spheres: 100, max_memory: 5 MB}\n")
    (case,) = expand_cases(cfg)
    assert case.packing_spec().max_memory == 5 * 10**6
    # A limit refuses packings but changes none: a sweep resumes under another one.
    assert config_fingerprint(cfg) == config_fingerprint(load_config("stopping: "
                                                                     "{max_spheres: 100}\n"))
    for text, allowed in (("lots", "a number of bytes >= 1, or a string with a unit"),
                          ("[1GB, 2GB]", "(this parameter cannot be a list)")):
        with pytest.raises(ConfigError, match=r"stopping\.max_memory: .* is not allowed: ") as e:
            load_config(f"stopping: {{max_memory: {text}}}\n")
        assert allowed in str(e.value)


def test_the_sweep_refuses_before_any_work_and_dry_run_shows_the_estimate(tmp_path, capsys,
                                                                        monkeypatch):
    _deposit_must_not_run(monkeypatch)
    config = tmp_path / "m.yaml"
    config.write_text("replicas: 2\nsizes: {radii: [0.0005]}\n"
                      "stopping: {max_spheres: [1000, 200000], max_memory: 20MB}\n")
    out = tmp_path / "m.h5"
    assert sweep.main([str(config), "-o", str(out)]) == sweep.EXIT_USAGE
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith("packbed.sweep: error: case 1 (max_spheres=200000): the packing "
                           "needs about ")
    assert "more than max_memory = 20 MB" in line
    assert list(tmp_path.iterdir()) == [config]
    monkeypatch.undo()  # --dry-run times pilot packings (capped at PILOT_MAX_SPHERES spheres)
    assert sweep.main([str(config), "--dry-run"]) == sweep.EXIT_USAGE  # as the run would
    printed = capsys.readouterr().out
    big = packing_memory(expand_cases(load_config(config))[1])
    assert big.spheres == 200_000
    assert big.analysis_bytes > 0
    assert "memory/packing" in printed
    assert f"memory: up to {format_bytes(big.bytes)} per rank" in printed
    assert "a process holds already" in printed
    assert "\nREFUSED: case 1 (max_spheres=200000): the packing needs about" in printed


_PEAK_SCRIPT = """
import numpy as np
from packbed.check import check
from packbed.packing import Box, DiscreteSizes, PackingSpec, build_packing, memory_estimate

def peak():
    # VmHWM, the peak resident size since the last reset (Linux: clear_refs 5 resets it).
    with open("/proc/self/status") as status:
        line = next(line for line in status if line.startswith("VmHWM:"))
    return int(line.split()[1]) * 1024

sizes = DiscreteSizes((0.0005,), (1.0,))
check(build_packing(PackingSpec(box=Box(), sizes=sizes, max_spheres=200),
                    np.random.default_rng(0)))
spec = PackingSpec(box=Box(), sizes=sizes, max_spheres=300_000)
with open("/proc/self/clear_refs", "w") as reset:
    reset.write("5")
before = peak()
packing = build_packing(spec, np.random.default_rng(1))
built = peak()
assert check(packing).ok
print(memory_estimate(spec).bytes, built - before, peak() - before)
"""


def test_the_estimate_covers_the_build_and_its_check():
    """A thin layer of 300,000 fines, built and checked in a fresh process: the growth of the
    peak resident size stays within the estimate plus a small constant (the interpreter's own
    allocations, 4 MiB), and check() is part of it (it holds more than the build's grids). The
    estimate is not loose by more than half."""
    import subprocess
    import sys
    from pathlib import Path

    if not Path("/proc/self/clear_refs").exists():
        pytest.skip("needs Linux's /proc/self/clear_refs to reset the peak resident size")
    done = subprocess.run([sys.executable, "-c", _PEAK_SCRIPT], capture_output=True, text=True,
                          check=True)
    estimate, build, whole = (int(v) for v in done.stdout.split())
    assert build < whole <= estimate + 4 * 2**20, (estimate, build, whole)
    assert whole >= 0.5 * estimate, (estimate, build, whole)


def test_the_sweeps_estimate_covers_the_analysis_of_fine_spheres_in_a_tall_box():
    """2000 spheres of r = 1e-4 in the unit cube: 4,997 height bands of 1001 x-profile points,
    40 MB a packing, against a bed of 0.1 MB. The estimate of analyse()'s arrays must cover
    what it allocates (and not by orders of magnitude); rank 0's assembly holds two copies per
    packing of what analyse() returns."""
    case = expand_cases(load_config("replicas: 3\nsizes: {radii: [1.0e-4]}\n"
                                    "stopping: {max_spheres: 2000}\n"))[0]
    packing = build_packing(case.packing_spec(), np.random.default_rng(0))
    report = check(packing)
    tracemalloc.start()
    try:
        arrays = analyse(case, packing, report.contacts)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    estimate = packing_memory(case)
    kept = sum(np.asarray(a).nbytes for a in arrays.values())
    assert kept == result_bytes(case) > 35e6
    assert peak <= estimate.analysis_bytes < 1.5 * peak
    assert estimate.bytes >= estimate.analysis_bytes > estimate.check_bytes
    assert assembly_bytes(case, 3) == 6 * kept


def test_a_sweep_whose_results_cannot_be_assembled_is_refused_on_rank_0(monkeypatch):
    cases = expand_cases(load_config("replicas: 50\nsizes: {radii: [1.0e-4]}\n"
                                     "stopping: {max_spheres: 2000}\n"))
    monkeypatch.setattr(packing_module, "available_memory", lambda: 10**9)
    assert campaign.memory_problem(cases, assembles=False) is None
    message = campaign.memory_problem(cases, assembles=True)
    assert message.startswith("case 0: assembling its 50 packings' results needs about 4.03 GB "
                              "on rank 0 (40.3 MB a packing")
    assert "4,997 bands of 1,001 points" in message
