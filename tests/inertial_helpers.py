"""Drop single spheres with the inertial settle step onto hand-built beds (test helper)."""

import numpy as np

from packbed.kernels import deposition as dep
from packbed.kernels import inertial, search
from packbed.kernels.adhesion import ADHESION_CONSTANT
from packbed.kernels.container import box_walls
from packbed.kernels.grid import grid_insert, make_grids


def drop_inertial(centers, radii, radius, x, y, box=(1.0, 1.0, 1.0), k=0.0, seed=0,
                  **motion):
    """settle_sphere_inertial for one sphere dropped at (x, y) onto fixed spheres, set up as
    packing.drop_sphere does for the quasi-static kernel. Returns (status, centre, supports,
    inertial counters, shared counters)."""
    centers = np.ascontiguousarray(centers, dtype=np.float64).reshape(-1, 3)
    radii = np.ascontiguousarray(radii, dtype=np.float64).reshape(-1)
    class_radii = np.unique(np.append(radii, radius))
    box_array = np.array(box, dtype=np.float64)
    grid_sizes, layout, head, column_top = make_grids(2.0 * class_radii, class_radii, box_array)
    next_in_cell = np.empty(max(1, radii.size), dtype=np.int32)
    for i in range(radii.size):
        c = int(np.searchsorted(class_radii, radii[i]))
        grid_insert(i, c, *centers[i], grid_sizes, layout, head, column_top, next_in_cell)
    wall_normals, wall_offsets = box_walls(box[0], box[1])
    z = search.start_height(x, y, radius, grid_sizes, layout, column_top)
    final = np.empty(3)
    sup = np.empty(3, dtype=np.int64)
    counters = np.zeros(dep.N_COUNTERS, dtype=np.int64)
    workspace = inertial.make_inertial_workspace(**motion)
    adhesion = np.array([ADHESION_CONSTANT, k, 0.0, 0.0, 0.0, 0.0, np.inf])
    status = inertial.settle_sphere_inertial(
        np.random.default_rng(seed), radius, float(x), float(y), z, centers, radii, adhesion,
        box_array, wall_normals, wall_offsets, grid_sizes, layout, head, next_in_cell, final,
        sup, counters, workspace, dep.MAX_EVENTS_PER_SPHERE,
    )
    return int(status), final.copy(), sup.copy(), workspace[-1].copy(), counters.copy()
