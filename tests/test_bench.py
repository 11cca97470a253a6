"""The benchmark prints one JSON line per case with the fields issue 2 asks for."""

import json
import subprocess
import sys

import numba
import pytest

from packbed import bench

# The guard applies from this numba on: 0.68.1 leaves the per-sphere path free of reference counts
# on every target; 0.59.0 and 0.62.0 do not (the versions in between are not checked).
REFCOUNT_FREE_NUMBA = (0, 68)


def test_one_case_prints_its_figures(capsys):
    assert bench.main(["--case", "mono-1e4", "--repeat", "2"]) == 0
    (line,) = capsys.readouterr().out.splitlines()
    figures = json.loads(line)
    for key in ("case", "n_spheres", "seconds", "spheres_per_s", "peak_rss_mb"):
        assert key in figures
    assert figures["case"] == "mono-1e4"
    assert figures["repeats"] == 2
    assert 5_000 < figures["n_spheres"] < 15_000
    assert figures["spheres_per_s"] == pytest.approx(
        figures["n_spheres"] / figures["seconds"], rel=0.01)
    assert figures["spheres_per_s_best"] >= figures["spheres_per_s"]
    assert figures["cpu_seconds"] > 0.0
    assert figures["spheres_per_cpu_s"] == pytest.approx(
        figures["n_spheres"] / figures["cpu_seconds"], rel=0.01)


def test_repeat_must_be_positive(capsys):
    with pytest.raises(SystemExit) as stop:
        bench.main(["--case", "mono", "--repeat", "0"])
    assert stop.value.code == 2
    assert "--repeat must be at least 1" in capsys.readouterr().err


@pytest.mark.skipif(
    tuple(int(part) for part in numba.__version__.split(".")[:2]) < REFCOUNT_FREE_NUMBA,
    reason="checked free of reference counts with numba 0.68; 0.59 and 0.62 leave 24 in "
    "settle_sphere on some targets (correct results, slower; docs/performance.md)",
)
def test_per_sphere_kernels_leave_no_reference_counts_on_any_cpu(target_caches):
    """numba's atomic reference counts took a third of the deposition time until every kernel
    taking arrays got one way out (docs/performance.md). An early return or a break in such a
    kernel brings them back without changing a result, and so does a call that LLVM declines to
    inline, which depends on the CPU it compiles for (issue 9: 25 counts on AMD Zen 3 only). So
    this compiles the kernel, without running it, for Intel and AMD targets and looks at the
    code: settle_sphere runs per sphere and must have no count and no call left; deposit runs
    per chunk and may have counts only in its first block."""
    done = subprocess.run(
        [sys.executable, "-m", "packbed.bench", "--refcounts", "--keep-caches", str(target_caches)],
        capture_output=True, text=True, check=True,
    )
    by_target = json.loads(done.stdout)["refcounts"]
    assert set(by_target) == set(bench.REFCOUNT_TARGETS)
    assert not [found for found in by_target.values() if "unknown_cpu" in found], by_target
    for target, found in by_target.items():
        counts = found["kernels"]
        settle = counts["packbed.kernels.deposition.settle_sphere"]
        assert (settle["incref"], settle["calls"]) == (0, 0), (target, settle)
        assert counts["packbed.kernels.filling.deposit"]["incref_after_entry"] == 0, (
            target, counts)
        expected = bench.machine()["host_target"] if target == "host" else target
        assert found["machine"]["compile_target"] == expected
