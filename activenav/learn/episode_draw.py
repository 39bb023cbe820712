"""Drawing training episodes: a scene from a list and an episode in it, on the world and task of
that scene (one world kept per env, as `episode_loop.WorldCache`). Shared by the camera-training
env and the end-to-end navigation env; deterministic given the rng."""

from __future__ import annotations

import logging
from collections.abc import Sequence

import numpy as np

from activenav.episode_loop import WorldCache
from activenav.sim.config import AgentConfig, CameraConfig
from activenav.suite import EpisodeSuite, SuiteSpec
from activenav.task.episodes import Episode, EpisodeConfig, EpisodeGenerationError, generate_episodes
from activenav.task.multion import MultiONTask, TaskConfig

log = logging.getLogger(__name__)

MAX_RESET_ATTEMPTS = 20
"""Scenes / episodes a reset draws at most before giving up (scenes that cannot host an episode,
episodes whose navigation fails before the first learner step)."""


class EpisodeDrawer:
    """`draw(rng)` picks a scene of `scene_ids` and an episode of `num_goals` goals in it and leaves
    `task` (a MultiONTask on that scene's world, rendered without RGB) ready to be reset to it."""

    def __init__(self, scene_ids: Sequence[str], num_goals: int, task: TaskConfig, episodes: EpisodeConfig,
                 body: AgentConfig, camera: CameraConfig):
        if not scene_ids:
            raise ValueError("a training env needs at least one scene id")
        self.scene_ids = tuple(scene_ids)
        self.num_goals, self.task_config, self.episode_config = num_goals, task, episodes
        self._suite = EpisodeSuite(SuiteSpec(), agent=body)
        self._worlds = WorldCache(camera=camera)
        self.task: MultiONTask | None = None
        self._task_scene: str | None = None

    def draw(self, rng: np.random.Generator) -> Episode:
        """A scene drawn from `rng` and an episode in it; scenes that cannot host one (a few LIFULL
        plans cannot host 3-ON) are skipped by drawing again from the same rng."""
        for _ in range(MAX_RESET_ATTEMPTS):
            scene_id = self.scene_ids[int(rng.integers(len(self.scene_ids)))]
            navgrid = self._suite.navgrid(scene_id)
            try:
                episode = generate_episodes(scene_id, navgrid, 1, self.num_goals, rng, self.episode_config)[0]
            except EpisodeGenerationError as err:
                log.warning("skipping scene: %s", err)
                continue
            world = self._worlds.get(self._suite, scene_id)
            world.render_rgb = False
            if self._task_scene != scene_id or self.task is None or self.task.world is not world:
                self.task = MultiONTask(world, navgrid, self.task_config)
                self._task_scene = scene_id
            return episode
        raise RuntimeError(f"no episode could be generated in {MAX_RESET_ATTEMPTS} scenes drawn")

    def close(self) -> None:
        self._worlds.close()
        self.task = None
        self._task_scene = None
