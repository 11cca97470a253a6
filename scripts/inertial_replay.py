"""Replay one sphere of a bed event by event, to find where a motion model goes wrong.

    python scripts/inertial_replay.py --radii 0.05 --seed 0 --sphere 167 [--events 60]
    python scripts/inertial_replay.py --config jobs/fig2.yaml --replica 2 --sphere 800
    python scripts/inertial_replay.py --radii 0.05 --seed 0 --bisect    # first sphere to break

Rebuilds the bed up to sphere N with build_packing (same spec and random stream, so the same N
spheres), draws sphere N as deposit() does, and runs its settle step with an event budget of
1, 2, ... events, printing after each the position, the jump from the previous event, the
status, the contacts and the counters, and flagging a position that overlaps a settled sphere
or leaves the box. --bisect instead finds the smallest bed that fails check() (by bisection over
max_spheres) and names the sphere; --locals runs the inertial step interpreted and prints
its state at every event (velocity, contacts, carrying supports). --motion picks the model
(default inertial); --release and --release-height set the inertial release.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import inspect
import sys

import numpy as np

from packbed import packing as eng
from packbed.check import check
from packbed.kernels import deposition as dep
from packbed.kernels import filling, inertial, search
from packbed.kernels.container import entry_point
from packbed.kernels.grid import grid_insert


def spec_and_seed(args) -> tuple[eng.PackingSpec, np.random.SeedSequence | int]:
    """The spec and seed of the bed the arguments name (a sweep config's packing, or by hand)."""
    if args.config:
        from packbed.campaign import seed_entropy
        from packbed.config import expand_cases, load_config

        cfg = load_config(args.config)
        case = expand_cases(cfg)[args.case]
        spec = case.packing_spec()
        seed = np.random.SeedSequence(seed_entropy(cfg, case, args.replica))
    else:
        fractions = args.fractions or [1.0 / len(args.radii)] * len(args.radii)
        spec = eng.PackingSpec(sizes=eng.DiscreteSizes(tuple(args.radii), tuple(fractions)),
                               adhesion=eng.ConstantAdhesion(args.K))
        seed = args.seed
    inertial_motion = eng.InertialMotion(release=args.release,
                                         release_height=args.release_height)
    if args.motion == "inertial":
        spec = dataclasses.replace(spec, motion="inertial", inertial=inertial_motion)
    else:
        spec = dataclasses.replace(spec, motion=args.motion, inertial=eng.InertialMotion())
    return spec, seed


def rebuild(spec: eng.PackingSpec, seed, n: int):
    """The bed of the first n spheres, the random stream positioned at sphere n, and the
    kernel inputs with those spheres in the grids."""
    rng = np.random.default_rng(seed)
    bed = eng.build_packing(dataclasses.replace(spec, max_spheres=n), rng) if n else None
    inputs = eng._kernel_inputs(spec)
    centers = bed.centers.copy() if bed else np.zeros((0, 3))
    radii = bed.radii.copy() if bed else np.zeros(0)
    if n:
        eng._grow(spec, inputs, float(centers[:, 2].max()))
    next_in_cell = np.empty(max(1, n), dtype=np.int32)
    for i in range(n):
        grid_insert(i, int(bed.size_class[i]), *centers[i], inputs["grid_sizes"],
                    inputs["layout"], inputs["head"], inputs["column_top"], next_in_cell)
    return bed, rng, inputs, centers, radii, next_in_cell


def draw(rng, inputs):
    """Radius and entry point (x, y, start height) of the next sphere, as deposit() draws them."""
    if inputs["size_mode"] == filling.SIZES_DISCRETE:
        r, _ = filling.discrete_radius(rng, inputs["size_cdf"], inputs["size_values"])
    else:
        r, _ = filling.tabulated_radius(rng, inputs["size_cdf"], inputs["size_values"],
                                        inputs["class_edges"])
    px, py = entry_point(rng, r, inputs["box"])
    pz = search.start_height(px, py, r, inputs["grid_sizes"], inputs["layout"],
                           inputs["column_top"])
    return r, px, py, pz


def settle(spec, rng, inputs, centers, radii, next_in_cell, r, p, events):
    """The settle step of spec's model with an event budget: (status, final centre, supports,
    shared counters, inertial counters)."""
    final = np.empty(3)
    sup = np.empty(3, dtype=np.int64)
    counters = np.zeros(dep.N_COUNTERS, dtype=np.int64)
    arguments = (rng, r, *p, centers, radii, inputs["adhesion"], inputs["box"],
                 inputs["wall_normals"], inputs["wall_offsets"], inputs["grid_sizes"],
                 inputs["layout"], inputs["head"], next_in_cell, final, sup, counters)
    if spec.motion == "inertial":
        workspace = spec.inertial.workspace()
        status = inertial.settle_sphere_inertial(*arguments, workspace, events)
        icounters = workspace[inertial.WORKSPACE_COUNTERS].copy()
    else:
        status = dep.settle_sphere(*arguments, dep.make_workspace(), events)
        icounters = np.zeros(0, dtype=np.int64)
    return int(status), final.copy(), sup.copy(), counters, icounters


def problems_at(q, r, centers, radii, box, tol=1e-9):
    """What is wrong with a sphere of radius r at q: overlaps (sphere, depth in r) and walls."""
    out = []
    if centers.size:
        gap = np.linalg.norm(centers - q, axis=1) - radii - r
        for j in np.flatnonzero(gap < -tol * np.minimum(radii, r)):
            out.append(f"overlaps {j} by {-gap[j] / r:.3g} r")
    for axis, name in ((0, "x"), (1, "y")):
        if q[axis] < r * (1 - tol) or q[axis] > box[axis] - r * (1 - tol):
            out.append(f"outside the {name} walls ({q[axis]:.6g})")
    if q[2] < r * (1 - tol):
        out.append(f"below the floor ({q[2]:.6g})")
    return out


def trace(spec, seed, n, events, quiet=False):
    """Print sphere n's settle step event by event; returns the first event with a problem."""
    _, rng, inputs, centers, radii, next_in_cell = rebuild(spec, seed, n)
    r, px, py, pz = draw(rng, inputs)
    start = copy.deepcopy(rng)
    print(f"sphere {n}: radius {r:g}, entry ({px:.6g}, {py:.6g}, {pz:.6g}), motion {spec.motion}")
    previous = np.array([px, py, pz])
    first_bad = None
    for k in range(1, events + 1):
        status, q, sup, _, icounters = settle(spec, copy.deepcopy(start), inputs, centers, radii,
                                               next_in_cell, r, (px, py, pz), k)
        bad = problems_at(q, r, centers, radii, inputs["box"])
        jump = float(np.linalg.norm(q - previous))
        if not quiet or bad:
            print(f"  event {k:5d}: ({q[0]:.9f}, {q[1]:.9f}, {q[2]:.9f}) jump {jump:.3g} "
                  f"status {status} supports {sup.tolist()} counters {icounters.tolist()}"
                  + (f"  <-- {'; '.join(bad)}" if bad else ""))
        if bad and first_bad is None:
            first_bad = k
        previous = q
        if status != dep.FAILED:
            break
    return first_bad


# The settle step's locals printed per event by --locals.
LOCALS = ("px", "py", "pz", "vx", "vy", "vz", "n_c", "m", "first", "second", "kind", "best_s",
          "best_t")


def trace_locals(spec, seed, n, events, skip=0):
    """Run sphere n's inertial settle step interpreted (its Python body; the kernels it calls
    stay compiled) and print its state at the top of every event from event skip on: the
    position and velocity, the contacts, and the previous event's carrying supports (m, first,
    second), circle event kind and step."""
    _, rng, inputs, centers, radii, next_in_cell = rebuild(spec, seed, n)
    r, px, py, pz = draw(rng, inputs)
    body = inertial.settle_sphere_inertial.py_func
    lines, start = inspect.getsourcelines(body)
    top = start + next(i for i, line in enumerate(lines) if "n_events += 1" in line)
    seen = []

    def tracer(frame, event, arg):
        if frame.f_code is not body.__code__:
            return None
        if event == "line" and frame.f_lineno == top:
            state = frame.f_locals
            seen.append({k: state.get(k) for k in ("n_events", *LOCALS)}
                        | {"contacts": state["contacts"][:max(state["n_c"], 0)].tolist()})
        return tracer

    final = np.empty(3)
    sup = np.empty(3, dtype=np.int64)
    workspace = spec.inertial.workspace()
    sys.settrace(tracer)
    try:
        status = body(rng, r, px, py, pz, centers, radii, inputs["adhesion"], inputs["box"],
                      inputs["wall_normals"], inputs["wall_offsets"], inputs["grid_sizes"],
                      inputs["layout"], inputs["head"], next_in_cell, final, sup,
                      np.zeros(dep.N_COUNTERS, dtype=np.int64), workspace, events)
    finally:
        sys.settrace(None)
    for state in seen[skip:]:
        print("  " + ", ".join(f"{k} {v:.10g}" if isinstance(v, float) else f"{k} {v}"
                               for k, v in state.items()))
    print(f"status {status}, final {final.tolist()}, counters "
          f"{workspace[inertial.WORKSPACE_COUNTERS].tolist()}")


def bisect(spec, seed) -> int | None:
    """The smallest number of spheres whose bed fails check() (None: the full bed passes)."""
    full = eng.build_packing(spec, np.random.default_rng(seed))
    report = check(full)
    print(f"full bed: {full.n_spheres} spheres, check: {report.problems or 'passed'}")
    if report.ok:
        return None
    lo, hi = 0, full.n_spheres  # a bed of lo spheres passes, one of hi fails
    while hi - lo > 1:
        mid = (lo + hi) // 2
        bed = eng.build_packing(dataclasses.replace(spec, max_spheres=mid),
                                np.random.default_rng(seed))
        if check(bed).ok:
            lo = mid
        else:
            hi = mid
    print(f"the bed of {hi} spheres fails check(): sphere {hi - 1} breaks it")
    return hi - 1


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--config")
    p.add_argument("--case", type=int, default=0)
    p.add_argument("--replica", type=int, default=0)
    p.add_argument("--radii", type=float, nargs="+", default=[0.05])
    p.add_argument("--fractions", type=float, nargs="+")
    p.add_argument("--K", type=float, default=0.0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--motion", default="inertial", choices=list(filling.MOTION_MODELS))
    p.add_argument("--release", default="top", choices=list(eng.RELEASES))
    p.add_argument("--release-height", type=float, default=0.0)
    p.add_argument("--sphere", type=int, help="the sphere to replay")
    p.add_argument("--events", type=int, default=60, help="events to trace at most")
    p.add_argument("--quiet", action="store_true", help="print only the events with a problem")
    p.add_argument("--bisect", action="store_true", help="find the first sphere to break")
    p.add_argument("--locals", action="store_true",
                   help="run the inertial settle step interpreted and print its state per event")
    p.add_argument("--skip", type=int, default=0, help="--locals: events not printed")
    args = p.parse_args(argv)
    spec, seed = spec_and_seed(args)
    n = bisect(spec, seed) if args.bisect else args.sphere
    if n is not None and args.locals:
        trace_locals(spec, seed, n, args.events, args.skip)
    elif n is not None:
        trace(spec, seed, n, args.events, args.quiet)


if __name__ == "__main__":
    main()
