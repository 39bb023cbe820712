"""Map layers kept up to date from the cells that changed, for an explorer that acts every step.

Rebuilding the costmap and the frontier map from the whole known region costs what the explored
area costs (~6 ms and ~2.5 ms at 40 m explored). Between two steps the maps change only inside
the window the last registration touched, and inside it only a few hundred cells change (a
quarter of the registrations change no obstacle at all). `MapLayers` keeps its own copy of the
obstacle, explored and collision bits, finds the cells of that window that differ from it, and
recomputes only what those cells can influence:

- the obstacle costs (`obstacle_costs`: nav2's costs of the obstacles alone) on the box of the
  cells whose occupancy (obstacle or collision) changed, grown by `inflation_pad_cells`, from
  distances computed on that box grown by the pad again;
- `cost` and `weights` (`mark_unknown`: the obstacle costs with the unexplored cells marked, an
  elementwise step) on that box and on the box of the cells whose unexplored state changed;
- the frontier mask on the box of the cells whose explored or obstacle bit changed, grown by
  one cell (a cell's frontier state depends on its 4-neighbours only);
- the known bounding box (explored, obstacle or collision cells) and, per goal category, the
  bounding box of the cells where the goal bitmask has that category's bit.

The layers equal `build_costmap` and `detect_frontiers` on the same maps cell for cell
(tests/planners/test_fbe.py on an explored world, tests/planners/test_layers.py on random edits
that add and remove cells).

Memory: the layers are stored only over a window (`planners.window.GrowingWindow`) that covers
the known box grown by the costmap margin (and by twice the pad), every box given to `update`
and every crop asked for; it grows by WINDOW_SLACK_CELLS beyond that on each side it has to move.
A cell outside it reads as unexplored and far from any obstacle, which is what it is. A house of
20 m needs ~2 MB instead of the ~63 MB of layers the size of the 3000x3000 global map.

`costmap(include)` is a view of the known box plus the margin: no copy, no computation.
"""

import numpy as np

from mapping.cells import NUM_GOAL_CATEGORIES
from mapping.geometry import cells_of
from planners.costmap import (FREE_SPACE, NO_INFORMATION, Costmap, CostmapConfig, inflation_pad_cells, known_bbox,
                              mark_unknown, obstacle_costs)
from planners.frontiers import Frontier, frontier_components, frontier_mask
from planners.window import Box, GrowingWindow, grow, inside, union

WINDOW_SLACK_CELLS = 64
"""Cells added on each side when the stored window grows (5 m: a few growths per episode)."""


def _slices(box: Box) -> tuple[slice, slice]:
    return slice(box[0], box[2]), slice(box[1], box[3])


def _crop(array: np.ndarray, inner: Box, outer: Box) -> np.ndarray:
    """The part over full-map box `inner` of an array covering full-map box `outer`."""
    return array[inner[0] - outer[0] : inner[2] - outer[0], inner[1] - outer[1] : inner[3] - outer[1]]


def _bbox(mask: np.ndarray, origin: tuple[int, int]) -> Box | None:
    """Box (exclusive ends, full-map cells) of the True cells of a window whose cell (0, 0) is `origin`."""
    b = known_bbox(mask)
    if b is None:
        return None
    return b[0] + origin[0], b[1] + origin[1], b[2] + origin[0] + 1, b[3] + origin[1] + 1


class MapLayers:
    """Costmap, frontier mask, known box and goal boxes of one episode's global maps.

    Call `update(obstacle, explored, goal, box)` after the maps changed inside `box` (nonzero
    cells of the uint8 maps are set, as `mapping.cells` says), `update_collision(collision)`
    after a collision map changed. Costmaps returned are views, valid until the next call to
    any method (the stored window may move).
    """

    def __init__(self, shape: tuple[int, int], resolution_m: float, config: CostmapConfig = CostmapConfig()):
        self.shape = tuple(shape)
        self.resolution_m = resolution_m
        self.config = config
        self.pad = inflation_pad_cells(resolution_m, config)
        self.margin_cells = cells_of(config.margin_m, resolution_m)
        self._reach = max(self.margin_cells, 2 * self.pad)
        """The window holds the known box grown by this: every crop's margin, every distance source."""
        self._store = GrowingWindow(self.shape, {
            "obstacle": (bool, False), "explored": (bool, False), "collision": (bool, False),
            "graded": (np.uint8, FREE_SPACE), "cost": (np.uint8, NO_INFORMATION),
            "weights": (np.float32, config.unknown_weight if config.unknown_is_free else np.inf), "frontier": (bool, False)},
            WINDOW_SLACK_CELLS)
        """The merged obstacle, explored and collision bits, the obstacle costs, the costmap (cost,
        weights) and the frontier mask."""
        self.reset()

    def reset(self) -> None:
        self._store.clear()
        self.known: Box | None = None
        """Box of the explored, obstacle and collision cells (it only grows: cleared collision
        cells keep their place in it, a few cells more crop than build_costmap would take)."""
        self.goal_boxes: list[Box | None] = [None] * NUM_GOAL_CATEGORIES
        """Per goal category, the box of the cells with its bit set."""
        self._goal = None

    @property
    def nbytes(self) -> int:
        """Bytes of the stored layers."""
        return self._store.nbytes

    def update(self, obstacle: np.ndarray, explored: np.ndarray, goal: np.ndarray | None, box: Box) -> None:
        """The maps (uint8 (rows, cols) each, goal a bitmask or None) changed only inside `box`."""
        box = grow(box, 0, self.shape)
        if box[2] <= box[0] or box[3] <= box[1]:
            return
        self._goal = goal
        rows, cols = _slices(box)
        if goal is not None:
            self._update_goals(goal[rows, cols], box[:2])
        self._store.ensure(box)
        obs, exp = obstacle[rows, cols] != 0, explored[rows, cols] != 0
        changed = _bbox((obs != self._view("obstacle", box)) | (exp != self._view("explored", box)), box[:2])
        if changed is None:
            return
        # A changed cell is set now or was set before (then it is in the known box already).
        self.known = union(self.known, changed)
        self._store.ensure(grow(self.known, self._reach, self.shape))
        obs, exp = _crop(obs, changed, box), _crop(exp, changed, box)
        old_obs, old_exp, col = self._view("obstacle", changed), self._view("explored", changed), self._view("collision", changed)
        occ_changed = (obs != old_obs) & ~col
        unknown_changed = (obs | exp | col) != (old_obs | old_exp | col)
        old_obs[...], old_exp[...] = obs, exp
        self._refresh(changed[:2], occ_changed, unknown_changed)
        self._recompute_frontier(changed)

    def update_collision(self, collision) -> None:
        """Merge a collision map (bool, full shape, or anything sliced like one, as
        `follower.CollisionMarks`; True = found blocked) as obstacles. Only the cells that differ
        from the last one merged are recomputed; changes are looked for in the known box plus
        the margin (collisions happen where the agent is)."""
        if self.known is None:
            return
        region = grow(self.known, self.margin_cells, self.shape)
        rows, cols = _slices(region)
        changed = _bbox(collision[rows, cols] != self._view("collision", region), region[:2])
        if changed is None:
            return
        rows, cols = _slices(changed)
        new = collision[rows, cols]
        self.known = union(self.known, _bbox(new, changed[:2]))
        self._store.ensure(grow(self.known, self._reach, self.shape))
        old, obs, exp = self._view("collision", changed), self._view("obstacle", changed), self._view("explored", changed)
        flipped = new != old
        old[...] = new
        self._refresh(changed[:2], flipped & ~obs, flipped & ~(obs | exp))

    def _update_goals(self, goal: np.ndarray, origin: tuple[int, int]) -> None:
        if not goal.any():
            return
        seen = _bbox(goal != 0, origin)
        bits = int(np.bitwise_or.reduce(goal, axis=None))
        for k in range(NUM_GOAL_CATEGORIES):
            box = self.goal_boxes[k]
            if bits & (1 << k) and not (box is not None and inside(seen, box)):
                self.goal_boxes[k] = union(box, _bbox((goal & (1 << k)) != 0, origin))

    def _view(self, name: str, box: Box) -> np.ndarray:
        """The stored layer `name` over a full-map box inside the window (a view)."""
        return self._store.layers[name][self._store.local(box)]

    def _refresh(self, origin: tuple[int, int], occ_changed: np.ndarray, unknown_changed: np.ndarray) -> None:
        """Recompute the costs after the occupancy (obstacle or collision) of the cells of
        `occ_changed` and the unexplored state of those of `unknown_changed` changed (bool windows
        at full-map cell `origin`)."""
        occ_box = _bbox(occ_changed, origin)
        mark = _bbox(unknown_changed, origin)
        if occ_box is not None:
            inner = grow(occ_box, self.pad, self.shape)
            source = grow(inner, self.pad, self.shape)
            occ = self._view("obstacle", source) | self._view("collision", source)
            self._view("graded", inner)[...] = _crop(obstacle_costs(occ, self.resolution_m, self.config), inner, source)
            mark = union(mark, inner)
        if mark is not None:
            self._mark(mark)

    def _mark(self, box: Box) -> None:
        """cost and weights of `box` from its obstacle costs and unexplored cells."""
        unknown = ~(self._view("explored", box) | self._view("obstacle", box) | self._view("collision", box))
        self._view("cost", box)[...], self._view("weights", box)[...] = mark_unknown(self._view("graded", box), unknown,
                                                                                    self.config)

    def _recompute_frontier(self, changed: Box) -> None:
        inner = grow(changed, 1, self.shape)
        source = grow(inner, 1, self.shape)
        mask = frontier_mask(self._view("explored", source), self._view("obstacle", source))
        self._view("frontier", inner)[...] = _crop(mask, inner, source)

    def crop_box(self, include=None) -> Box:
        """The costmap crop: the known box and the `include` cells, plus the margin (as build_costmap)."""
        box = self.known
        if include is not None:
            pts = np.asarray(include, dtype=np.int64).reshape(-1, 2)
            if len(pts):
                box = union(box, (int(pts[:, 0].min()), int(pts[:, 1].min()),
                                  int(pts[:, 0].max()) + 1, int(pts[:, 1].max()) + 1))
        if box is None:
            r, c = self.shape[0] // 2, self.shape[1] // 2
            box = (r, c, r + 1, c + 1)
        return grow(box, self.margin_cells, self.shape)

    def costmap(self, include=None) -> Costmap:
        """The costmap of the known region (views of the layers)."""
        box = self.crop_box(include)
        self._store.ensure(box)
        return Costmap(self._view("cost", box), self._view("weights", box), (box[0], box[1]), self.shape,
                       self.config.unknown_is_free, self.resolution_m)

    def is_frontier(self, cell) -> bool:
        """Whether full-map `cell` (row, col) is a frontier cell."""
        r, c = int(cell[0]), int(cell[1])
        return bool(self._store.read("frontier", (r, c, r + 1, c + 1))[0, 0])

    def frontiers(self, min_size: int = 1) -> list[Frontier]:
        """Frontier components of the known box (as `detect_frontiers` on the whole maps)."""
        if self.known is None:
            return []
        return frontier_components(self._view("frontier", self.known), self.known[:2], min_size)

    def goal_mask(self, category: int) -> tuple[np.ndarray, tuple[int, int]] | None:
        """(bool window, its full-map origin) of the cells where goal `category` was seen, None if nowhere."""
        box = self.goal_boxes[category]
        if box is None or self._goal is None:
            return None
        rows, cols = _slices(box)
        return (self._goal[rows, cols] & (1 << category)) != 0, box[:2]
