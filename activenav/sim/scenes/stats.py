"""Statistics of scene sources, for docs/scenes.md: size, rooms, doors, furniture, episode lengths.

Per scene (`scene_row`): navigable area (m^2, ground-truth NavGrid at 0.05 m, body radius 0.1 m),
the source's own counts where it has them (footprint area, rooms, doors, furniture pieces), and
the geodesic legs of one seeded 3-ON episode drawn as `activenav eval` draws episode N
(rng seeded with (0, N), activenav.task.episodes defaults). A scene that cannot host a 3-ON
episode (small LIFULL plans) gets no legs. `summarise` gives percentiles per field;
`markdown_table` puts sources side by side.

Rooms: houses count their rooms (corridors not counted); LIFULL plans count their room labels
other than LIFULL_NOT_ROOMS (a label is a small box inside a room, one per room in this data set);
procedural houses count their binary-space-partition leaves, corridor strips included.
Doors: openings the body can walk through (LIFULL: doors cut out of walls; procedural: one per
split wall; houses: doors plus wide living-area openings).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from activenav.sim.navgrid import build_navgrid
from activenav.sim.scene import Scene
from activenav.task.episodes import EpisodeGenerationError, generate_episodes

FIELDS = ("navigable_m2", "footprint_m2", "rooms", "doors", "furniture", "leg_m", "episode_m")
"""Summary fields, in table order (leg_m: every leg of every episode; episode_m: leg sums)."""

TITLES = {
    "navigable_m2": "navigable area (m²)", "footprint_m2": "footprint (m²)", "rooms": "rooms",
    "doors": "doors and openings", "furniture": "furniture / fixtures", "leg_m": "3-ON leg, geodesic (m)",
    "episode_m": "3-ON episode, geodesic (m)",
}
PERCENTILES = (5, 50, 95)
LIFULL_NOT_ROOMS = ("corridor", "entrance", "balcony")
"""LIFULL room labels not counted as rooms (a balcony is outside; the entrance is a hall)."""


def _counts(scene: Scene) -> dict:
    m = scene.meta
    source = m.get("source")
    if source == "house":
        return {"footprint_m2": m["area_m2"], "rooms": m["rooms"], "doors": m["doors"] + m["openings"],
                "furniture": len(m["furniture"])}
    if source == "lifull":
        return {"rooms": sum(label not in LIFULL_NOT_ROOMS for label, _, _ in m["rooms"]), "doors": m["doors_cut"],
                "furniture": len(scene.fixtures)}
    if source == "procedural":
        width, depth = m["footprint_m"]
        return {"footprint_m2": width * depth, "rooms": m["rooms"], "doors": m["rooms"] - 1,
                "furniture": len(scene.fixtures)}
    return {}


def scene_row(scene: Scene, episode_index: int, num_goals: int = 3) -> dict:
    """The statistics of one scene (module docstring)."""
    grid = build_navgrid(scene)
    row = {"scene_id": scene.scene_id, "navigable_m2": float(grid.navigable.sum() * grid.resolution_m**2),
           **_counts(scene)}
    try:
        (episode,) = generate_episodes(scene.scene_id, grid, 1, num_goals, np.random.default_rng([0, episode_index]),
                                       first_episode_index=episode_index)
        row["legs_m"] = list(episode.geodesic_distances_m)
    except EpisodeGenerationError:
        row["legs_m"] = None
    return row


def summarise(rows: Iterable[dict]) -> dict:
    """{field: {"n": count, "mean": .., "p5": .., "p50": .., "p95": ..}} over the rows that have it,
    plus "scenes" and "no_episode" (scenes without a 3-ON episode)."""
    rows = list(rows)
    values: dict[str, list[float]] = {f: [] for f in FIELDS}
    for r in rows:
        for f in FIELDS[:-2]:
            if f in r:
                values[f].append(float(r[f]))
        if r["legs_m"] is not None:
            values["leg_m"] += r["legs_m"]
            values["episode_m"].append(float(sum(r["legs_m"])))
    out: dict = {"scenes": len(rows), "no_episode": sum(r["legs_m"] is None for r in rows)}
    for f, v in values.items():
        if v:
            q = np.percentile(v, PERCENTILES)
            out[f] = {"n": len(v), "mean": float(np.mean(v)), **{f"p{p}": float(x) for p, x in zip(PERCENTILES, q)}}
    return out


def markdown_table(summaries: dict[str, dict]) -> str:
    """Sources side by side: one row per field, cells 'median [p5, p95]' (mean)."""
    names = list(summaries)
    lines = ["| | " + " | ".join(names) + " |", "|---|" + "---:|" * len(names),
             "| scenes (without a 3-ON episode) | " + " | ".join(
                 f"{s['scenes']} ({s['no_episode']})" for s in summaries.values()) + " |"]
    for f in FIELDS:
        cells = []
        for s in summaries.values():
            e = s.get(f)
            cells.append("—" if e is None else f"{e['p50']:.1f} [{e['p5']:.1f}, {e['p95']:.1f}] ({e['mean']:.1f})")
        lines.append(f"| {TITLES[f]} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def compare_sources(count: int = 200, lifull_root=None) -> dict[str, dict]:
    """Summaries of the first `count` houses of each split, of every LIFULL plan (when the shared
    folder is there) and of procedural:0..count-1 (the default `activenav eval` houses)."""
    from pathlib import Path

    from activenav.sim.scenes import HouseSceneIds, default_lifull_root, generate_house, load_lifull, load_scene

    out = {}
    for split in ("train", "val", "test"):
        ids = HouseSceneIds(split)[:count]
        out[f"house:{split}"] = summarise(scene_row(load_scene(sid), n) for n, sid in enumerate(ids))
    root = Path(lifull_root) if lifull_root is not None else default_lifull_root()
    if root is not None and root.is_dir():
        plans = sorted(root.glob("*.txt"))
        out["LIFULL"] = summarise(scene_row(load_lifull(p), n) for n, p in enumerate(plans))
    out["procedural"] = summarise(scene_row(generate_house(n), n) for n in range(count))
    return out
