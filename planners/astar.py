"""A* on a costmap: 8-connected, straight step 1, diagonal step sqrt(2), each step multiplied by the
weight of the cell entered; a diagonal step may not cut the corner of an impassable cell.

Why this implementation (benchmarks/bench_planners.py, office-like maps, random start/goal pairs):
one search routine written here with `heapq`, compiled by numba when numba is installed, is
the only candidate that is both optimal (sqrt(2) diagonals) and under the 3 ms target at 40 m
explored. skimage.graph.MCP_Geometric (Dijkstra, no heuristic) and scipy.sparse.csgraph.dijkstra
(graph rebuilt per call) are exact but 10-100x slower; pyastar2d is fast but charges a diagonal
step like a straight one, so its paths are not shortest in metres. Without numba the same routine
runs interpreted (same results, slower). Measured on this 2-core CPU, 40 m explored office
(540x540 crop), median/p95 ms per call: numba A* 2.4/6.2, interpreted 31/808, MCP_Geometric
22/32, csgraph 93/156, pyastar2d 0.9/2.4 but paths up to 31% costlier (figures roughly double
under load; see benchmarks/results/planners.json).

The heuristic is the octile distance to the bounding box of the goal cells: admissible and
consistent (weights are >= 1), exact for a single goal, and 0 inside the box (Dijkstra) when the
goal set is spread out, so `plan_to_any` returns the cheapest path to the nearest goal cell.
"""

import heapq
import logging
from dataclasses import dataclass

import numpy as np

from mapping.geometry import cells_of
from planners.costmap import INSCRIBED, Costmap
from planners.errors import GoalOccupied, NoPathFound, StartOccupied

log = logging.getLogger(__name__)

SQRT2 = float(np.sqrt(2.0))
_DR = np.array([-1, 1, 0, 0, -1, -1, 1, 1], dtype=np.int64)
_DC = np.array([0, 0, -1, 1, -1, 1, -1, 1], dtype=np.int64)
_STEP = np.array([1.0, 1.0, 1.0, 1.0, SQRT2, SQRT2, SQRT2, SQRT2])


def _search(weights, goal_mask, start, box, dr, dc, step, max_cost):
    """Best-first search from flat index `start` over `weights` (2-D float32, inf impassable).

    Stops at the first goal cell popped (A*), or expands everything when `goal_mask` has no True
    cell (Dijkstra distance field) up to cost-to-come `max_cost` (cells costlier than that keep
    a tentative or inf g). box = (r0, c0, r1, c1) bounds the goals for the heuristic.
    Returns (goal flat index or -1, cost-to-come g (flat float64), parent (flat int64)).
    """
    rows, cols = weights.shape
    n = rows * cols
    g = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int64)
    closed = np.zeros(n, dtype=np.bool_)
    g[start] = 0.0
    heap = [(0.0, start)]
    while len(heap) > 0:
        f, idx = heapq.heappop(heap)
        if f > max_cost:
            break
        if closed[idx]:
            continue
        closed[idx] = True
        r = idx // cols
        c = idx - r * cols
        if goal_mask[r, c]:
            return idx, g, parent
        g_here = g[idx]
        for k in range(8):
            nr = r + dr[k]
            nc = c + dc[k]
            if nr < 0 or nr >= rows or nc < 0 or nc >= cols:
                continue
            w = weights[nr, nc]
            if not np.isfinite(w):
                continue
            if k >= 4 and not (np.isfinite(weights[nr, c]) and np.isfinite(weights[r, nc])):
                continue
            nidx = nr * cols + nc
            ng = g_here + step[k] * w
            if ng < g[nidx]:
                g[nidx] = ng
                parent[nidx] = idx
                hr = max(box[0] - nr, nr - box[2], 0)
                hc = max(box[1] - nc, nc - box[3], 0)
                h = max(hr, hc) + (SQRT2 - 1.0) * min(hr, hc)
                heapq.heappush(heap, (ng + h, nidx))
    return -1, g, parent


try:
    import numba

    _search_compiled = numba.njit(cache=True, nogil=True)(_search)
    HAVE_NUMBA = True
except ImportError:  # the interpreted routine gives the same paths, slower
    _search_compiled = _search
    HAVE_NUMBA = False


@dataclass(frozen=True)
class AStarConfig:
    escape_radius_m: float = 0.24
    """When the start lies in an INSCRIBED cell (body brushing a wall, a noisy map), INSCRIBED
    cells within this distance of it (in whole cells) become passable at `escape_weight`, so the
    agent can plan its way out; 0 raises StartOccupied instead. A LETHAL start always raises."""
    escape_weight: float = 10.0
    """Step weight of those escape cells (discourages lingering near the wall)."""


@dataclass
class DistanceField:
    """Cost-to-come from one start over a costmap crop (inf where unreachable)."""

    cost: np.ndarray
    offset: tuple[int, int]

    def at(self, cells) -> np.ndarray:
        """Path cost at full-map (row, col) cell(s); inf outside the crop or unreachable."""
        local = np.asarray(cells, dtype=np.int64) - np.asarray(self.offset, dtype=np.int64)
        rows, cols = self.cost.shape
        inside = (local[..., 0] >= 0) & (local[..., 0] < rows) & (local[..., 1] >= 0) & (local[..., 1] < cols)
        clipped = np.clip(local, 0, np.array([rows - 1, cols - 1]))
        return np.where(inside, self.cost[clipped[..., 0], clipped[..., 1]], np.inf)


def path_cost(path: np.ndarray, costmap: Costmap) -> float:
    """Sum over the steps of `path` (full-map cells) of step length x weight of the cell entered."""
    local = costmap.to_local(path)
    steps = np.linalg.norm(np.diff(local, axis=0), axis=1)
    return float(np.sum(steps * costmap.weights[local[1:, 0], local[1:, 1]]))


class AStarPlanner:
    """nav2-style global planner: `plan(start, goal, costmap) -> (N, 2) path of full-map cells`,
    start and goal included; raises StartOccupied, GoalOccupied or NoPathFound."""

    def __init__(self, config: AStarConfig = AStarConfig(), compiled: bool = True):
        self.config = config
        self._search = _search_compiled if compiled else _search

    def plan(self, start_cell, goal_cell, costmap: Costmap) -> np.ndarray:
        goal = np.asarray(goal_cell, dtype=np.int64).reshape(2)
        if not costmap.passable(goal):
            raise GoalOccupied(f"goal cell {tuple(goal)} is not passable (cost or outside the costmap)")
        local_goal = costmap.to_local(goal)
        mask = np.zeros(costmap.shape, dtype=np.bool_)
        mask[local_goal[0], local_goal[1]] = True
        return self._run(start_cell, mask, np.concatenate([local_goal, local_goal]), costmap)

    def plan_to_any(self, start_cell, goal_mask: np.ndarray, costmap: Costmap) -> np.ndarray:
        """Cheapest path to the nearest passable cell of `goal_mask` (bool, full-map shape)."""
        if goal_mask.shape != costmap.full_shape:
            raise ValueError(f"goal_mask shape {goal_mask.shape} != map shape {costmap.full_shape}")
        mask = costmap.crop(goal_mask) & np.isfinite(costmap.weights)
        if not mask.any():
            raise GoalOccupied("no goal cell is passable inside the costmap")
        goals = np.argwhere(mask)
        return self._run(start_cell, mask, np.concatenate([goals.min(axis=0), goals.max(axis=0)]), costmap)

    def plan_to_cells(self, start_cell, goal_cells, costmap: Costmap) -> np.ndarray:
        """As `plan_to_any` with the goal set given as (K, 2) full-map cells."""
        cells = np.asarray(goal_cells, dtype=np.int64).reshape(-1, 2)
        cells = cells[costmap.passable(cells)]
        if len(cells) == 0:
            raise GoalOccupied("no goal cell is passable inside the costmap")
        local = costmap.to_local(cells)
        mask = np.zeros(costmap.shape, dtype=np.bool_)
        mask[local[:, 0], local[:, 1]] = True
        return self._run(start_cell, mask, np.concatenate([local.min(axis=0), local.max(axis=0)]), costmap)

    def distance_field(self, start_cell, costmap: Costmap, max_cost: float = np.inf) -> DistanceField:
        """Path cost from `start_cell` to every cell of the costmap crop (Dijkstra); with a finite
        `max_cost`, only cells within that cost are exact, the others read inf (a search
        bounded to the neighbourhood costs what that neighbourhood costs)."""
        weights, start = self._start(start_cell, costmap)
        empty = np.zeros(costmap.shape, dtype=np.bool_)
        box = np.array([0, 0, costmap.shape[0] - 1, costmap.shape[1] - 1], dtype=np.int64)  # h = 0: Dijkstra
        _, g, _ = self._search(weights, empty, start, box, _DR, _DC, _STEP, float(max_cost))
        g = g.reshape(costmap.shape)
        if np.isfinite(max_cost):
            g[g > max_cost] = np.inf
        return DistanceField(g, costmap.offset)

    def path_cost(self, start_cell, goal_cell, costmap: Costmap, max_cost: float = np.inf) -> float:
        """Cost of the cheapest path from `start_cell` to `goal_cell` (full-map cells), inf when
        the goal is not passable or no path costs at most `max_cost`. A* bounded by `max_cost`
        expands only cells with g + h <= max_cost: for a nearby goal far fewer than the
        Dijkstra field of the same bound. Raises StartOccupied as `plan` does."""
        goal = np.asarray(goal_cell, dtype=np.int64).reshape(2)
        if not costmap.passable(goal):
            return np.inf
        weights, start = self._start(start_cell, costmap)
        local_goal = costmap.to_local(goal)
        mask = np.zeros(costmap.shape, dtype=np.bool_)
        mask[local_goal[0], local_goal[1]] = True
        box = np.array([*local_goal, *local_goal], dtype=np.int64)
        found, g, _ = self._search(weights, mask, start, box, _DR, _DC, _STEP, float(max_cost))
        return float(g[found]) if found >= 0 and g[found] <= max_cost else np.inf

    def _start(self, start_cell, costmap: Costmap) -> tuple[np.ndarray, int]:
        """Weights to search (escape cells opened if needed) and the flat local start index."""
        start = np.asarray(start_cell, dtype=np.int64).reshape(2)
        if not costmap.contains(start):
            raise StartOccupied(f"start cell {tuple(start)} is outside the costmap")
        r, c = costmap.to_local(start)
        weights = costmap.weights
        if not np.isfinite(weights[r, c]):
            rad = cells_of(self.config.escape_radius_m, costmap.resolution_m)
            if costmap.cost[r, c] != INSCRIBED or rad <= 0:
                raise StartOccupied(f"start cell {tuple(start)} is occupied (cost {costmap.cost[r, c]})")
            weights = weights.copy()
            r0, c0 = max(r - rad, 0), max(c - rad, 0)
            window = weights[r0 : r + rad + 1, c0 : c + rad + 1]
            escape = costmap.cost[r0 : r + rad + 1, c0 : c + rad + 1] == INSCRIBED
            window[escape] = self.config.escape_weight
            log.debug("start %s inscribed: %d escape cells opened", tuple(start), int(escape.sum()))
        return np.ascontiguousarray(weights, dtype=np.float32), int(r * costmap.shape[1] + c)

    def _run(self, start_cell, mask: np.ndarray, box: np.ndarray, costmap: Costmap) -> np.ndarray:
        """Path to the first cell of `mask` popped; box: (r0, c0, r1, c1) bounds of its cells (crop cells)."""
        weights, start = self._start(start_cell, costmap)
        found, _, parent = self._search(weights, mask, start, box.astype(np.int64), _DR, _DC, _STEP, np.inf)
        if found < 0:
            raise NoPathFound(f"no path from {tuple(np.asarray(start_cell))} to the goal ({int(mask.sum())} goal cells)")
        chain = [found]
        while chain[-1] != start:
            chain.append(int(parent[chain[-1]]))
        flat = np.array(chain[::-1], dtype=np.int64)
        local = np.stack(np.divmod(flat, costmap.shape[1]), axis=1)
        return costmap.to_full(local)
