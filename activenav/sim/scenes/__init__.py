"""Scene sources and their identifiers.

Scene ids (load_scene):
- "procedural:<seed>" or "procedural:<seed>:<size_m>": generate_house(seed, size_m), embedded,
  needs no data.
- "house:<seed>", seed 0..999999: generate_multiroom_house(seed), the multi-room benchmark
  (activenav.sim.scenes.house), embedded. As a --scenes value, "house:train", "house:val" or
  "house:test" stands for every house of that split, in seed order (HouseSceneIds).
- "lifull:<stem>": <scenes_root>/<stem>.txt, scenes_root defaulting to <shared>/scenes/lifull;
  "lifull:<path/to/plan.txt>" names a plan file directly.
- "rosmap:<path/to/map.yaml>": a ROS map_server map; a relative path is tried from the current
  directory, then from the shared data folder (e.g. "rosmap:maps/willow/willow-full.yaml").

Shared data folder (shared_root): $ACTIVENAV_SHARED if set, else <repo root>/../shared if it exists.

Split of the LIFULL plans (lifull_split): by the first 8 hex digits of sha256(stem) mod 10:
0-7 train, 8 val, 9 test. Fixed forever, independent of which plans are present.
Split of the houses (house_split): by seed range, 0-799999 train, 800000-899999 val,
900000-999999 test.
"""

import hashlib
import os
from collections.abc import Sequence
from pathlib import Path

from activenav.errors import SceneFormatError
from activenav.sim.scene import Scene
from activenav.sim.scenes.house import HOUSE_SPLITS, HouseSceneIds, generate_multiroom_house, house_split
from activenav.sim.scenes.lifull import load_lifull
from activenav.sim.scenes.procedural import generate_house
from activenav.sim.scenes.rosmap import load_rosmap

__all__ = [
    "HouseSceneIds",
    "generate_house",
    "generate_multiroom_house",
    "house_split",
    "lifull_split",
    "load_lifull",
    "load_rosmap",
    "load_scene",
    "scene_ids_from_path",
    "shared_root",
]

_REPO_ROOT = Path(__file__).resolve().parents[3]
ROS_SUFFIXES = (".yaml", ".yml")


def shared_root() -> Path | None:
    """The shared data folder, or None when there is none."""
    env = os.environ.get("ACTIVENAV_SHARED")
    if env:
        return Path(env) if Path(env).is_dir() else None
    candidate = _REPO_ROOT.parent / "shared"
    return candidate if candidate.is_dir() else None


def default_lifull_root() -> Path | None:
    root = shared_root()
    return root / "scenes" / "lifull" if root is not None else None


def lifull_split(stem: str) -> str:
    """'train' (80 %), 'val' (10 %) or 'test' (10 %), fixed by a hash of the plan's file stem."""
    bucket = int(hashlib.sha256(stem.encode()).hexdigest()[:8], 16) % 10
    return "train" if bucket < 8 else ("val" if bucket == 8 else "test")


def procedural_scene(scene_id: str, rest: str, scenes_root: Path | None = None) -> Scene:
    """'procedural:<seed>[:<size_m>]' (module docstring)."""
    parts = rest.split(":")
    try:
        seed = int(parts[0])
        size = float(parts[1]) if len(parts) == 2 else None
    except ValueError:
        raise SceneFormatError(scene_id, "expected procedural:<seed>[:<size_m>] with an integer seed") from None
    if len(parts) > 2:
        raise SceneFormatError(scene_id, "expected procedural:<seed>[:<size_m>]")
    try:
        return generate_house(seed, size)
    except ValueError as err:
        raise SceneFormatError(scene_id, str(err)) from None


def house_scene(scene_id: str, rest: str, scenes_root: Path | None = None) -> Scene:
    """'house:<seed>' (module docstring)."""
    try:
        seed = int(rest)
        house_split(seed)
    except ValueError:
        raise SceneFormatError(scene_id, "expected house:<seed> with an integer seed in 0..999999") from None
    return generate_multiroom_house(seed)


def lifull_scene(scene_id: str, rest: str, scenes_root: Path | None = None) -> Scene:
    """'lifull:<stem>' in `scenes_root` (default: the shared LIFULL folder) or 'lifull:<path>'."""
    if "/" in rest or rest.endswith(".txt"):
        path = Path(rest)
    else:
        root = scenes_root if scenes_root is not None else default_lifull_root()
        if root is None:
            raise SceneFormatError(scene_id, "no LIFULL folder: pass scenes_root or set ACTIVENAV_SHARED")
        path = Path(root) / f"{rest}.txt"
    if not path.is_file():
        raise SceneFormatError(scene_id, f"plan file '{path}' not found")
    return load_lifull(path, scene_id=scene_id)


def rosmap_scene(scene_id: str, rest: str, scenes_root: Path | None = None) -> Scene:
    """'rosmap:<yaml>', relative paths also tried from the shared folder."""
    path = Path(rest)
    root = shared_root()
    if not path.is_file() and not path.is_absolute() and root is not None and (root / path).is_file():
        path = root / path
    if not path.is_file():
        raise SceneFormatError(scene_id, f"map yaml '{rest}' not found")
    return load_rosmap(path, scene_id=scene_id)


def load_scene(scene_id: str, scenes_root: Path | None = None) -> Scene:
    """Build the Scene a scene id names (schemes in the module docstring). scenes_root: the folder
    of LIFULL plans for 'lifull:<stem>' ids."""
    from activenav.registry import SCENE_SCHEMES

    scheme, sep, rest = scene_id.partition(":")
    if not sep or not rest:
        raise SceneFormatError(scene_id, f"scene id must be <scheme>:<...>, scheme one of {', '.join(SCENE_SCHEMES)}")
    if scheme not in SCENE_SCHEMES:
        raise SceneFormatError(scene_id, f"unknown scene scheme '{scheme}' ({', '.join(SCENE_SCHEMES)})")
    return SCENE_SCHEMES[scheme].load()(scene_id, rest, scenes_root)


def _lifull_id(path: Path) -> str:
    root = default_lifull_root()
    if root is not None and path.resolve().parent == root.resolve():
        return f"lifull:{path.stem}"
    return f"lifull:{path.resolve()}"


def scene_ids_from_path(path: Path) -> Sequence[str]:
    """Scene ids for a LIFULL .txt plan, a ROS map .yaml, a folder of either (sorted by name), or
    the houses of one split ("house:train", "house:val", "house:test", when no such file exists)."""
    path = Path(path)
    scheme, sep, split = str(path).partition(":")
    if scheme == "house" and sep and not path.exists():
        if split not in HOUSE_SPLITS:
            raise SceneFormatError(path, f"expected house:<split> with a split among {', '.join(HOUSE_SPLITS)}")
        return HouseSceneIds(split)
    if path.is_file():
        files = [path]
    elif path.is_dir():
        files = sorted(p for p in path.iterdir() if p.is_file() and p.suffix in (".txt", *ROS_SUFFIXES))
    elif path.exists():
        raise SceneFormatError(path, "not a regular file or folder (a FIFO, device or socket)")
    else:
        raise SceneFormatError(path, "no such file or folder")
    ids = []
    for f in files:
        if f.suffix == ".txt":
            ids.append(_lifull_id(f))
        elif f.suffix in ROS_SUFFIXES:
            ids.append(f"rosmap:{f.resolve()}")
        else:
            raise SceneFormatError(f, "expected a LIFULL .txt plan or a ROS map .yaml")
    if not ids:
        raise SceneFormatError(path, "no LIFULL .txt plans or ROS map .yaml files in this folder")
    return ids
