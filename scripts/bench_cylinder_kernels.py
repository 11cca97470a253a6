"""Time the tube's wall events per call against the box's planar wall (one core).

Arcs like the engine's (a sphere of radius 0.05 rolling on an equal one: rho = 0.1, up to a
quarter turn) in a tube of rw = 1 (D/d about 20), far from the wall (rejected at once) and within
2 rho of it; the planar wall x = 1 on the same arcs for comparison; the groove's sphere contact.
Times are CPU seconds of this process (time.process_time, steadier than wall time on a shared
machine), best of 5, in a compiled loop (no call overhead from Python).

Run: PYTHONPATH=. python scripts/bench_cylinder_kernels.py
"""

import math
import time

import numpy as np

from packbed.bench import machine
from packbed.kernels import cylinder, geometry
from packbed.kernels.jit import kernel


@kernel
def _tube_loop(arcs):
    acc = 0.0
    for k in range(arcs.shape[0]):
        s = cylinder.tube_arc_root(0.0, 0.0, 1.0, arcs[k, 0], arcs[k, 1], arcs[k, 2], arcs[k, 3],
                                   arcs[k, 4], arcs[k, 5], arcs[k, 6], 0.0, arcs[k, 7], 1e-14,
                                   0.0)
        acc += s if s < np.inf else 0.0
    return acc


@kernel
def _plane_loop(arcs):
    acc = 0.0
    for k in range(arcs.shape[0]):
        # The wall x = 1 (inward normal -e_x): D = 1 - Q_x, A = -rho u_x, B = -rho v_x.
        s = geometry.entering_root(1.0 - arcs[k, 0], -arcs[k, 2] * arcs[k, 3],
                                   -arcs[k, 2] * arcs[k, 5], arcs[k, 7], 1e-14, 0.0)
        acc += s if s < np.inf else 0.0
    return acc


@kernel
def _groove_loop(cases):
    acc = 0.0
    for k in range(cases.shape[0]):
        phi, _ = cylinder.groove_sphere_root(
            0.0, 0.0, 1.0, cases[k, 0], cases[k, 1], cases[k, 2], 0.1, 1.0, cases[k, 3],
            cases[k, 4], cases[k, 5], 0.1, cases[k, 6], cases[k, 7], 1e-14, 0.0
        )
        acc += phi if phi < np.inf else 0.0
    return acc


def _arcs(rng, n, near):
    out = np.empty((n, 8))
    rho = 0.1
    for k in range(n):
        u, v = np.linalg.qr(rng.normal(size=(3, 2)))[0].T
        rad = rng.uniform(1.0 - 2 * rho, 1.0 - 1e-3) if near else rng.uniform(0.0, 1.0 - 1.2 * rho)
        a = rng.uniform(0.0, 0.2) if near else rng.uniform(0.0, 2 * math.pi)
        out[k] = (rad * math.cos(a), rad * math.sin(a), rho, *u[:2], *v[:2],
                  rng.uniform(0.1, 0.5 * math.pi))
    return out


def _grooves(rng, n):
    """A sphere in the groove of the wall and a support 0.1 away, and a sphere near its path."""
    out = np.empty((n, 8))
    for k in range(n):
        cx, cy, cz = 0.95 * math.cos(0.0), 0.0, 0.5
        phi0 = rng.uniform(0.02, 0.08)
        phi1, _ = cylinder.groove_end(0.0, 0.0, 1.0, cx, cy, cz, 0.1, 1.0, phi0, 1.0)
        x, y, z, _ = cylinder.groove_point(0.0, 0.0, 1.0, cx, cy, cz, 0.1, 1.0,
                                           0.5 * (phi0 + phi1))
        d = rng.normal(size=3)
        b = np.array([x, y, z]) + 0.1 * rng.uniform(0.9, 1.1) * d / np.linalg.norm(d)
        out[k] = (cx, cy, cz, *b, phi0, phi1)
    return out


def _per_call(fn, data):
    fn(data[:2])
    best = math.inf
    for _ in range(5):
        start = time.process_time()
        fn(data)
        best = min(best, time.process_time() - start)
    return best / len(data)


def main():
    rng = np.random.default_rng(1)
    m = machine()
    print(f"CPU: {m['cpu']}; ns per call, CPU time, compiled loop")
    for label, near in (("far from the wall", False), ("within 2 rho of it", True)):
        arcs = _arcs(rng, 20_000, near)
        print(f"arc {label}: tube {_per_call(_tube_loop, arcs) * 1e9:.0f} ns, "
              f"plane {_per_call(_plane_loop, arcs) * 1e9:.0f} ns")
    grooves = _grooves(rng, 2_000)
    print(f"groove path against a sphere near it: {_per_call(_groove_loop, grooves) * 1e9:.0f} ns")


if __name__ == "__main__":
    main()
