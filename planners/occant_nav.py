"""OccAnt-style navigation: Mapping + FBE on a global map that also holds what the anticipation
model predicts beyond what depth saw.

`OccAntExplorer` keeps its own global maps (`mapping.Mapper` on the caller's grid). Each frame
the caller hands it the frame (`observe_frame(depth, semantic, camera_pose)`); it registers the
model's anticipation of the frame's plain egocentric projection (the input the model was trained
on) through the same max-pool registration. At each step it aggregates the caller's depth map
into its own inside the window the caller's registrations changed (`Mapper.merge`: the same as
mapping each frame a second time, since max-pool aggregation commutes), then runs the ordinary
`FrontierExplorer` on the result. The caller's own map (depth
only) stays untouched, so explored-area metrics and the camera reward measure what was seen.
"""

from collections.abc import Sequence

import numpy as np

from mapping.cells import EXPLORED, OBSTACLE
from mapping.grid import GridSpec
from mapping.mapper import Mapper
from mapping.projection import LocalMapSpec, SensorSpec
from planners.fbe import ExplorerConfig, FrontierExplorer, InnerExplorerPolicy
from planners.anticipation import Anticipator
from planners.policy import PathPlanner


ANTICIPATED_CHANNELS = (OBSTACLE,)
"""Which anticipated channels enter the planning map: only the predicted obstacles. Registering the
predicted *explored* cells too made frontiers vanish (the model closes rooms it has not seen), so
FBE stopped exploring before the goals were seen (70.5% vs FBE's 94.7% success on the first 95
LIFULL-test 3-ON episodes, docs/results.md). Predicted free space adds nothing to A*, which
already treats unknown cells as free."""

PLANNING_OCCUPIED_THRESHOLD = 0.9
"""P(occupied) above which an unseen cell is planned around. At the model's 0.5 (its accuracy
benchmark threshold) predicted walls lined the edge of the seen region and blocked every frontier
behind them; only confident predictions are used for planning (chosen on LIFULL *val* episodes,
docs/results.md)."""


class OccAntExplorer(InnerExplorerPolicy):
    """A `NavigationPolicy` with `observe_frame(local_maps, camera_pose)` (see module docstring)."""

    def __init__(self, model: Anticipator, rng: np.random.Generator, grid: GridSpec, sensor: SensorSpec = SensorSpec(),
                 config: ExplorerConfig = ExplorerConfig(), occupied_threshold: float = PLANNING_OCCUPIED_THRESHOLD,
                 planner: PathPlanner | None = None, local: LocalMapSpec = LocalMapSpec()):
        self.model = model
        self.occupied_threshold = occupied_threshold
        self.mapper = Mapper(grid, sensor, local)
        local, cfg = self.mapper.projector.local, model.config
        if (local.size_cells, local.resolution_m) != (cfg.size_cells, cfg.resolution_m):
            raise ValueError(f"the anticipation model works on {cfg.size_cells}-cell windows of {cfg.resolution_m} m "
                             f"cells, the mapper's local map has {local.size_cells} cells of {local.resolution_m} m")
        self.explorer = FrontierExplorer(rng, config, grid, planner)

    def reset(self) -> None:
        self.mapper.reset()
        self.explorer.reset()

    def observe_frame(self, depth: np.ndarray, semantic: np.ndarray | None, camera_pose: Sequence[float]) -> None:
        """Register the frame's anticipation at the camera pose (x_m, y_m, yaw_rad)."""
        local_maps = self.mapper.projector(depth, semantic)
        anticipated = self.model.anticipate(local_maps[[OBSTACLE, EXPLORED]], self.occupied_threshold)[:1]
        # Only what depth did not see: the seen cells come grid-aligned from the caller's map
        # (`act`); registering them again through the plain egocentric window would thicken
        # every wall by about a cell (mapping.projection) and close doorways.
        anticipated[0][(local_maps[OBSTACLE] != 0) | (local_maps[EXPLORED] != 0)] = 0
        self.mapper.register_local(anticipated, camera_pose, channels=ANTICIPATED_CHANNELS)

    def act(self, maps: np.ndarray, pose: Sequence[float], goal: int, window=None) -> int:
        """Next action on the caller's depth map `maps` (changed only in `window`, or anywhere when
        None) completed by the anticipated cells."""
        if window is None:
            window = (slice(0, maps.shape[1]), slice(0, maps.shape[2]))
        self.mapper.merge(maps, window)
        return self.explorer.act(self.mapper.maps, pose, goal, self.mapper.take_changed_window())

    @property
    def maps(self) -> np.ndarray:
        """The anticipated global maps the explorer plans on (for display)."""
        return self.mapper.maps
