"""Time the inertial-model kernels per call (one core): the numbers quoted in docs/inertial.md.

Run: PYTHONPATH=. python scripts/bench_inertial_kernels.py
"""

import math
import time
from pathlib import Path

import numpy as np

from packbed.kernels import flight, impact, sliding
from packbed.kernels.geometry import MAX_CONTACTS

G = 9.81


def _per_call(fn, args_list, repeat=3):
    """Best-of-repeat mean seconds per call over the argument tuples (after a warm-up call)."""
    fn(*args_list[0])
    best = math.inf
    for _ in range(repeat):
        start = time.perf_counter()
        for args in args_list:
            fn(*args)
        best = min(best, (time.perf_counter() - start) / len(args_list))
    return best


def main():
    rng = np.random.default_rng(1)
    flights = []
    for _ in range(20_000):
        p0 = rng.normal(size=3) * 0.3
        aim = rng.normal(size=3) * 0.1
        t_aim = rng.uniform(0.05, 0.4)
        v0 = (aim - p0) / t_aim + np.array([0.0, 0.0, 0.5 * G * t_aim])
        flights.append((*p0, *v0, G, 0.0, 0.0, 0.0, 0.1, 0.6, False))
    drag = [(*a[:7], 0.05, *a[7:-1]) for a in flights[:2_000]]  # no released flag
    normals = np.zeros((MAX_CONTACTS, 3))
    normals[:4] = rng.normal(size=(4, 3))
    normals[:4, 2] = np.abs(normals[:4, 2])
    normals[:4] /= np.linalg.norm(normals[:4], axis=1)[:, None]
    impacts = [(normals, 4, *rng.normal(size=3)) for _ in range(20_000)]
    none3, none1 = np.zeros((1, 3)), np.ones(1)
    touching = np.zeros(2, dtype=np.bool_)
    slides = []
    for _ in range(200):
        theta = rng.uniform(0.01, 0.5)
        phi = rng.uniform(0, 2 * math.pi)
        n = np.array([math.sin(theta) * math.cos(phi), math.sin(theta) * math.sin(phi),
                      math.cos(theta)])
        side = np.cross(n, [0.0, 0.0, 1.0])
        v = side * rng.uniform(0.0, 0.3)
        slides.append((*(n * 0.1 + [0, 0, 1.0]), *v, 0.0, 0.0, 1.0, 0.1, G, 0.0, 0.0, 0.05, 10.0,
                       none3, none1, 0, none3, np.zeros(1), 0, touching, sliding.SLIDE_TOL))
    cpuinfo = Path("/proc/cpuinfo")
    models = [line.split(":", 1)[1].strip() for line in cpuinfo.read_text().splitlines()
              if line.startswith("model name")] if cpuinfo.exists() else ["unknown"]
    print(f"CPU: {models[0]}; per call, from Python (call overhead included)")
    print(f"sphere_touch_time       {_per_call(flight.sphere_touch_time, flights) * 1e9:8.0f} ns")
    print(f"drag_sphere_touch_time  {_per_call(flight.drag_sphere_touch_time, drag) * 1e9:8.0f} ns")
    print(f"project_velocity (4)    {_per_call(impact.project_velocity, impacts) * 1e9:8.0f} ns")
    print(f"slide_on_sphere (lift)  {_per_call(sliding.slide_on_sphere, slides) * 1e6:8.1f} us")


if __name__ == "__main__":
    main()
