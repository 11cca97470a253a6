"""The kernels' compiled-code cache follows every kernel module's source, not only the caller's.

numba alone would keep a cached caller's copy of a callee from another file after that file
changed (numba issue #1833): a `git pull` would then run old engine code without a word.
"""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

CALLER = """\
from packbed.kernels.jit import kernel
from packbed.kernels.probe_callee import value


@kernel
def call():
    return value()
"""
CALLEE = """\
from packbed.kernels.jit import inlined


@inlined
def value():
    return {}
"""


def _call(tree: Path, cache: Path | None) -> int:
    env = {"PATH": "/usr/bin:/bin", "PYTHONPATH": str(tree), "HOME": str(tree)}
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = str(cache)
    code = "from packbed.kernels.probe_caller import call; print(call())"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         cwd=tree, check=True, timeout=300)
    return int(out.stdout)


@pytest.mark.parametrize("cache_dir", [False, True], ids=["in-tree", "NUMBA_CACHE_DIR"])
def test_a_changed_callee_in_another_kernel_file_is_recompiled_into_its_cached_caller(
        tmp_path, cache_dir):
    tree = tmp_path / "tree"
    shutil.copytree(ROOT / "packbed", tree / "packbed",
                    ignore=shutil.ignore_patterns("__pycache__"))
    kernels = tree / "packbed" / "kernels"
    (kernels / "probe_caller.py").write_text(CALLER)
    (kernels / "probe_callee.py").write_text(CALLEE.format(1))
    cache = tmp_path / "cache" if cache_dir else None
    assert _call(tree, cache) == 1
    assert _call(tree, cache) == 1  # from the cache
    # Only the callee's file changes; the caller's cache entry must not be taken.
    (kernels / "probe_callee.py").write_text(CALLEE.format(2))
    assert _call(tree, cache) == 2
    cached = list((cache or kernels).rglob("probe_caller.call-*.nbi"))
    assert cached, "the caller was not cached at all"

