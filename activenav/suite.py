"""Where episodes come from: a dataset file, or generated on the fly from a scene source.

An `EpisodeSuite` is an indexable, deterministic list of episodes plus a cache of the scenes and
ground-truth grids they need. Sources:
- a dataset (.json.gz, MultiON schema): its episodes, in file order;
- generated (default): episode N lies in scene N mod S of the scene list (S scenes) and is drawn by
  an rng seeded with (seed, N), so episode N never depends on which other episodes were asked for.
  The scene list is the embedded procedural houses ("procedural:<seed*100003 + N>", one house per
  episode) unless `--scenes PATH` names LIFULL plans or ROS maps (optionally one LIFULL split), or
  `--scenes house:<split>` the multi-room houses of that split (one house per episode: episode N
  lies in the split's N-th house).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path

import numpy as np

from activenav.errors import EpisodeFormatError, InputError
from activenav.sim.config import AgentConfig
from activenav.sim.navgrid import NavGrid, build_navgrid
from activenav.sim.scene import Scene
from activenav.sim.scenes import HouseSceneIds, lifull_split, load_scene, scene_ids_from_path
from activenav.task.dataset import load_dataset
from activenav.task.episodes import Episode, generate_episodes

log = logging.getLogger(__name__)

SPLITS = ("train", "val", "test")
PROCEDURAL_HOUSES = 1_000_000
"""Number of distinct procedural houses the default source cycles through."""


@dataclass(frozen=True)
class SuiteSpec:
    """What the CLI asks for (see activenav.app.cli)."""

    scenes: Path | None = None
    """LIFULL plan file/folder, ROS map yaml/folder, or house:<split>; None = embedded procedural houses."""
    dataset: Path | None = None
    """Episode dataset file; overrides generation when given."""
    num_goals: int = 3
    """m of m-ON for generated episodes."""
    seed: int = 0
    """Seed of episode generation."""
    split: str | None = None
    """Keep only LIFULL plans of this split (train/val/test); None keeps all. With house:<split>
    it must name the same split."""


class EpisodeSuite:
    """Deterministic episode list with cached scenes and NavGrids."""

    def __init__(self, spec: SuiteSpec, agent: AgentConfig = AgentConfig(), size: int | None = None):
        self.spec = spec
        self.agent = agent
        self._episodes: list[Episode] | None = None
        self._scene_ids: Sequence[str] | None = None
        if spec.dataset is not None:
            self._episodes = load_dataset(spec.dataset)
        elif spec.scenes is not None:
            ids = scene_ids_from_path(spec.scenes)
            if isinstance(ids, HouseSceneIds):
                if spec.split not in (None, ids.split):
                    raise InputError("--split", f"{spec.split} contradicts --scenes {spec.scenes}")
            elif spec.split is not None:
                ids = [i for i in ids if not i.startswith("lifull:") or lifull_split(_stem(i)) == spec.split]
            if not ids:
                raise InputError(spec.scenes, f"no scenes found{' in split ' + spec.split if spec.split else ''}")
            self._scene_ids = ids
        self._size = size
        self._episode_cache: dict[int, Episode] = {}

    def __len__(self) -> int:
        if self._episodes is not None:
            return len(self._episodes)
        return self._size if self._size is not None else PROCEDURAL_HOUSES

    def scene_id_for(self, index: int) -> str:
        if self._episodes is not None:
            return self._episodes[index].scene_id
        if self._scene_ids is None:
            return f"procedural:{(self.spec.seed * 100003 + index) % PROCEDURAL_HOUSES}"
        return self._scene_ids[index % len(self._scene_ids)]

    def episode(self, index: int) -> Episode:
        """Episode `index`; InputError when out of range or when its scene cannot host it."""
        if not 0 <= index < len(self):
            raise InputError("--episode", f"{index} is out of range: this source has {len(self)} episodes (0..{len(self) - 1})")
        if self._episodes is not None:
            if index not in self._episode_cache:
                episode = self._episodes[index]
                check_dataset_scene_id(episode, self.spec.dataset)
                self.scene(episode.scene_id)  # fail early and clearly when the scene is not there
                self._episode_cache[index] = checked_episode(episode, self.navgrid(episode.scene_id), self.spec.dataset)
            return self._episode_cache[index]
        if index not in self._episode_cache:
            scene_id = self.scene_id_for(index)
            rng = np.random.default_rng([self.spec.seed, index])
            (episode,) = generate_episodes(scene_id, self.navgrid(scene_id), 1, self.spec.num_goals, rng,
                                           first_episode_index=index)
            self._episode_cache[index] = episode
        return self._episode_cache[index]

    def scene(self, scene_id: str) -> Scene:
        return _load_scene_cached(scene_id)

    def navgrid(self, scene_id: str) -> NavGrid:
        return _navgrid_cached(scene_id, self.agent.radius_m)


GEODESIC_TOLERANCE_FRACTION = 0.1
"""Stored leg lengths that differ from the NavGrid's by more than this fraction are replaced (with
a warning): SPL's d must be the shortest path of the scene the agent walks in."""


def check_dataset_scene_id(episode: Episode, source) -> None:
    """A dataset is untrusted input: its scene ids name the project's own scenes (procedural,
    house), a LIFULL plan by stem (looked up in the LIFULL folder) or a ROS map by a relative path
    without '..' (under the current folder or the shared folder), never an arbitrary file."""
    scheme, _, rest = episode.scene_id.partition(":")
    name = f"episode {episode.episode_id}: scene id {episode.scene_id!r}"
    if scheme == "lifull" and ("/" in rest or "\\" in rest or rest.endswith(".txt")):
        raise EpisodeFormatError(source, f"{name}: a LIFULL plan is named by its stem (lifull:<stem>), not a path")
    if scheme == "rosmap":
        path = Path(rest)
        if path.is_absolute() or ".." in path.parts:
            raise EpisodeFormatError(source, f"{name}: a ROS map is named by a relative path without '..'")


def checked_episode(episode: Episode, navgrid: NavGrid, source) -> Episode:
    """A dataset episode checked against its scene: the start on the navigable floor, every goal
    on it (within the NavGrid's snap radius) and reachable from the previous point; the leg
    lengths recomputed on the NavGrid. EpisodeFormatError naming the file and episode otherwise."""
    name = f"episode {episode.episode_id}"
    x, y = episode.start_xy_m
    if not navgrid.is_navigable(x, y):
        raise EpisodeFormatError(source, f"{name}: start ({x:.2f}, {y:.2f}) is not on the navigable floor of "
                                         f"{episode.scene_id}")
    points = [episode.start_xy_m] + [(gx, gy) for _, gx, gy in episode.goals]
    legs = []
    for k, (a, b) in enumerate(zip(points[:-1], points[1:]), start=1):
        if navgrid.snap_cell(*b) is None:
            raise EpisodeFormatError(source, f"{name}: goal {k} ({b[0]:.2f}, {b[1]:.2f}) is off the navigable floor "
                                             f"of {episode.scene_id}")
        leg = navgrid.geodesic_distance_m(a, b)
        if not np.isfinite(leg):
            raise EpisodeFormatError(source, f"{name}: goal {k} cannot be reached from the "
                                             f"{'start' if k == 1 else f'goal {k - 1}'}")
        legs.append(leg)
    stored = np.asarray(episode.geodesic_distances_m, dtype=np.float64)
    if len(stored) != len(legs) or np.any(np.abs(stored - legs) > GEODESIC_TOLERANCE_FRACTION * np.maximum(legs, 1.0)):
        log.warning("%s, %s: stored leg lengths %s replaced by the scene's %s", source, name,
                    np.round(stored, 2).tolist(), np.round(legs, 2).tolist())
        return replace(episode, geodesic_distances_m=tuple(float(v) for v in legs))
    return episode


SCENE_CACHE = 2
"""Scenes (and their NavGrids, with their geodesic fields) kept per process. Episode N of a
generated source lies in scene N mod (scenes), so consecutive episodes change scene and only the
methods of one episode (`eval --compare` runs them back to back) share one: a larger cache only
holds memory."""


def _stem(scene_id: str) -> str:
    return Path(scene_id.split(":", 1)[1]).stem


@lru_cache(maxsize=SCENE_CACHE)
def _load_scene_cached(scene_id: str) -> Scene:
    return load_scene(scene_id)


@lru_cache(maxsize=SCENE_CACHE)
def _navgrid_cached(scene_id: str, radius_m: float) -> NavGrid:
    return build_navgrid(_load_scene_cached(scene_id), agent_radius_m=radius_m)
