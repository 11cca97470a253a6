"""The container as the layers above the kernels see it: walls, kernel arrays, entry, containment.

A Container names its side walls in one table (name in results files, contact id in
Packing.supports, where it lies), builds the arrays the kernels take (packbed.kernels.container
documents what they mean), says where a sphere may enter, what lies inside, the coordinate that
wall profiles are taken along, and its cross-section area and volume. check, profiles, io, sweep
and plot ask it rather than write a wall id, a wall name or a box dimension of their own.
packbed.packing.Box is the box, packbed.packing.Tube the tube (issue 14).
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

# The tube's one wall (row 0 of kernels.container.tube_walls).
TUBE_WALLS = (Wall("tube", _wall_id(0), "r = D/2 (the tube wall)", "r"),)


class Container:
    """What every layer needs of a container. Subclasses set ``walls`` and ``profile_axis`` and
    implement the methods; a frozen dataclass holds the dimensions (packbed.packing.Box)."""

    kind: str = ""  # its name in configs, the quantities registry and messages: box, tube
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
    def largest_sphere(self) -> float:
        """The largest sphere diameter that fits (the smallest inner extent)."""
        raise NotImplementedError

    # The motion models whose kernels know this container's walls (PackingSpec.motion).
    motions = ("quasistatic", "inertial")

    def fits(self, diameter: float) -> tuple[bool, str]:
        """Whether a sphere of this diameter can be deposited here, and the rule, for messages."""
        limit = self.largest_sphere
        return diameter <= limit, f"at most the smallest inner extent {limit:g}"

    @property
    def volume(self) -> float:
        return self.cross_section_area * self.height

    def as_array(self) -> np.ndarray:
        """The bounding box (lx, ly, height) that the kernels' grids cover, float64."""
        return self.kernel_arrays()[0]


class RectangularContainer(Container):
    """The box [0, lx] x [0, ly] x [0, height] (fields of packbed.packing.Box): four planar walls,
    profiles along x folded over x = 0 and x = lx."""

    kind = "box"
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

    @property
    def largest_sphere(self) -> float:
        return float(min(self.lx, self.ly, self.height))


class CylindricalContainer(Container):
    """The vertical tube of inner diameter D (field ``diameter`` of packbed.packing.Tube) about the
    axis x = y = D/2, floor z = 0, filled up to height: one curved wall. Its grids cover the
    bounding box [0, D] x [0, D]; a sphere enters uniformly over the disc of radius D/2 - r. The
    profile coordinate is the distance from the wall, D/2 - |(x, y) - axis| (packbed.radial)."""

    kind = "tube"
    walls = TUBE_WALLS
    profile_axis = "r"

    @property
    def axis(self) -> tuple[float, float]:
        return 0.5 * self.diameter, 0.5 * self.diameter

    def kernel_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        dims = np.array([self.diameter, self.diameter, self.height], dtype=np.float64)
        return (dims, *_walls.tube_walls(*self.axis, 0.5 * self.diameter))

    def entry_bounds(self, radius: float) -> tuple[tuple[float, float], tuple[float, float]]:
        """The bounding square of the entry disc (a point must also lie in the disc: wall_gaps)."""
        lo, hi = radius, self.diameter - radius
        return (lo, hi), (lo, hi)

    def wall_gaps(self, centers, radii) -> dict[str, np.ndarray]:
        c = np.asarray(centers, dtype=np.float64).reshape(-1, 3)
        r = np.asarray(radii, dtype=np.float64).reshape(-1)
        ax, ay = self.axis
        return {self.walls[0].name: 0.5 * self.diameter - r - np.hypot(c[:, 0] - ax, c[:, 1] - ay)}

    def wall_distance(self, centers) -> np.ndarray:
        """Distance of each centre from the wall (the profile coordinate)."""
        c = np.asarray(centers, dtype=np.float64).reshape(-1, 3)
        ax, ay = self.axis
        return 0.5 * self.diameter - np.hypot(c[:, 0] - ax, c[:, 1] - ay)

    @property
    def cross_section_area(self) -> float:
        return float(np.pi * 0.25 * self.diameter**2)

    @property
    def largest_sphere(self) -> float:
        return float(min(self.diameter, self.height))

    motions = ("quasistatic",)  # kernels/inertial.py knows plane walls only

    def fits(self, diameter: float) -> tuple[bool, str]:
        """A sphere as wide as the tube would touch its wall along a whole circle: no event the
        engine knows (every such packing failed at its second sphere)."""
        rule = (f"narrower than the tube (box.tube.diameter {self.diameter:g}) and at most its "
                f"height {self.height:g}")
        return diameter < self.diameter and diameter <= self.height, rule
