"""Compare two sweep results files object by object, more strictly than io.result_differences.

    python scripts/results_diff.py A.h5 B.h5

Walks both files with h5py: every dataset's dtype, shape, contents, attributes (units,
description) and the dimension scales attached to each axis, and every group's attributes. The
run-dependent values (packbed.io.RUN_DEPENDENT: /run and the timing/ groups) are compared by
name, dtype, shape and attributes only. Prints the number of objects and those that differ;
exit status 1 when any do.
"""

from __future__ import annotations

import sys

import h5py
import numpy as np

from packbed.io import RUN_DEPENDENT

_REFERENCES = ("DIMENSION_LIST", "REFERENCE_LIST")  # object references: differ between files


def _attrs(obj) -> dict:
    return {k: v if isinstance(v, str) else np.asarray(v).tobytes()
            for k, v in obj.attrs.items() if k not in _REFERENCES}


def describe(path) -> dict[str, tuple]:
    """Every object of a file by its path, with what is compared of it."""
    out = {}
    with h5py.File(path, "r") as f:
        out["/"] = ("group", _attrs(f))

        def visit(name: str, obj) -> None:
            key = "/" + name
            run = bool(RUN_DEPENDENT.search(key))
            if isinstance(obj, h5py.Group):
                attrs = _attrs(obj)
                out[key] = ("group", sorted(attrs) if run else attrs)
                return
            scales = tuple(tuple(s.name for s in dim.values()) for dim in obj.dims)
            if obj.shape is None or run:
                data = b""
            elif h5py.check_string_dtype(obj.dtype):
                data = repr(obj.asstr()[()]).encode()
            else:
                data = np.asarray(obj[()]).tobytes()
            out[key] = ("dataset", str(obj.dtype), obj.shape, data, _attrs(obj), scales)

        f.visititems(visit)
    return out


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        sys.exit(__doc__)
    a, b = (describe(p) for p in argv)
    differ = sorted(set(a) ^ set(b)) + [k for k in sorted(set(a) & set(b)) if a[k] != b[k]]
    print(f"{len(a)} and {len(b)} objects; differing: {differ or 'none'}")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
