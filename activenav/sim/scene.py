"""The one scene type every source (procedural, LIFULL plan, ROS map) produces.

A scene is a set of oriented boxes standing on a flat floor at z = 0: walls (full height) and
fixtures/furniture (their own height). World frame: x east, y north, z up, metres.
"""

import math
from dataclasses import dataclass, field


MAX_EXTENT_M = 240.0
"""Largest side of a scene's bounding box: the side of the agent's global map (3000 cells of
0.08 m, DESIGN.md). A larger floor cannot be mapped, and rasterising one (a plan with a wall to
x = 1e7) would take gigabytes, so loaders refuse it before any raster is made."""


def check_extent(source, bounds_m) -> None:
    """SceneFormatError (one line naming `source`) when the (xmin, ymin, xmax, ymax) box is not
    finite or a side exceeds MAX_EXTENT_M."""
    from activenav.errors import SceneFormatError

    xmin, ymin, xmax, ymax = (float(v) for v in bounds_m)
    if not all(math.isfinite(v) for v in (xmin, ymin, xmax, ymax)):
        raise SceneFormatError(source, "coordinates are not finite numbers")
    width, height = xmax - xmin, ymax - ymin
    if max(width, height) > MAX_EXTENT_M:
        raise SceneFormatError(source, f"spans {width:.0f} x {height:.0f} m; at most {MAX_EXTENT_M:.0f} m a side "
                                       "(the agent's map) is supported")


@dataclass(frozen=True)
class Box:
    """An oriented box standing on the floor."""

    cx_m: float
    """Centre x."""
    cy_m: float
    """Centre y."""
    half_x_m: float
    """Half extent along the box's own x axis."""
    half_y_m: float
    """Half extent along the box's own y axis."""
    height_m: float
    """Height above the floor."""
    yaw_rad: float = 0.0
    """Rotation of the box's x axis from world +x, counter-clockwise."""


@dataclass(frozen=True)
class Scene:
    scene_id: str
    """Resolvable identifier (see activenav.sim.scenes for the schemes)."""
    walls: tuple[Box, ...]
    """Wall boxes (door openings already cut out)."""
    fixtures: tuple[Box, ...] = ()
    """Furniture and fixture boxes."""
    bounds_m: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    """(xmin, ymin, xmax, ymax) enclosing all geometry."""
    meta: dict = field(default_factory=dict, compare=False, hash=False)
    """Source-specific extras (e.g. the file it came from)."""


def door_keepout(vertical: bool, pos_m: float, lo_m: float, hi_m: float, depth_m: float,
                 margin_m: float) -> tuple[float, float, float, float]:
    """(xmin, ymin, xmax, ymax) kept free of furniture around a door in a wall along y at x = pos_m
    (vertical) or along x at y = pos_m, spanning lo_m..hi_m: depth_m off the wall on both sides
    and margin_m past the door's edges."""
    if vertical:
        return (pos_m - depth_m, lo_m - margin_m, pos_m + depth_m, hi_m + margin_m)
    return (lo_m - margin_m, pos_m - depth_m, hi_m + margin_m, pos_m + depth_m)

