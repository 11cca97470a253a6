"""The layer rules of docs/architecture.md, enforced: who may import what.

Every import statement of every module of the package (module level or inside a function) is
read with ast, so a lazy import counts too.
"""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "packbed"

# Third-party packages that only one module may import.
ONLY_IN = {"mpi4py": "parallel", "h5py": "io", "yaml": "config"}
# Layers from the bottom: a module may import packbed modules of its own layer or below only.
LAYERS = [
    {"kernels"},
    {"params", "container", "packing", "profiles", "radial", "features", "stats", "reference",
     "quantities"},
    {"check", "steady"},
    {"io", "parallel", "config"},
    {"analysis"},
    {"sweep", "pack", "plot", "bench"},
]
KERNEL_DEPENDENCIES = {"math", "numpy", "numba"}


def _modules() -> dict[str, Path]:
    """Every module of the package by its dotted name below packbed ('kernels.grid', 'io')."""
    return {".".join(p.relative_to(PACKAGE).with_suffix("").parts): p
            for p in PACKAGE.rglob("*.py") if p.name != "__init__.py"}


def _imports(path: Path) -> set[str]:
    """The dotted names a module imports (absolute; relative imports are not used here)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, f"{path}: relative import"
            names.add(node.module)
            if node.module == "packbed":  # from packbed import io; __version__ is no module
                names.update(f"packbed.{alias.name}" for alias in node.names
                             if not alias.name.startswith("__"))
    return names


def _layer(module: str) -> int:
    top = module.split(".")[0]
    for level, members in enumerate(LAYERS):
        if top in members:
            return level
    raise AssertionError(f"packbed.{module} is in no layer of this test: add it to LAYERS")


MODULES = _modules()


def test_every_module_has_a_layer():
    for module in MODULES:
        _layer(module)


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_follow_the_layers(module):
    own = _layer(module)
    for name in _imports(MODULES[module]):
        top = name.split(".")[0]
        if top in ONLY_IN:
            assert module == ONLY_IN[top], f"packbed.{module} imports {name}"
        if top == "packbed" and name != "packbed":
            target = name.split(".")[1]
            assert _layer(target) <= own, (
                f"packbed.{module} (layer {own}) imports {name} (layer {_layer(target)})")


@pytest.mark.parametrize("module", sorted(m for m in MODULES if m.startswith("kernels.")))
def test_kernels_import_only_numpy_numba_math_and_other_kernels(module):
    for name in _imports(MODULES[module]):
        top = name.split(".")[0]
        assert top in KERNEL_DEPENDENCIES or name.startswith("packbed.kernels"), (
            f"packbed.{module} imports {name}")


def test_only_kernels_jit_decides_the_jit_flags():
    for module, path in MODULES.items():
        if module != "kernels.jit":
            assert "njit" not in path.read_text(encoding="utf-8"), f"packbed.{module} uses njit"


def test_importing_packbed_and_its_api_starts_nothing():
    """No MPI and no HDF5 at import (numba itself reads YAML): a user pays for what he uses."""
    code = ("import sys, packbed, packbed.packing, packbed.profiles, packbed.check; "
            "print(sorted(m for m in ('mpi4py', 'h5py') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=120)
    assert out.stdout.strip() == "[]"
