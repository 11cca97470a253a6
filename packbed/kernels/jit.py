"""The JIT flags of every kernel, in one place.

`kernel` compiles a function that is called from Python or runs once per chunk of spheres;
`inlined` compiles one that is also inlined into its callers by numba itself (at the level of
numba's IR, before LLVM sees it). Every callee on the per-sphere path of the deposition kernel is
`inlined`: a call that LLVM declines to inline keeps the atomic reference counts of the caller's
arrays (numba checks the status the call returns, a raise path out of the caller, which defeats its
pruning pass), and whether LLVM inlines a call depends on the CPU it compiles for (issue 9: on AMD
Zen 3 one small callee stayed a call and left 25 counts in settle_sphere). Inlining at numba's
level does not depend on the target.
"""

from numba import njit

JIT_FLAGS = {"cache": True, "error_model": "numpy"}

kernel = njit(**JIT_FLAGS)
inlined = njit(**JIT_FLAGS, inline="always")
