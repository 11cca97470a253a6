"""The container's side walls, behind one small interface used by the deposition kernel.

The box [0, Lx] x [0, Ly] has four vertical planar walls, each an inward unit normal n and an
offset o, so that the gap of a sphere of radius r centred at p is n . p - o - r. Walls carry
negative contact ids (WALL_ID_BASE - w) so that they sit beside sphere indices in one support list.
A cylindrical container would replace the functions of this module (gap, normal, the gap along an
arc, the entry point, the groove axis) and nothing else.
"""

import numpy as np

from packbed.kernels.jit import kernel

N_WALLS = 4
WALL_ID_BASE = -2  # wall w has contact id -2 - w: -2 x=0, -3 x=Lx, -4 y=0, -5 y=Ly
NO_SUPPORT = -1


def box_walls(lx, ly):
    """Inward normals (4, 3) and offsets (4,) of the walls x=0, x=Lx, y=0, y=Ly."""
    normals = np.array(
        [[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, -1.0, 0.0]], dtype=np.float64
    )
    offsets = np.array([0.0, -lx, 0.0, -ly], dtype=np.float64)
    return normals, offsets


@kernel
def wall_id(w):
    """Contact id of wall number w."""
    return WALL_ID_BASE - w


@kernel
def wall_index(contact_id):
    """Wall number of a (negative) wall contact id."""
    return WALL_ID_BASE - contact_id


@kernel
def wall_gap(wall_normals, wall_offsets, w, px, py, pz, r):
    """Distance between a sphere's surface and wall w (negative when it crosses the wall)."""
    return (wall_normals[w, 0] * px + wall_normals[w, 1] * py + wall_normals[w, 2] * pz
            - wall_offsets[w] - r)


@kernel
def wall_arc_coefficients(wall_normals, wall_offsets, w, qx, qy, qz, rho, ux, uy, uz, vx, vy, vz,
                          r):
    """(D, A, B) of the wall gap D + A cos s + B sin s along the arc Q + rho (cos s u + sin s v)."""
    nx, ny, nz = wall_normals[w, 0], wall_normals[w, 1], wall_normals[w, 2]
    D = nx * qx + ny * qy + nz * qz - wall_offsets[w] - r
    A = rho * (nx * ux + ny * uy + nz * uz)
    B = rho * (nx * vx + ny * vy + nz * vz)
    return D, A, B


@kernel
def entry_point(rng, r, box):
    """Uniformly random (x, y) of a sphere entering at the top, inside the side walls."""
    x = r + (box[0] - 2.0 * r) * rng.random()
    y = r + (box[1] - 2.0 * r) * rng.random()
    return x, y
