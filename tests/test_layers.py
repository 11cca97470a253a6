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
    {"analysis", "replicas"},
    {"campaign"},
    {"sweep", "pack", "plot", "bench"},
]
# The sweep's modules, its command line first: packbed.sweep is the command line only,
# packbed.campaign runs the sweep, and packbed.replicas holds the replicas: auto rule.
SWEEP_MODULES = ("sweep", "campaign", "replicas")
SWEEP_CLI = SWEEP_MODULES[0]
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
    # kernels.jit also reads the kernels' source files, for the key of their cache.
    allowed = KERNEL_DEPENDENCIES | ({"hashlib", "pathlib"} if module == "kernels.jit" else set())
    for name in _imports(MODULES[module]):
        top = name.split(".")[0]
        assert top in allowed or name.startswith("packbed.kernels"), (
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


def _defined(path: Path) -> set[str]:
    """The names a module defines at its top level (functions, classes, assignments)."""
    names = set()
    for node in ast.parse(path.read_text(encoding="utf-8")).body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, ast.Assign):
            names.update(t.id for t in node.targets if isinstance(t, ast.Name))
    return names


def _used(path: Path) -> set[str]:
    """Every name a module imports from a module, reads, or reads as an attribute."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.Name):
            names.add(node.id)
        elif isinstance(node, ast.Attribute):
            names.add(node.attr)
    return names


# What running a sweep takes, which its command line leaves to packbed.campaign: seeding and
# building packings, checking and analysing them, the replicas: auto decisions, handing out
# tasks, saving and loading checkpoints, assembling and writing the results file.
ORCHESTRATION = {"SeedSequence", "default_rng", "build_packing", "check", "analyse", "measure",
                 "ensemble", "target_figure", "decide", "run_tasks", "save", "load",
                 "CaseData", "write_results"}


def test_the_sweeps_command_line_runs_nothing_itself():
    """packbed.sweep parses, reports and decides exit codes: it imports no kernel, calls no step
    of a run (ORCHESTRATION) and defines nothing packbed.campaign or packbed.replicas does."""
    cli = MODULES[SWEEP_CLI]
    kernels = sorted(n for n in _imports(cli) if n.startswith("packbed.kernels"))
    assert not kernels, f"packbed.sweep imports {kernels}"
    steps = sorted(_used(cli) & ORCHESTRATION)
    assert not steps, f"packbed.sweep runs {steps} itself: that is packbed.campaign's"
    below = set().union(*(_defined(MODULES[m]) for m in SWEEP_MODULES[1:]))
    assert not _defined(cli) & below, sorted(_defined(cli) & below)
    # The rule names steps the orchestration really takes (it goes stale if they are renamed).
    taken = set().union(*(_used(MODULES[m]) for m in SWEEP_MODULES[1:]))
    assert not ORCHESTRATION - taken, sorted(ORCHESTRATION - taken)


@pytest.mark.parametrize("module", SWEEP_MODULES[1:])
def test_the_sweeps_orchestration_neither_reads_arguments_nor_prints(module):
    """Only packbed.sweep, of the sweep's modules, imports argparse, signal or sys, or prints:
    what campaign and replicas tell the user goes back as values, exceptions or callables."""
    path = MODULES[module]
    assert not {"argparse", "signal", "sys"} & _imports(path), f"packbed.{module}"
    printing = [node.lineno for node in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
                if isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
                and node.func.id == "print"]
    assert not printing, f"packbed.{module} prints (lines {printing})"
    assert "argparse" in _imports(MODULES[SWEEP_CLI])
