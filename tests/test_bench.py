"""The benchmark prints one JSON line per case with the fields issue 2 asks for."""

import json
import subprocess
import sys

import pytest

from packbed import bench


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


def test_repeat_must_be_positive(capsys):
    with pytest.raises(SystemExit) as stop:
        bench.main(["--case", "mono", "--repeat", "0"])
    assert stop.value.code == 2
    assert "--repeat must be at least 1" in capsys.readouterr().err


def test_per_sphere_kernels_leave_no_reference_counts():
    """numba's atomic reference counts took a third of the deposition time until every kernel
    taking arrays got one way out (docs/performance.md). An early return or a break in such a
    kernel brings them back without changing a result, so this looks at the compiled code:
    settle_sphere and _start_height run per sphere and must have none; deposit runs per chunk
    and may have them only in its first block."""
    done = subprocess.run(
        [sys.executable, "-m", "packbed.bench", "--refcounts"],
        capture_output=True, text=True, check=True,
    )
    counts = json.loads(done.stdout)["refcounts"]
    prefix = "packbed.kernels.deposition."
    for name in ("settle_sphere", "_start_height"):
        assert counts[prefix + name]["incref"] == 0, (name, counts[prefix + name])
    assert counts[prefix + "deposit"]["incref_after_entry"] == 0, counts[prefix + "deposit"]
