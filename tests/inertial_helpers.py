"""Drop single spheres with the inertial settle step onto hand-built beds (test helper)."""

import numpy as np

from packbed.kernels import deposition as dep
from packbed.kernels import inertial, search
from packbed.kernels.adhesion import ADHESION_CONSTANT
from packbed.kernels.container import box_walls
from packbed.kernels.grid import grid_insert, make_grids


def _bed(centers, radii, radius, box):
    """Fixed spheres in the grids, as packing.drop_sphere sets them up for the kernels (the
    layers allocated up to the bed's top and a diameter of the moving sphere above it: a sphere
    inserted above the allocated layers would write past the grid's arrays)."""
    centers = np.ascontiguousarray(centers, dtype=np.float64).reshape(-1, 3)
    radii = np.ascontiguousarray(radii, dtype=np.float64).reshape(-1)
    class_radii = np.unique(np.append(radii, radius))
    box_array = np.array(box, dtype=np.float64)
    top = float((centers[:, 2] + radii).max()) if radii.size else 0.0
    grid_sizes, layout, head, column_top = make_grids(2.0 * class_radii, class_radii, box_array,
                                                      top + 2.0 * radius)
    next_in_cell = np.empty(max(1, radii.size), dtype=np.int32)
    for i in range(radii.size):
        c = int(np.searchsorted(class_radii, radii[i]))
        grid_insert(i, c, *centers[i], grid_sizes, layout, head, column_top, next_in_cell)
    return centers, radii, box_array, grid_sizes, layout, head, column_top, next_in_cell


def _settle(bed, radius, position, k, seed, max_events, motion):
    centers, radii, box_array, grid_sizes, layout, head, _, next_in_cell = bed
    wall_normals, wall_offsets = box_walls(box_array[0], box_array[1])
    final = np.empty(3)
    sup = np.empty(3, dtype=np.int64)
    counters = np.zeros(dep.N_COUNTERS, dtype=np.int64)
    workspace = inertial.make_inertial_workspace(**motion)
    adhesion = np.array([ADHESION_CONSTANT, k, 0.0, 0.0, 0.0, 0.0, np.inf])
    status = inertial.settle_sphere_inertial(
        np.random.default_rng(seed), radius, *(float(x) for x in position), centers, radii,
        adhesion, box_array, wall_normals, wall_offsets, grid_sizes, layout, head, next_in_cell,
        final, sup, counters, workspace, max_events,
    )
    return int(status), final.copy(), sup.copy(), workspace[-1].copy(), counters.copy()


def drop_inertial(centers, radii, radius, x, y, box=(1.0, 1.0, 1.0), k=0.0, seed=0,
                  **motion):
    """settle_sphere_inertial for one sphere dropped at (x, y) onto fixed spheres, set up as
    packing.drop_sphere does for the quasi-static kernel. Returns (status, centre, supports,
    inertial counters, shared counters)."""
    bed = _bed(centers, radii, radius, box)
    grid_sizes, layout, column_top = bed[3], bed[4], bed[6]
    z = search.start_height(x, y, radius, grid_sizes, layout, column_top)
    return _settle(bed, radius, (x, y, z), k, seed, dep.MAX_EVENTS_PER_SPHERE, motion)


def settle_from(centers, radii, radius, position, velocity, box=(1.0, 1.0, 1.0), k=0.0, seed=0,
                max_events=dep.MAX_EVENTS_PER_SPHERE, g=9.81):
    """settle_sphere_inertial for one sphere started at an exact position (in contact with fixed
    spheres, say) with an exact velocity. Returns what drop_inertial returns."""
    bed = _bed(centers, radii, radius, box)
    return _settle(bed, radius, position, k, seed, max_events,
                   {"g": g, "velocity": tuple(float(v) for v in velocity)})
