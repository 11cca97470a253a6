"""Filling the container: the loop that draws each sphere, lets its motion model settle it, and
keeps it or stops.

deposit() is the same for every motion model: it draws the radius (discrete or tabulated sizes)
and the entry point, calls the model's settle step (the quasi-static roller of
packbed.kernels.deposition, or the inertial model of packbed.kernels.inertial), and applies the
stop rules (bed full, solid volume, event budget, grids to grow).
"""

import math

import numpy as np

from packbed.kernels.container import entry_point
from packbed.kernels.deposition import FAILED, make_workspace, settle_sphere
from packbed.kernels.grid import grid_insert
from packbed.kernels.inertial import settle_sphere_inertial
from packbed.kernels.jit import kernel
from packbed.kernels.search import start_height

# Motion models, by the name the API and the config use.
MOTION_QUASISTATIC = 0
MOTION_INERTIAL = 1
MOTION_MODELS = {"quasistatic": MOTION_QUASISTATIC, "inertial": MOTION_INERTIAL}

# Why a deposition call returned.
STOP_CHUNK_DONE = 0
STOP_BED_FULL = 1
STOP_SOLID_VOLUME = 2
STOP_ERROR = 3
STOP_GRID_FULL = 4  # the bed reached grow_at: the caller grows the grids (grow_grids), goes on

# Size-distribution modes.
SIZES_DISCRETE = 0
SIZES_TABULATED = 1


@kernel
def discrete_radius(rng, size_cdf, size_values):
    """Radius and size class of the next sphere of a discrete mixture: class c with probability
    size_cdf[c] - size_cdf[c-1], radius size_values[c]."""
    c = min(np.searchsorted(size_cdf, rng.random(), side="right"), size_values.size - 1)
    return size_values[c], c


@kernel
def tabulated_radius(rng, size_cdf, size_values, class_edges):
    """Radius and grid class of the next sphere of a continuous distribution: log-radius by
    inverse-CDF interpolation in (size_cdf, size_values), class = its bin in class_edges."""
    r = math.exp(np.interp(rng.random(), size_cdf, size_values))
    c = min(max(np.searchsorted(class_edges, r, side="right") - 1, 0), class_edges.size - 2)
    return r, c


@kernel
def deposit(
    rng,
    n_start,
    n_stop,
    centers,
    radii,
    size_class,
    status,
    supports,
    size_mode,
    size_cdf,
    size_values,
    class_edges,
    adhesion,
    box,
    wall_normals,
    wall_offsets,
    grid_sizes,
    layout,
    head,
    column_top,
    next_in_cell,
    grow_at,
    solid_volume,
    max_solid_volume,
    max_overflows,
    overflows,
    counters,
    max_events,
    inertial_workspace,
):
    """Deposit spheres n_start, n_start+1, ... until n_stop, the bed is full or the volume is met,
    or a centre at grow_at or above was put in the grids (STOP_GRID_FULL: the next sphere could
    rest above their allocated layers), or n_stop - n_start spheres were dropped (STOP_CHUNK_DONE
    with fewer kept: the rest stuck out above the box).

    A sphere that would come to rest sticking out above the box height is not kept; the bed is full
    when more than max_overflows of them come in a row (0: at the first one), overflows[0] counting
    the current run across calls. solid_volume[0] accumulates the deposited volume
    (max_solid_volume <= 0: no limit). A sphere not at rest within max_events events stops the
    deposition with STOP_ERROR, its last position in centers[i]. inertial_workspace: None for
    the quasi-static model, else the inertial model's (inertial.make_inertial_workspace: its
    parameters and counters). numba compiles one specialisation per model and prunes the other
    model's branch (a test of `is None` on an argument), so the quasi-static one is unchanged.
    Returns (number of spheres now in the bed, stop reason).
    """
    final = np.empty(3)
    sup = np.empty(3, dtype=np.int64)
    workspace = make_workspace()
    # One way out of the loop (no return inside it): see settle_sphere. A chunk also ends after
    # as many spheres dropped as it may keep, kept or not: a long run of spheres that stick out
    # (a large max_overflows) returns to the caller, which can then be interrupted.
    i = n_start
    attempts = 0
    reason = STOP_CHUNK_DONE
    while reason == STOP_CHUNK_DONE and i < n_stop and attempts < n_stop - n_start:
        attempts += 1
        # Two kernels rather than one with a branch: each uses all its arrays on its one path,
        # which lets numba prune their reference counts (see settle_sphere).
        if size_mode == SIZES_DISCRETE:
            r, c = discrete_radius(rng, size_cdf, size_values)
        else:
            r, c = tabulated_radius(rng, size_cdf, size_values, class_edges)
        px, py = entry_point(rng, r, box, wall_normals, wall_offsets)
        pz = start_height(px, py, r, grid_sizes, layout, column_top)
        # The motion model's settle step, each called with every array (see settle_sphere): numba
        # keeps the arrays' reference counts in this loop for a branch that skips some (measured:
        # 25 increfs); the branch not taken is pruned at compile time.
        if inertial_workspace is None:
            state = settle_sphere(rng, r, px, py, pz, centers, radii, adhesion, box, wall_normals,
                                  wall_offsets, grid_sizes, layout, head, next_in_cell, final,
                                  sup, counters, workspace, max_events)
        else:
            state = settle_sphere_inertial(rng, r, px, py, pz, centers, radii, adhesion, box,
                                           wall_normals, wall_offsets, grid_sizes, layout, head,
                                           next_in_cell, final, sup, counters,
                                           inertial_workspace, max_events)
        if state == FAILED:
            centers[i, 0], centers[i, 1], centers[i, 2] = final[0], final[1], final[2]
            radii[i] = r
            reason = STOP_ERROR
        elif final[2] + r > box[2]:
            overflows[0] += 1
            if overflows[0] > max_overflows:
                reason = STOP_BED_FULL
        else:
            overflows[0] = 0
            centers[i, 0], centers[i, 1], centers[i, 2] = final[0], final[1], final[2]
            radii[i] = r
            size_class[i] = c
            status[i] = state
            for k in range(3):
                supports[i, k] = sup[k]
            grid_insert(
                i,
                c,
                final[0],
                final[1],
                final[2],
                grid_sizes,
                layout,
                head,
                column_top,
                next_in_cell,
            )
            solid_volume[0] += 4.0 / 3.0 * math.pi * r * r * r
            i += 1
            if max_solid_volume > 0.0 and solid_volume[0] >= max_solid_volume:
                reason = STOP_SOLID_VOLUME
            elif final[2] >= grow_at:
                reason = STOP_GRID_FULL
    return i, reason
