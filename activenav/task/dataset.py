"""Episode datasets as `.json.gz` files in the MultiON / habitat schema.

    {"episodes": [{"episode_id": "0", "scene_id": "procedural:7",
                   "start_position": [x, y, z], "start_rotation": [qx, qy, qz, qw],
                   "goals": [{"object_category": "red", "position": [x, y, z]}, ...],
                   "info": {"geodesic_distance": d_total_m,
                            "geodesic_distances": [d_leg1_m, d_leg2_m, ...]}}]}

Frames. Habitat is y-up; ours is z-up (x east, y north). A point (x, y) of ours on the floor is
habitat [x, 0.0, -y]: habitat +x = our +x, habitat +y = our +z (up), habitat +z = our -y.
`start_rotation` is the unit quaternion of a rotation by our yaw about habitat's +y axis:
[0, sin(yaw/2), 0, cos(yaw/2)]. A rotation by theta about habitat +y carries habitat +x to
(cos theta, 0, -sin theta), i.e. our (cos theta, sin theta): it is the same CCW turn as our yaw
about +z, so yaw = theta exactly. (It rotates our body frame, whose forward is +x; habitat's own
agent looks along its -z, so a habitat agent given this quaternion would face yaw + 90 degrees.)

`scene_id` uses our resolvable schemes ("procedural:<seed>", "lifull:<stem>", "rosmap:<path>",
see activenav.sim.scenes.load_scene); `info.geodesic_distances` (per leg) is our addition.
Loading validates every field and raises a one-line EpisodeFormatError naming the file and the
first problem; unknown extra keys (habitat writes many) are ignored.
"""

from __future__ import annotations

import gzip
import json
import math
import zlib
from pathlib import Path
from typing import Any

from activenav.errors import EpisodeFormatError
from activenav.io.atomic import replacing
from activenav.sim.config import GOAL_COLOURS
from activenav.task.episodes import Episode

SCENE_SCHEMES: tuple[str, ...] = ("procedural:", "lifull:", "rosmap:")
"""Prefixes of the scene ids load_scene resolves."""

_ROTATION_TOL = 1e-4
"""Tolerance on the quaternion's norm and on its x, z parts (a pure rotation about +y)."""
_FLOOR_TOL_M = 1e-6
"""Tolerance on the height coordinate (our floor is at 0)."""


def _to_habitat(x_m: float, y_m: float) -> list[float]:
    return [float(x_m), 0.0, float(-y_m)]


def _yaw_to_quaternion(yaw_rad: float) -> list[float]:
    return [0.0, math.sin(yaw_rad / 2.0), 0.0, math.cos(yaw_rad / 2.0)]


def episode_to_dict(episode: Episode) -> dict[str, Any]:
    """One episode as a habitat/MultiON episode record."""
    return {
        "episode_id": episode.episode_id,
        "scene_id": episode.scene_id,
        "start_position": _to_habitat(*episode.start_xy_m),
        "start_rotation": _yaw_to_quaternion(episode.start_yaw_rad),
        "goals": [
            {"object_category": category, "position": _to_habitat(x, y)}
            for category, x, y in episode.goals
        ],
        "info": {
            "geodesic_distance": episode.geodesic_distance_m,
            "geodesic_distances": list(episode.geodesic_distances_m),
        },
    }


def save_dataset(path: str | Path, episodes: list[Episode]) -> None:
    """Write `episodes` to `path` (.json.gz) atomically: a temp file beside it, then os.replace.

    The gzip header carries no timestamp or name, so equal episodes give byte-identical files.
    """
    path = Path(path)
    payload = json.dumps({"episodes": [episode_to_dict(e) for e in episodes]}, indent=1)
    with replacing(path) as tmp, open(tmp, "wb") as raw, gzip.GzipFile(filename="", mode="wb", fileobj=raw,
                                                                        mtime=0) as gz:
        gz.write(payload.encode("utf-8"))


class _Bad(Exception):
    """A schema violation, turned into EpisodeFormatError with the file name by load_dataset."""


def _number(value: Any, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise _Bad(f"{what} must be a finite number, got {value!r:.40}")
    return float(value)


def _vector(value: Any, length: int, what: str) -> list[float]:
    if (
        not isinstance(value, list)
        or len(value) != length
        or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value)
        or not all(math.isfinite(v) for v in value)
    ):
        raise _Bad(f"{what} must be {length} numbers")
    return [float(v) for v in value]


def _floor_xy(value: Any, what: str) -> tuple[float, float]:
    x, height, z = _vector(value, 3, what)
    if abs(height) > _FLOOR_TOL_M:
        raise _Bad(f"{what} height (habitat y) must be 0.0 (one floor at z = 0), got {height:g}")
    return x, -z


def _yaw(value: Any, what: str) -> float:
    qx, qy, qz, qw = _vector(value, 4, what)
    if abs(math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw) - 1.0) > _ROTATION_TOL:
        raise _Bad(f"{what} must be a unit quaternion [x, y, z, w]")
    if abs(qx) > _ROTATION_TOL or abs(qz) > _ROTATION_TOL:
        raise _Bad(f"{what} must be a rotation about the vertical (habitat +y) axis only")
    yaw = 2.0 * math.atan2(qy, qw)
    wrapped = math.remainder(yaw, 2.0 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped


def _field(record: dict, key: str, what: str) -> Any:
    if key not in record:
        raise _Bad(f"{what} is missing key {key!r}")
    return record[key]


def _string(value: Any, what: str) -> str:
    if not isinstance(value, str) or not value:
        raise _Bad(f"{what} must be a non-empty string")
    return value


def _parse_goal(record: Any, what: str) -> tuple[str, float, float]:
    if not isinstance(record, dict):
        raise _Bad(f"{what} must be an object")
    category = _field(record, "object_category", what)
    if category not in GOAL_COLOURS:
        raise _Bad(
            f"{what}.object_category {category!r:.40} is not one of {', '.join(GOAL_COLOURS)}"
        )
    x, y = _floor_xy(_field(record, "position", what), f"{what}.position")
    return category, x, y


def _parse_episode(record: Any) -> Episode:
    if not isinstance(record, dict):
        raise _Bad("must be an object")
    episode_id = _string(_field(record, "episode_id", "episode"), "episode_id")
    scene_id = _string(_field(record, "scene_id", "episode"), "scene_id")
    if not scene_id.startswith(SCENE_SCHEMES):
        raise _Bad(f"scene_id {scene_id!r:.60} must start with one of {', '.join(SCENE_SCHEMES)}")
    start_xy = _floor_xy(_field(record, "start_position", "episode"), "start_position")
    yaw = _yaw(_field(record, "start_rotation", "episode"), "start_rotation")
    goal_records = _field(record, "goals", "episode")
    if not isinstance(goal_records, list) or not 1 <= len(goal_records) <= len(GOAL_COLOURS):
        raise _Bad(f"goals must be a list of 1 to {len(GOAL_COLOURS)} goals")
    goals = tuple(_parse_goal(g, f"goals[{i}]") for i, g in enumerate(goal_records))
    if len({g[0] for g in goals}) != len(goals):
        raise _Bad("goals must have distinct object_category values")
    info = _field(record, "info", "episode")
    if not isinstance(info, dict):
        raise _Bad("info must be an object")
    total = _number(_field(info, "geodesic_distance", "info"), "info.geodesic_distance")
    legs = _vector(
        _field(info, "geodesic_distances", "info"), len(goals), "info.geodesic_distances"
    )
    if any(leg <= 0.0 for leg in legs):
        raise _Bad("info.geodesic_distances must all be > 0")
    if abs(sum(legs) - total) > 1e-6 * max(1.0, total):
        raise _Bad(
            f"info.geodesic_distance {total:g} is not the sum of info.geodesic_distances"
            f" ({sum(legs):g})"
        )
    return Episode(
        episode_id=episode_id,
        scene_id=scene_id,
        start_xy_m=start_xy,
        start_yaw_rad=yaw,
        goals=goals,
        geodesic_distances_m=tuple(legs),
    )


MAX_DATASET_BYTES = 256 * 2**20
"""Largest decompressed dataset read (MultiON's largest split is ~20 MiB of JSON)."""


def _read_json(path: Path) -> Any:
    try:
        with gzip.open(path, "rb") as gz:
            raw = gz.read(MAX_DATASET_BYTES + 1)  # bounded: a gzip bomb stops here
        if len(raw) > MAX_DATASET_BYTES:
            raise EpisodeFormatError(path, f"decompresses to more than {MAX_DATASET_BYTES // 2**20} MiB")
    except FileNotFoundError:
        raise EpisodeFormatError(path, "no such file") from None
    except IsADirectoryError:
        raise EpisodeFormatError(path, "is a directory, not a .json.gz file") from None
    except (gzip.BadGzipFile, EOFError, zlib.error) as err:
        raise EpisodeFormatError(path, f"not a valid gzip file ({err})") from None
    except OSError as err:
        raise EpisodeFormatError(path, f"cannot be read ({err.strerror or err})") from None
    try:
        return json.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise EpisodeFormatError(path, "content is not UTF-8 text") from None
    except json.JSONDecodeError as err:
        raise EpisodeFormatError(
            path, f"not valid JSON: {err.msg} (line {err.lineno} column {err.colno})"
        ) from None


def load_dataset(path: str | Path) -> list[Episode]:
    """Read and validate a dataset; raises EpisodeFormatError (one line) on any schema problem."""
    path = Path(path)
    document = _read_json(path)
    if not isinstance(document, dict) or "episodes" not in document:
        raise EpisodeFormatError(path, "top level must be an object with an 'episodes' list")
    records = document["episodes"]
    if not isinstance(records, list) or not records:
        raise EpisodeFormatError(path, "'episodes' must be a non-empty list")
    episodes: list[Episode] = []
    seen: set[str] = set()
    for index, record in enumerate(records):
        try:
            episode = _parse_episode(record)
            if episode.episode_id in seen:
                raise _Bad(f"episode_id {episode.episode_id!r:.40} is used twice")
        except _Bad as bad:
            raise EpisodeFormatError(path, f"episode {index}: {bad}") from None
        seen.add(episode.episode_id)
        episodes.append(episode)
    return episodes
