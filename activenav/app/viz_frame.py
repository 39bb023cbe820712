"""What the viewer shows at one step, as plain arrays: `FrameBuilder` turns (task, agent, step)
into a `Frame` that both the rerun logger and the matplotlib snapshot draw (activenav.app.viz).

Map pixel coordinates: the global map is shown as the window of cells [r0, r1) x [c0, c1) around
the scene's bounds (plus a margin), fixed for the episode, so every overlay can be logged in the
same 2D frame without transforms. A world point with continuous cell (row, col) (mapping.grid)
is pixel (x = col - c0, y = row - r0); a world heading yaw is the pixel direction
(cos yaw, -sin yaw), since rows grow southwards.

Planner overlays are the navigation policy's `overlay()` (planners.policy.PlanOverlay: the path,
and for FBE and the OccAnt variants the frontiers and the frontier target). An end-to-end agent
(activenav.endtoend.agent.EndToEndAgent) has no navigation policy, decision or heuristic
direction: its frames carry no plan overlays or camera-reward terms, and its map is what its
camera has seen (its mapper measures the explored area; the network never reads it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from activenav.agent import step_reward
from activenav.sim.config import GOAL_COLOURS, GOAL_RGB
from activenav.task.episodes import Episode
from mapping.cells import EXPLORED, GOAL, OBSTACLE, goal_bit
from planners.policy import PlanOverlay

MAP_COLOURS = {"unknown": (40, 40, 40), "explored": (200, 200, 200), "obstacle": (40, 90, 200)}
"""RGB of the map cell classes (goal cells take their GOAL_RGB colour)."""


@dataclass(frozen=True)
class VizConfig:
    map_margin_m: float = 1.0
    """Margin around the scene bounds in the global-map window."""
    arrow_cells: float = 12.0
    """Length of the body / camera heading arrows, cells."""
    frustum_range_m: float = 5.0
    """Drawn range of the camera frustum (the depth clip)."""
    jpeg_quality: int = 85
    """JPEG quality of the logged RGB frames."""


@dataclass(frozen=True)
class GoalMark:
    category: int
    """Goal category (index into GOAL_COLOURS)."""
    xy_m: tuple[float, float]
    """World position."""
    px: tuple[float, float]
    """Map pixel position."""
    found: bool
    """Already found in this episode."""
    label: str
    """e.g. '2 cyan: unfound'."""


@dataclass
class Frame:
    step: int
    map_rgb: np.ndarray
    """(H, W, 3) uint8 colourised global-map window (MAP_COLOURS, goal colours)."""
    crop_rgb: np.ndarray
    """(125, 125, 3) uint8 colourised egocentric crop, camera heading up."""
    crop_agent_px: tuple[float, float]
    rgb: np.ndarray | None
    depth: np.ndarray | None
    """(H, W) float32 metres."""
    pose: tuple[float, float, float, float]
    """(x_m, y_m, body_yaw_rad, camera_yaw_rad)."""
    camera_height_m: float
    agent_px: tuple[float, float]
    body_vector_px: tuple[float, float]
    camera_vector_px: tuple[float, float]
    frustum_px: np.ndarray
    """(3, 2) polyline left end -> agent -> right end."""
    trajectory_px: np.ndarray
    trajectory_xy_m: np.ndarray
    path_px: np.ndarray | None
    frontier_cells_px: np.ndarray | None
    frontier_centroids_px: np.ndarray | None
    target_px: tuple[float, float] | None
    heuristic_vector_px: tuple[float, float] | None
    heuristic_label: str
    goals: list[GoalMark]
    scalars: dict[str, float] = field(default_factory=dict)


def colourise(maps: np.ndarray) -> np.ndarray:
    """(3, h, w) uint8 maps (mapping.cells channels) -> (h, w, 3) uint8 picture."""
    out = np.empty((*maps.shape[1:], 3), dtype=np.uint8)
    out[:] = MAP_COLOURS["unknown"]
    out[maps[EXPLORED] > 0] = MAP_COLOURS["explored"]
    out[maps[OBSTACLE] > 0] = MAP_COLOURS["obstacle"]
    goal = maps[GOAL]
    if goal.any():
        for k, rgb in enumerate(GOAL_RGB):
            out[(goal & goal_bit(k)) != 0] = tuple(int(255 * c) for c in rgb)
    return out


def _finite(value: float) -> float:
    return value if math.isfinite(value) else float("nan")


def _direction_px(yaw_rad: float, length: float) -> tuple[float, float]:
    return (length * math.cos(yaw_rad), -length * math.sin(yaw_rad))


class FrameBuilder:
    """Builds the Frame of each step of one episode (call `reset` at step 0)."""

    def __init__(self, episode: Episode, config: VizConfig = VizConfig()):
        self.episode = episode
        self.config = config
        self.window = (0, 0, 0, 0)
        self._trajectory: list[tuple[float, float]] = []
        self._explored_before = 0.0

    def reset(self, task, agent) -> None:
        grid = agent.mapper.grid
        xmin, ymin, xmax, ymax = task.world.scene.bounds_m
        m = self.config.map_margin_m
        r0, c0 = grid.world_to_cell(xmin - m, ymax + m)
        r1, c1 = grid.world_to_cell(xmax + m, ymin - m)
        self.window = (int(np.clip(r0, 0, grid.rows - 1)), int(np.clip(r1 + 1, 1, grid.rows)),
                       int(np.clip(c0, 0, grid.cols - 1)), int(np.clip(c1 + 1, 1, grid.cols)))
        self._trajectory = []
        self._explored_before = agent.mapper.explored_area_m2

    def _px(self, grid, x_m: float, y_m: float) -> tuple[float, float]:
        row, col = grid.point_to_cell_float(x_m, y_m)
        return (col - self.window[2], row - self.window[0])

    def _cells_px(self, cells) -> np.ndarray:
        cells = np.asarray(cells, dtype=np.float64).reshape(-1, 2)
        return np.stack([cells[:, 1] - self.window[2] + 0.5, cells[:, 0] - self.window[0] + 0.5], axis=1)

    def build(self, step_index: int, task, agent, step) -> Frame:
        grid, cfg, world = agent.mapper.grid, self.config, task.world
        pose = world.pose
        obs = step.observation if step is not None else world.observe()
        r0, r1, c0, c1 = self.window
        agent_px = self._px(grid, pose.x_m, pose.y_m)
        self._trajectory.append((pose.x_m, pose.y_m))
        half_fov = math.radians(world.camera_cfg.hfov_deg) / 2
        reach = cfg.frustum_range_m / grid.resolution_m
        left = _direction_px(pose.camera_yaw_rad + half_fov, reach)
        right = _direction_px(pose.camera_yaw_rad - half_fov, reach)
        frustum = np.array([[agent_px[0] + left[0], agent_px[1] + left[1]], agent_px,
                            [agent_px[0] + right[0], agent_px[1] + right[1]]])
        decision = getattr(agent, "decision", None)  # None for an end-to-end agent
        heuristic = decision.heuristic if decision is not None else None
        heuristic_vec, heuristic_label = None, ""
        if heuristic is not None:
            length = cfg.arrow_cells * 1.5
            if heuristic.point_xy_m is not None:
                hx, hy = self._px(grid, *heuristic.point_xy_m)
                length = math.hypot(hx - agent_px[0], hy - agent_px[1])
            heuristic_vec = _direction_px(heuristic.world_yaw_rad, length)
            heuristic_label = "heuristic" if heuristic.index >= 0 else "heuristic (fallback)"
        nav_policy = getattr(agent, "nav_policy", None)
        overlay = nav_policy.overlay() if nav_policy is not None else PlanOverlay()
        path, target_cell = overlay.path, overlay.target_cell
        cells_px = centroids_px = None
        if overlay.frontier_cells:
            cells_px = self._cells_px(np.concatenate(overlay.frontier_cells))
            centroids_px = self._cells_px(overlay.frontier_centroids)
        goals = []
        for i, (colour, gx, gy) in enumerate(self.episode.goals):
            found = i < task.goals_found
            goals.append(GoalMark(GOAL_COLOURS.index(colour), (gx, gy), self._px(grid, gx, gy), found,
                                  f"{i + 1} {colour}: {'found' if found else 'unfound'}"))
        explored = agent.mapper.explored_area_m2
        scalars = {"explored_m2": explored, "new_area_m2": explored - self._explored_before,
                   "goals_found": float(task.goals_found), "walked_m": task.walked_m,
                   "distance_to_goal_m": _finite(task.distance_to_goal_m()) if not task.done else 0.0}
        if step is not None:
            scalars["collided"] = float(step.collided)
            if decision is not None and decision.camera_obs is not None:
                terms = step_reward(decision, self._explored_before, explored, pose)
                scalars.update({f"reward/{k}": v for k, v in terms.as_dict().items()})
                scalars["reward/total"] = terms.total
        self._explored_before = explored
        traj_m = np.asarray(self._trajectory, dtype=np.float64)
        crop = agent.mapper.crop()
        return Frame(
            step=step_index, map_rgb=colourise(agent.mapper.maps[:, r0:r1, c0:c1]), crop_rgb=colourise(crop),
            crop_agent_px=(crop.shape[2] / 2, crop.shape[1] / 2), rgb=obs.rgb, depth=obs.depth,
            pose=(pose.x_m, pose.y_m, pose.yaw_rad, pose.camera_yaw_rad), camera_height_m=world.camera_cfg.height_m,
            agent_px=agent_px, body_vector_px=_direction_px(pose.yaw_rad, cfg.arrow_cells),
            camera_vector_px=_direction_px(pose.camera_yaw_rad, cfg.arrow_cells), frustum_px=frustum,
            trajectory_px=np.array([self._px(grid, x, y) for x, y in traj_m]), trajectory_xy_m=traj_m,
            path_px=None if path is None or len(path) == 0 else self._cells_px(path),
            frontier_cells_px=cells_px, frontier_centroids_px=centroids_px,
            target_px=None if target_cell is None else tuple(self._cells_px(target_cell)[0]),
            heuristic_vector_px=heuristic_vec, heuristic_label=heuristic_label, goals=goals, scalars=scalars)
