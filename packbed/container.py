"""The container as the layers above the kernels see it: walls, kernel arrays, entry, containment.

A Container names its side walls in one table (name in results files, contact id in
Packing.supports, where it lies), builds the arrays the kernels take (packbed.kernels.container
documents what they mean), says where a sphere may enter, what lies inside, the coordinate that
wall profiles are taken along, and its cross-section area and volume. check, profiles, io, sweep
and plot ask it rather than write a wall id, a wall name or a box dimension of their own.
packbed.packing.Box is the box; a tube (issue 14) is the next.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from packbed.kernels import container as _walls

NO_SUPPORT = _walls.NO_SUPPORT


@dataclass(frozen=True)
class Wall:
    """One side wall: its name (results files' wall scale), its contact id in Packing.supports,
    where it lies, and the coordinate its normal runs along."""

    name: str
    contact_id: int
    description: str
    axis: str


# The kernels' rule for contact ids, called uncompiled (no compilation at import).
_wall_id = getattr(_walls.wall_id, "py_func", _walls.wall_id)
BOX_WALLS = tuple(
    Wall(name, _wall_id(w), description, name[0])
    for w, (name, description) in enumerate(
        (("x0", "x = 0"), ("x1", "x = lx"), ("y0", "y = 0"), ("y1", "y = ly"))
    )
)


class Container:
    """What every layer needs of a container. Subclasses set ``walls`` and ``profile_axis`` and
    implement the methods; a frozen dataclass holds the dimensions (packbed.packing.Box)."""

    walls: tuple[Wall, ...] = ()
    profile_axis: str = ""  # the coordinate wall profiles are taken along

    def wall(self, key: str | int) -> Wall:
        """The wall of this name or contact id."""
        for w in self.walls:
            if key in (w.name, w.contact_id):
                return w
        options = ", ".join(f"{w.name} ({w.contact_id})" for w in self.walls)
        raise ValueError(f"no wall {key!r} in this container, options: {options}")

    def supports_description(self) -> str:
        """What the contact ids in Packing.supports mean, for file metadata."""
        walls = ", ".join(f"{w.contact_id} {w.description}" for w in self.walls)
        return f"sphere indices >= 0, walls {walls}, {NO_SUPPORT} unused"

    def kernel_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(dims, wall_normals, wall_offsets) as the kernels take them."""
        raise NotImplementedError

    def entry_bounds(self, radius: float) -> tuple[tuple[float, float], tuple[float, float]]:
        """The (x, y) ranges where a sphere of this radius may enter (kernels' entry_point)."""
        raise NotImplementedError

    def wall_gaps(self, centers, radii) -> dict[str, np.ndarray]:
        """Gap between each sphere's surface and each side wall, by wall name."""
        raise NotImplementedError

    def contains(self, centers, radii, tol: float = 0.0) -> np.ndarray:
        """Mask of spheres inside the walls, above the floor and below the height, to tol radii."""
        c = np.asarray(centers, dtype=np.float64).reshape(-1, 3)
        r = np.asarray(radii, dtype=np.float64).reshape(-1)
        slack = tol * r
        inside = (c[:, 2] - r >= -slack) & (c[:, 2] + r <= self.height + slack)
        for gap in self.wall_gaps(c, r).values():
            inside &= gap >= -slack
        return inside

    @property
    def profile_walls(self) -> tuple[float, float]:
        """Positions along profile_axis of the two walls a profile is folded over."""
        raise NotImplementedError

    @property
    def cross_section_area(self) -> float:
        raise NotImplementedError

    @property
    def volume(self) -> float:
        return self.cross_section_area * self.height


class RectangularContainer(Container):
    """The box [0, lx] x [0, ly] x [0, height] (fields of packbed.packing.Box): four planar walls,
    profiles along x folded over x = 0 and x = lx."""

    walls = BOX_WALLS
    profile_axis = "x"

    def kernel_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        dims = np.array([self.lx, self.ly, self.height], dtype=np.float64)
        return (dims, *_walls.box_walls(self.lx, self.ly))

    def entry_bounds(self, radius: float) -> tuple[tuple[float, float], tuple[float, float]]:
        return (radius, self.lx - radius), (radius, self.ly - radius)

    def wall_gaps(self, centers, radii) -> dict[str, np.ndarray]:
        c = np.asarray(centers, dtype=np.float64).reshape(-1, 3)
        r = np.asarray(radii, dtype=np.float64).reshape(-1)
        _, normals, offsets = self.kernel_arrays()
        return {  # the kernels' wall_gap, term by term
            w.name: normals[k, 0] * c[:, 0] + normals[k, 1] * c[:, 1] + normals[k, 2] * c[:, 2]
            - offsets[k] - r
            for k, w in enumerate(self.walls)
        }

    @property
    def profile_walls(self) -> tuple[float, float]:
        return 0.0, float(self.lx)

    @property
    def cross_section_area(self) -> float:
        return float(self.lx * self.ly)
