"""Running whole episodes: the world of a scene, the task, the agent loop, the per-step record.

One `WorldCache` per process keeps the pybullet world of the last scene, so consecutive episodes in
the same scene do not rebuild it. `run_episode` is the one loop used by `run` and `eval`; a
`StepHook` (e.g. the rerun logger) sees every step.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from activenav.agent import Agent, EpisodeContext, EpisodeTruth, Observation, View
from activenav.robot import RobotConfig
from activenav.sim.config import GOAL_COLOURS, CameraConfig
from activenav.sim.world import World
from activenav.suite import EpisodeSuite
from activenav.task.episodes import Episode
from activenav.task.metrics import EpisodeMetrics
from activenav.task.multion import MultiONTask, TaskConfig, TaskStep

RENDERER = "raycast"
"""Depth + semantic renderer of the worlds used for episodes (exact and ~7x faster than pybullet's
TinyRenderer, see benchmarks/bench_sim.py); RGB still comes from pybullet when asked for."""


def episode_context(task: MultiONTask, robot: RobotConfig) -> EpisodeContext:
    """The context the agent of `robot` is given for the episode `task` was just reset to: the robot
    and the ground truth (for the oracle and OccAnt-GT). ValueError when
    the world simulates another body or camera than `robot`'s."""
    episode, world = task.episode, task.world
    if (world.agent_cfg, world.camera_cfg) != (robot.body, robot.camera):
        raise ValueError(f"the world simulates {world.agent_cfg} with {world.camera_cfg}, the agent is "
                         f"{robot.body} with {robot.camera}")
    goals = tuple((GOAL_COLOURS.index(c), x, y) for c, x, y in episode.goals)
    truth = EpisodeTruth(task.navgrid, goals)
    return EpisodeContext(robot, truth)


def agent_observation(task: MultiONTask, agent: Agent, frame, step: TaskStep | None = None) -> Observation:
    """The agent's `Observation` of the world's `frame` (sim.world.Observation) in `task`
    (`task_observation` with the extra views the agent asks for)."""
    return task_observation(task, frame, agent.extra_views_rad, step)


def task_observation(task: MultiONTask, frame, extra_views_rad, step: TaskStep | None = None) -> Observation:
    """The `Observation` of the world's `frame` in `task`: the goal to find now, the extra views at
    body yaw + each of `extra_views_rad` (depth and semantic only) and, after a `step`, whether it
    collided and how far it moved."""
    pose = frame.pose
    views = tuple(View(v.depth, v.semantic, v.pose.camera_yaw_rad)
                  for v in (task.world.observe_view(pose.yaw_rad + offset, rgb=False) for offset in extra_views_rad))
    goals = task.episode.goals
    goal = GOAL_COLOURS.index(goals[min(task.goals_found, len(goals) - 1)][0])
    return Observation(frame.depth, frame.semantic, pose, goal, views,
                       collided=bool(step.collided) if step is not None else False,
                       moved_m=float(step.moved_m) if step is not None else 0.0)


class StepHook(Protocol):
    def __call__(self, step_index: int, task: MultiONTask, agent: Agent, step: TaskStep | None) -> None: ...


@dataclass
class EpisodeResult:
    episode_id: str
    scene_id: str
    metrics: EpisodeMetrics
    steps: int
    walked_m: float
    explored_m2: float
    explored_curve_m2: list[float] = field(default_factory=list)
    """Explored area after each step (index 0 = after the first frame)."""
    found_steps: list[int] = field(default_factory=list)
    """Step at which each found goal was found."""
    collisions: int = 0


class WorldCache:
    """The world of the most recent scene (building a world for a large map takes a while)."""

    def __init__(self, renderer: str = RENDERER, camera: CameraConfig = CameraConfig()):
        self.renderer = renderer
        self.camera = camera
        self._scene_id: str | None = None
        self._world: World | None = None

    def get(self, suite: EpisodeSuite, scene_id: str) -> World:
        if scene_id != self._scene_id:
            self.close()
            self._world = World(suite.scene(scene_id), agent=suite.agent, camera=self.camera, renderer=self.renderer)
            self._scene_id = scene_id
        return self._world

    def close(self) -> None:
        if self._world is not None:
            self._world.close()
        self._world, self._scene_id = None, None


_CACHES: dict[CameraConfig, WorldCache] = {}
"""This process's world cache of each camera the agents of its episodes have (the modular stack's
128 px camera, the end-to-end agents' 64 px one)."""


def run_episode(suite: EpisodeSuite, episode: Episode, agent: Agent, rng: np.random.Generator,
                max_steps: int = 500, on_goal: Callable[[int, int, float], None] | None = None,
                hook: StepHook | None = None, worlds: WorldCache | None = None,
                want_rgb: bool = False) -> EpisodeResult:
    """Run `episode` to the end (success or `max_steps`) and return its record. `agent`: an
    `activenav.agent.Agent`, or anything with its reset / observe / act, `robot`, `mapper` and
    `extra_views_rad` (`activenav.endtoend.agent.EndToEndAgent`); `worlds` defaults to this
    process's cache for the agent's camera."""
    if worlds is None:
        worlds = _CACHES.setdefault(agent.robot.camera, WorldCache(camera=agent.robot.camera))
    world = worlds.get(suite, episode.scene_id)
    world.render_rgb = want_rgb
    task = MultiONTask(world, suite.navgrid(episode.scene_id), TaskConfig(max_steps=max_steps))
    frame = task.reset(episode)
    agent.reset(rng, episode_context(task, agent.robot))
    obs = agent_observation(task, agent, frame)
    agent.observe(obs)
    curve = [agent.mapper.explored_area_m2]
    found_steps: list[int] = []
    collisions = 0
    if hook is not None:
        hook(0, task, agent, None)
    while not task.done:
        nav, cam, _ = agent.act(obs)
        step = task.step(nav, cam)
        obs = agent_observation(task, agent, step.observation, step)
        agent.observe(obs)
        collisions += int(step.collided)
        curve.append(agent.mapper.explored_area_m2)
        if step.found_goal:
            found_steps.append(task.steps)
            if on_goal is not None:
                on_goal(task.goals_found - 1, task.steps, task.walked_m)
        if hook is not None:
            hook(task.steps, task, agent, step)
    return EpisodeResult(episode_id=episode.episode_id, scene_id=episode.scene_id, metrics=task.metrics(),
                         steps=task.steps, walked_m=task.walked_m, explored_m2=agent.mapper.explored_area_m2,
                         explored_curve_m2=curve, found_steps=found_steps, collisions=collisions)
