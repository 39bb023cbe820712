"""The pybullet world: static scene boxes, goal cylinders, the agent body and its pannable camera.

One `World` owns one private pybullet DIRECT client (several Worlds can live in one process).
Geometry: a floor box with its top at z = 0, wall boxes of `WorldConfig.wall_height_m`, fixture
boxes of their own height, goal cylinders (visual only: they never block the agent).

Motion is kinematic. The agent body is a vertical cylinder taller than every fixture, so collision
is an exact 2D test of its footprint disc against the wall and fixture footprints
(activenav.sim.collision): FORWARD sweeps the disc along the body heading; on contact the agent
SLIDES along the obstacle for the rest of the step (Habitat's allow_sliding, the MultiON default;
`CollisionConfig(slide=False)` stops it at the contact instead). Either way `collided` is True,
`moved_m` is the straight-line distance actually covered, and the disc never overlaps a box.

Sensors: RGB, planar z-depth along the optical axis in metres (like Habitat) clipped to
[min_depth_m, max_depth_m] with no return reading the max, and a semantic mask (0 = not a goal,
k + 1 = goal of category k). Two renderers (`World(renderer=...)`), same geometry:
- "pybullet" (RENDERER_PYBULLET, the reference): pybullet's ER_TINY_RENDERER (CPU) gives RGB, the
  depth buffer and the segmentation buffer in one rasterisation.
- "raycast" (RENDERER_RAYCAST): depth and semantic from activenav.sim.raycast, exact per-column
  ray casting that exploits the scene's vertical prisms (several times faster); RGB, for
  visualisation only, is still rasterised by pybullet, and only when observe(rgb=True) asks.
observe(rgb=False) returns Observation.rgb = None with either renderer.
"""

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


def _import_pybullet():
    """pybullet, imported without the 'pybullet build time: ...' line its C code writes to stderr
    on import (noise in every command's output); errors still raise as usual."""
    import os
    import sys

    sys.stderr.flush()
    saved, devnull = os.dup(2), os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        import pybullet
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)
    return pybullet


p = _import_pybullet()

from activenav.sim.actions import CameraAction, NavAction
from activenav.sim.camera import ClipPlanes, clip_depth, linearise_depth, vertical_fov_deg
from activenav.sim.collision import CollisionConfig, Obstacles, move_disc
from activenav.sim.config import GOAL_RGB, AgentConfig, CameraConfig, GoalConfig, WorldConfig
from activenav.sim.raycast import Raycaster
from activenav.sim.scene import Box, Scene
from mapping.grid import wrap_angle

WALL_RGBA = (0.82, 0.82, 0.80, 1.0)
"""Flat colour of the walls (light grey)."""
FLOOR_RGBA = (0.40, 0.38, 0.36, 1.0)
"""Flat colour of the floor (darker grey)."""
FIXTURE_RGBA = (0.55, 0.36, 0.20, 1.0)
"""Flat colour of fixtures and furniture (brown)."""
FLOOR_MARGIN_M = 2.0
"""The floor extends this far beyond the scene bounds."""
FLOOR_THICKNESS_M = 0.02
"""Thickness of the floor box (its top face is z = 0)."""
RENDERER_PYBULLET = "pybullet"
"""Depth + semantic + RGB from pybullet's tiny renderer (the reference)."""
RENDERER_RAYCAST = "raycast"
"""Depth + semantic from activenav.sim.raycast; RGB from pybullet only on request."""
RENDERERS = (RENDERER_PYBULLET, RENDERER_RAYCAST)


@dataclass(frozen=True)
class LightConfig:
    direction: tuple[float, float, float] = (0.4, 0.7, 1.0)
    """Direction towards the light in the world frame; differs per wall orientation so faces shade apart."""
    ambient: float = 0.6
    """Ambient coefficient of the tiny renderer."""
    diffuse: float = 0.35
    """Diffuse coefficient."""
    specular: float = 0.0
    """Specular coefficient (off: flat surfaces read as their colour)."""


@dataclass(frozen=True)
class AgentPose:
    x_m: float
    """Body centre x."""
    y_m: float
    """Body centre y."""
    yaw_rad: float
    """Body heading, CCW from +x, wrapped to (-pi, pi]."""
    camera_yaw_rad: float
    """Camera heading in the world frame, wrapped to (-pi, pi]."""


@dataclass(frozen=True)
class StepResult:
    collided: bool
    """The move touched a wall or fixture (the agent stopped or slid)."""
    moved_m: float
    """Straight-line distance between the body centre before and after the step."""


@dataclass(frozen=True)
class Observation:
    rgb: np.ndarray | None
    """uint8 (H, W, 3); None when observe(rgb=False)."""
    depth: np.ndarray
    """float32 (H, W), planar depth in metres, clipped to the sensor range."""
    semantic: np.ndarray
    """uint8 (H, W): 0 = not a goal, k + 1 = goal of category k."""
    pose: AgentPose
    """Exact pose when the frame was taken."""


class World:
    """A scene in a private pybullet DIRECT client with one agent and its camera (see module doc)."""

    def __init__(self, scene: Scene, agent: AgentConfig = AgentConfig(), camera: CameraConfig = CameraConfig(),
                 world: WorldConfig = WorldConfig(), goal: GoalConfig = GoalConfig(),
                 collision: CollisionConfig = CollisionConfig(), light: LightConfig = LightConfig(),
                 clip: ClipPlanes = ClipPlanes(), renderer: str = RENDERER_PYBULLET):
        if renderer not in RENDERERS:
            raise ValueError(f"renderer {renderer!r} not in {RENDERERS}")
        self.renderer = renderer
        self.render_rgb = True
        """Whether observe() renders RGB by default (off for headless runs that only map)."""
        self.scene = scene
        self.agent_cfg = agent
        self.camera_cfg = camera
        self.world_cfg = world
        self.goal_cfg = goal
        self.collision_cfg = collision
        self.light_cfg = light
        self.clip = clip
        self._client: int | None = p.connect(p.DIRECT)
        self.obstacles = Obstacles(tuple(scene.walls) + tuple(scene.fixtures))
        self._add_floor()
        for b in scene.walls:
            self._add_box(b, world.wall_height_m, WALL_RGBA)
        for b in scene.fixtures:
            self._add_box(b, b.height_m, FIXTURE_RGBA)
        self._raycaster: Raycaster | None = None
        if renderer == RENDERER_RAYCAST:
            boxes = tuple(scene.walls) + tuple(scene.fixtures)
            heights = [world.wall_height_m] * len(scene.walls) + [b.height_m for b in scene.fixtures]
            self._raycaster = Raycaster(boxes, heights, self._floor_extent(), camera, goal)
        self._goal_bodies: list[int] = []
        self._semantic_lut = np.zeros(1, dtype=np.uint8)
        self._projection = p.computeProjectionMatrixFOV(
            vertical_fov_deg(camera), camera.width_px / camera.height_px, clip.near_m, clip.far_m,
            physicsClientId=self._client)
        self._xy: np.ndarray | None = None
        self._yaw = 0.0
        self._cam_yaw = 0.0

    # ----------------------------------------------------------------- construction
    def _floor_extent(self) -> tuple[float, float, float, float]:
        xmin, ymin, xmax, ymax = self.scene.bounds_m
        if xmin == xmax or ymin == ymax:
            boxes = tuple(self.scene.walls) + tuple(self.scene.fixtures)
            reach = [max(b.half_x_m, b.half_y_m) * math.sqrt(2.0) for b in boxes]
            xs = [b.cx_m for b in boxes] or [0.0]
            ys = [b.cy_m for b in boxes] or [0.0]
            r = max(reach, default=0.0)
            xmin, xmax, ymin, ymax = min(xs) - r, max(xs) + r, min(ys) - r, max(ys) + r
        return xmin - FLOOR_MARGIN_M, ymin - FLOOR_MARGIN_M, xmax + FLOOR_MARGIN_M, ymax + FLOOR_MARGIN_M

    def _add_floor(self) -> None:
        xmin, ymin, xmax, ymax = self._floor_extent()
        half = [(xmax - xmin) / 2.0, (ymax - ymin) / 2.0, FLOOR_THICKNESS_M / 2.0]
        centre = [(xmin + xmax) / 2.0, (ymin + ymax) / 2.0, -FLOOR_THICKNESS_M / 2.0]
        self._body(p.GEOM_BOX, dict(halfExtents=half), FLOOR_RGBA, centre, 0.0, collide=True)

    def _add_box(self, b: Box, height_m: float, rgba: tuple[float, ...]) -> int:
        half = [b.half_x_m, b.half_y_m, height_m / 2.0]
        return self._body(p.GEOM_BOX, dict(halfExtents=half), rgba, [b.cx_m, b.cy_m, height_m / 2.0], b.yaw_rad,
                          collide=True)

    def _body(self, geom: int, size: dict, rgba: Sequence[float], pos: Sequence[float], yaw_rad: float,
              collide: bool) -> int:
        c = self._client
        vis = p.createVisualShape(geom, rgbaColor=list(rgba), physicsClientId=c, **size)
        col = -1
        if collide:
            col_size = dict(size)
            if "length" in col_size:
                col_size["height"] = col_size.pop("length")
            col = p.createCollisionShape(geom, physicsClientId=c, **col_size)
        orn = p.getQuaternionFromEuler([0.0, 0.0, yaw_rad])
        return p.createMultiBody(0.0, col, vis, list(pos), orn, physicsClientId=c)

    # ----------------------------------------------------------------- public API
    @property
    def client_id(self) -> int:
        """The private pybullet client (for direct queries such as getClosestPoints)."""
        if self._client is None:
            raise RuntimeError("World is closed")
        return self._client

    def set_goals(self, goals: Sequence[tuple[int, float, float]]) -> None:
        """Place goal cylinders (category index 0..7, x_m, y_m), replacing any previous ones."""
        c = self.client_id
        for uid in self._goal_bodies:
            p.removeBody(uid, physicsClientId=c)
        self._goal_bodies = []
        categories = []
        for k, x, y in goals:
            k = int(k)
            if not 0 <= k < len(GOAL_RGB):
                raise ValueError(f"goal category {k} outside 0..{len(GOAL_RGB) - 1}")
            size = dict(radius=self.goal_cfg.radius_m, length=self.goal_cfg.height_m)
            uid = self._body(p.GEOM_CYLINDER, size, (*GOAL_RGB[k], 1.0), [x, y, self.goal_cfg.height_m / 2.0], 0.0,
                             collide=False)
            self._goal_bodies.append(uid)
            categories.append(k)
        # Segmentation ids are body unique ids (-1 = background): lut[uid + 1] -> semantic class.
        lut = np.zeros(max(self._goal_bodies, default=0) + 2, dtype=np.uint8)
        for uid, k in zip(self._goal_bodies, categories):
            lut[uid + 1] = k + 1
        self._semantic_lut = lut
        if self._raycaster is not None:
            self._raycaster.set_goals(np.array([(x, y) for _, x, y in goals], dtype=np.float64), categories)

    def reset_agent(self, x_m: float, y_m: float, yaw_rad: float, camera_yaw_rad: float | None = None) -> None:
        """Place the agent; the camera heading defaults to the body heading. The body disc must be free."""
        clearance = float(self.obstacles.clearance(np.array([x_m, y_m]))[0])
        if clearance < self.agent_cfg.radius_m:
            raise ValueError(f"agent at ({x_m:.3f}, {y_m:.3f}) overlaps an obstacle (clearance {clearance:.3f} m "
                             f"< radius {self.agent_cfg.radius_m} m)")
        self._xy = np.array([x_m, y_m], dtype=np.float64)
        self._yaw = wrap_angle(yaw_rad)
        self._cam_yaw = wrap_angle(yaw_rad if camera_yaw_rad is None else camera_yaw_rad)

    @property
    def pose(self) -> AgentPose:
        if self._xy is None:
            raise RuntimeError("call reset_agent before using the agent")
        return AgentPose(float(self._xy[0]), float(self._xy[1]), self._yaw, self._cam_yaw)

    def step(self, nav: NavAction, cam: CameraAction) -> StepResult:
        """Execute one navigation action and one camera action together."""
        start = self.pose
        nav, cam = NavAction(nav), CameraAction(cam)
        collided = False
        turn = math.radians(self.agent_cfg.turn_deg)
        if nav == NavAction.FORWARD:
            delta = self.agent_cfg.step_m * np.array([math.cos(self._yaw), math.sin(self._yaw)])
            self._xy, collided = move_disc(self.obstacles, self._xy, delta, self.agent_cfg.radius_m,
                                           self.collision_cfg)
        elif nav == NavAction.TURN_LEFT:
            self._yaw = wrap_angle(self._yaw + turn)
        elif nav == NavAction.TURN_RIGHT:
            self._yaw = wrap_angle(self._yaw - turn)
        pan = math.radians(self.camera_cfg.pan_deg)
        if cam == CameraAction.LEFT:
            self._cam_yaw = wrap_angle(self._cam_yaw + pan)
        elif cam == CameraAction.RIGHT:
            self._cam_yaw = wrap_angle(self._cam_yaw - pan)
        moved = math.hypot(self._xy[0] - start.x_m, self._xy[1] - start.y_m)
        return StepResult(collided=bool(collided), moved_m=moved)

    def render(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Raw pybullet buffers at the current camera pose: (rgba uint8 HxWx4, depth buffer HxW, seg int32 HxW)."""
        pose = self.pose
        cam = self.camera_cfg
        eye = [pose.x_m, pose.y_m, cam.height_m]
        target = [pose.x_m + math.cos(pose.camera_yaw_rad), pose.y_m + math.sin(pose.camera_yaw_rad), cam.height_m]
        view = p.computeViewMatrix(eye, target, [0.0, 0.0, 1.0], physicsClientId=self.client_id)
        light = self.light_cfg
        _, _, rgba, depth, seg = p.getCameraImage(
            cam.width_px, cam.height_px, view, self._projection, renderer=p.ER_TINY_RENDERER, shadow=0,
            lightDirection=list(light.direction), lightAmbientCoeff=light.ambient,
            lightDiffuseCoeff=light.diffuse, lightSpecularCoeff=light.specular, physicsClientId=self.client_id)
        shape = (cam.height_px, cam.width_px)
        return (np.asarray(rgba, dtype=np.uint8).reshape(*shape, 4), np.asarray(depth, dtype=np.float32).reshape(shape),
                np.asarray(seg, dtype=np.int32).reshape(shape))

    def observe(self, rgb: bool | None = None) -> Observation:
        """Clipped planar depth in metres, the goal mask and (if `rgb`, default `self.render_rgb`)
        the RGB image at the current pose; rgb is None when not rendered."""
        rgb = self.render_rgb if rgb is None else rgb
        pose = self.pose
        if self._raycaster is not None:
            raw, semantic = self._raycaster.render(pose.x_m, pose.y_m, pose.camera_yaw_rad)
            depth = clip_depth(raw, self.camera_cfg, self.clip.far_m)
            image = np.ascontiguousarray(self.render()[0][..., :3]) if rgb else None
            return Observation(rgb=image, depth=depth, semantic=semantic, pose=pose)
        rgba, buffer, seg = self.render()
        depth = clip_depth(linearise_depth(buffer.astype(np.float64), self.clip), self.camera_cfg, self.clip.far_m)
        lut = self._semantic_lut
        idx = seg + 1
        semantic = np.where((idx >= 0) & (idx < len(lut)), lut[np.clip(idx, 0, len(lut) - 1)], 0).astype(np.uint8)
        image = np.ascontiguousarray(rgba[..., :3]) if rgb else None
        return Observation(rgb=image, depth=depth, semantic=semantic, pose=pose)

    def observe_view(self, camera_yaw_rad: float, rgb: bool | None = None) -> Observation:
        """What a camera at the body's position looking along `camera_yaw_rad` would see (the agent's
        own camera does not move): the extra fixed views of the multi-fixed reference."""
        saved = self._cam_yaw
        self._cam_yaw = wrap_angle(camera_yaw_rad)
        try:
            return self.observe(rgb)
        finally:
            self._cam_yaw = saved

    def close(self) -> None:
        if self._client is not None:
            p.disconnect(physicsClientId=self._client)
            self._client = None

    def __enter__(self) -> "World":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
