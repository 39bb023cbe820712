"""MultiON episodes and their seeded generation on a ground-truth navigable grid.

An m-ON episode is a start pose and m goal cylinders of distinct colours, to be found in order.
Generation follows DESIGN.md section 4: start and goals lie on one connected navigable component,
and each leg (start->g1, g1->g2, ...) has a geodesic length in [min_leg_m, max_leg_m] (2-20 m).
Since the first leg is >= 2 m > the 1.5 m FOUND radius, no goal is found at the start.

Sampling, per episode: draw a start cell uniformly on the component, compute the geodesic distance
field from it, draw the next goal uniformly among the admissible cells whose distance lies in the
leg range, compute the field from that goal, and so on; an empty candidate set restarts the episode
from a fresh start. One distance field per leg, so an attempt costs m field computations.

Goal cells must be "clear": navigable for the body and at least `goal_margin_m` from any
non-navigable cell, so a goal cylinder (radius 0.15 m) stands in free space, not in furniture or
a wall, and does not plug a body-wide gap. Goals are not carved out of the grid when measuring
geodesics (as MultiON, whose navmesh ignores the inserted cylinders).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from activenav.errors import InputError
from activenav.sim.config import GOAL_COLOURS
from mapping.grid import wrap_angle

log = logging.getLogger(__name__)


class GridLike(Protocol):
    """The part of activenav.sim.navgrid.NavGrid that episode generation uses."""

    resolution_m: float
    navigable: np.ndarray

    def center_of(self, row: int, col: int) -> tuple[float, float]: ...

    def component_labels(self) -> np.ndarray: ...

    def distance_field_m(self, x_m: float, y_m: float) -> np.ndarray: ...


class EpisodeGenerationError(InputError):
    """A scene that cannot host the requested m-ON episodes (too small, too fragmented)."""


@dataclass(frozen=True)
class Episode:
    """One m-ON episode: where the agent starts and the goals it must find, in order."""

    episode_id: str
    """Identifier, unique within a dataset."""
    scene_id: str
    """Scene identifier resolvable by activenav.sim.scenes.load_scene."""
    start_xy_m: tuple[float, float]
    """Start position of the body centre (world x, y)."""
    start_yaw_rad: float
    """Start body heading, CCW from +x, in (-pi, pi]. The camera starts aligned with the body."""
    goals: tuple[tuple[str, float, float], ...]
    """(category, x_m, y_m) of each goal, in the order they must be found."""
    geodesic_distances_m: tuple[float, ...]
    """Geodesic length of each leg: start->g1, g1->g2, ...; one per goal."""

    @property
    def geodesic_distance_m(self) -> float:
        """Total geodesic length start->g1->...->gm (the d of SPL)."""
        return float(sum(self.geodesic_distances_m))

    @property
    def num_goals(self) -> int:
        return len(self.goals)


@dataclass(frozen=True)
class EpisodeConfig:
    """Constraints of episode generation (DESIGN.md section 4)."""

    min_leg_m: float = 2.0
    """Smallest geodesic distance between successive points (start->g1, g1->g2, ...)."""
    max_leg_m: float = 20.0
    """Largest geodesic distance between successive points."""
    goal_margin_m: float = 0.15
    """Least distance from a goal centre to a non-navigable cell. With a 0.1 m body radius the
    goal centre is >= 0.25 m from any obstacle, so a 0.15 m goal cylinder stays in free space."""
    min_separation_m: float = 0.6
    """Least Euclidean distance between any two of start and goals (no overlapping cylinders,
    no start inside a goal)."""
    component: str = "largest"
    """Which connected component hosts episodes: "largest", or "area" (each attempt draws a
    component with probability proportional to its area)."""
    max_attempts: int = 200
    """Attempts (fresh start cells) per episode before giving up on the scene."""


def clear_goal_mask(navgrid: GridLike, goal_margin_m: float) -> np.ndarray:
    """Navigable cells whose centre is at least goal_margin_m from any non-navigable cell."""
    from scipy import ndimage  # on use: input errors need no scipy (activenav.app.cli)

    navigable = np.asarray(navgrid.navigable, dtype=bool)
    # Distance (cells) from each navigable cell to the nearest non-navigable one; the grid border
    # counts as non-navigable (nothing is known beyond it).
    padded = np.pad(navigable, 1, constant_values=False)
    clearance_m = ndimage.distance_transform_edt(padded)[1:-1, 1:-1] * navgrid.resolution_m
    # A cell adjacent to an obstacle has clearance 1 cell; its centre is half a cell from the edge.
    return navigable & (clearance_m - 0.5 * navgrid.resolution_m >= goal_margin_m - 1e-9)


class _Sampler:
    """Draws episodes on one navigable grid; shared precomputation across episodes."""

    def __init__(self, navgrid: GridLike, num_goals: int, config: EpisodeConfig):
        self.grid = navgrid
        self.num_goals = num_goals
        self.config = config
        self.labels = np.asarray(navgrid.component_labels())
        self.clear = clear_goal_mask(navgrid, config.goal_margin_m)
        ids, areas = np.unique(self.labels[self.labels > 0], return_counts=True)
        self.component_ids = ids
        self.component_areas = areas
        self.cell_x, self.cell_y = cell_centres(navgrid)
        self._cells: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        """Per component id: its cells (flat indices) and its clear-goal mask (flat)."""

    def pick_component(self, rng: np.random.Generator) -> int:
        if self.config.component == "largest":
            return int(self.component_ids[np.argmax(self.component_areas)])
        probs = self.component_areas / self.component_areas.sum()
        return int(rng.choice(self.component_ids, p=probs))

    def attempt(self, rng: np.random.Generator) -> tuple[list[tuple[float, float]], list[float]] | None:
        """One try: [start, g1, ..., gm] positions and leg lengths, or None if it dead-ends."""
        cfg = self.config
        component_id = self.pick_component(rng)
        if component_id not in self._cells:
            component = self.labels == component_id
            self._cells[component_id] = (np.flatnonzero(component), (component & self.clear).ravel())
        start_cells, goal_ok = self._cells[component_id]
        shape = self.labels.shape
        cell = int(start_cells[rng.integers(len(start_cells))])
        points = [self.grid.center_of(*np.unravel_index(cell, shape))]
        legs: list[float] = []
        for _ in range(self.num_goals):
            field = np.asarray(self.grid.distance_field_m(*points[-1])).ravel()
            ok = goal_ok & (field >= cfg.min_leg_m) & (field <= cfg.max_leg_m)
            candidates = np.flatnonzero(ok)
            candidates = self._separated(candidates, points)
            if len(candidates) == 0:
                return None
            cell = int(candidates[rng.integers(len(candidates))])
            points.append(self.grid.center_of(*np.unravel_index(cell, shape)))
            legs.append(float(field[cell]))
        return points, legs

    def _separated(self, cells: np.ndarray, points: list) -> np.ndarray:
        """Keep the cells whose centres are min_separation_m from every point so far."""
        xs, ys = self.cell_x.ravel()[cells], self.cell_y.ravel()[cells]
        keep = np.ones(len(cells), dtype=bool)
        for px, py in points:
            keep &= np.hypot(xs - px, ys - py) >= self.config.min_separation_m
        return cells[keep]


def cell_centres(navgrid: GridLike) -> tuple[np.ndarray, np.ndarray]:
    """World x and y of every cell centre, as two arrays shaped like the grid.

    Cell centres are affine in (row, col); the map is recovered from three probes of
    navgrid.center_of so this stays independent of the grid's orientation convention.
    """
    rows, cols = np.indices(np.asarray(navgrid.navigable).shape, dtype=np.float64)
    x0, y0 = navgrid.center_of(0, 0)
    xr, yr = navgrid.center_of(1, 0)
    xc, yc = navgrid.center_of(0, 1)
    return x0 + rows * (xr - x0) + cols * (xc - x0), y0 + rows * (yr - y0) + cols * (yc - y0)


def generate_episodes(
    scene_id: str,
    navgrid: GridLike,
    num_episodes: int,
    num_goals: int,
    rng: np.random.Generator,
    config: EpisodeConfig = EpisodeConfig(),
    first_episode_index: int = 0,
) -> list[Episode]:
    """Draw `num_episodes` m-ON episodes (m = num_goals) on `navgrid`, deterministically from `rng`.

    Episode ids are str(first_episode_index + i). Raises EpisodeGenerationError naming the scene
    when an episode cannot be drawn within config.max_attempts tries.
    """
    if not 1 <= num_goals <= len(GOAL_COLOURS):
        raise ValueError(f"num_goals must be in 1..{len(GOAL_COLOURS)}, got {num_goals}")
    if num_episodes < 0:
        raise ValueError(f"num_episodes must be >= 0, got {num_episodes}")
    if config.component not in ("largest", "area"):
        raise ValueError(f"config.component must be 'largest' or 'area', got {config.component!r}")
    sampler = _Sampler(navgrid, num_goals, config)
    if len(sampler.component_ids) == 0:
        raise EpisodeGenerationError(scene_id, "no navigable cell to place an episode on")
    episodes = []
    for i in range(num_episodes):
        for _ in range(config.max_attempts):
            drawn = sampler.attempt(rng)
            if drawn is not None:
                break
        else:
            raise EpisodeGenerationError(
                scene_id,
                f"cannot place a {num_goals}-ON episode (legs {config.min_leg_m:g}-"
                f"{config.max_leg_m:g} m on one connected component) in {config.max_attempts} tries",
            )
        points, legs = drawn
        colours = rng.choice(len(GOAL_COLOURS), size=num_goals, replace=False)
        yaw = wrap_angle(float(rng.uniform(-math.pi, math.pi)))
        goals = tuple(
            (GOAL_COLOURS[int(k)], float(x), float(y)) for k, (x, y) in zip(colours, points[1:])
        )
        episodes.append(
            Episode(
                episode_id=str(first_episode_index + i),
                scene_id=scene_id,
                start_xy_m=(float(points[0][0]), float(points[0][1])),
                start_yaw_rad=yaw,
                goals=goals,
                geodesic_distances_m=tuple(legs),
            )
        )
    log.debug("generated %d %d-ON episodes on %s", num_episodes, num_goals, scene_id)
    return episodes
