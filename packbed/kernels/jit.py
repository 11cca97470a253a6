"""The JIT flags of every kernel, in one place, and the key of their compiled-code cache.

`kernel` compiles a function that is called from Python or runs once per chunk of spheres;
`inlined` compiles one that is also inlined into its callers by numba itself (at the level of
numba's IR, before LLVM sees it). Every callee on the per-sphere path of the deposition kernel is
`inlined`: a call that LLVM declines to inline keeps the atomic reference counts of the caller's
arrays (numba checks the status the call returns, a raise path out of the caller, which defeats its
pruning pass), and whether LLVM inlines a call depends on the CPU it compiles for (issue 9: on AMD
Zen 3 one small callee stayed a call and left 25 counts in settle_sphere). Inlining at numba's
level does not depend on the target.

The cache: numba checks only the source file of the function it caches, not the files of the
callees compiled into it (numba issue #1833), so after a `git pull` that changed a callee in one
kernel module, a caller cached in another would keep running the callee's old code. Each kernel's
cache entry is therefore also keyed by KERNELS_DIGEST, a digest of every kernel module's source:
a change to any of them recompiles them all. numba learns the key from a cache locator that it
consults first and that takes only the functions of this folder (numba's own locators, which
this one extends, keep every other function).
"""

import hashlib
from pathlib import Path

from numba import njit
from numba.core import caching

_KERNELS = Path(__file__).resolve().parent
KERNELS_DIGEST = hashlib.sha256(
    b"".join(p.name.encode() + p.read_bytes() for p in sorted(_KERNELS.glob("*.py")))
).hexdigest()


def _keyed_by_the_kernels_digest(locator: type) -> type:
    """numba's cache locator `locator` for this folder's functions only, its source stamp
    extended by KERNELS_DIGEST."""

    class KernelsLocator(locator):
        packbed_kernels = True

        @classmethod
        def from_function(cls, py_func, py_file):
            if Path(py_file).resolve().parent != _KERNELS:
                return None
            return super().from_function(py_func, py_file)

        def get_source_stamp(self):
            return super().get_source_stamp(), KERNELS_DIGEST

    KernelsLocator.__name__ = KernelsLocator.__qualname__ = f"Kernels{locator.__name__}"
    return KernelsLocator


def _numba_locator(name: str) -> type:
    """numba's locator class of that name (public from numba 0.6x, underscored before)."""
    return getattr(caching, name, None) or getattr(caching, f"_{name}")


_CACHE_IMPL = getattr(caching, "CacheImpl", None) or caching._CacheImpl
if not any(getattr(c, "packbed_kernels", False) for c in _CACHE_IMPL._locator_classes):
    _CACHE_IMPL._locator_classes = [
        *(_keyed_by_the_kernels_digest(_numba_locator(name))
          for name in ("UserProvidedCacheLocator", "InTreeCacheLocator")),
        *_CACHE_IMPL._locator_classes,
    ]

JIT_FLAGS = {"cache": True, "error_model": "numpy"}

kernel = njit(**JIT_FLAGS)
inlined = njit(**JIT_FLAGS, inline="always")
