"""Lists of contact ids kept while a sphere moves: the contacts it touches and those it has just
released (force zero at the current point), with membership, append-once and removal.
"""

from packbed.kernels.jit import inlined, kernel


@kernel
def member(cid, ids, count):
    for k in range(count):  # noqa: SIM110 (numba compiles no generator inside any())
        if ids[k] == cid:
            return True
    return False


@kernel
def add_released(cid, released, count):
    """Append a contact to the released list (once; the oldest entry goes when it is full)."""
    if member(cid, released, count):
        return count
    if count == released.size:
        for k in range(count - 1):
            released[k] = released[k + 1]
        count -= 1
    released[count] = cid
    return count + 1


@inlined
def remove(cid, ids, count):
    """Remove a contact id from a list; returns the new length."""
    kept = 0
    for k in range(count):
        if ids[k] != cid:
            ids[kept] = ids[k]
            kept += 1
    return kept
