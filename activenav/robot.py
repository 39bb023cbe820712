"""The one root config: the robot's body, its camera and the maps it builds (`RobotConfig`), and
the adapters that hand each part of the stack its share of it, in this one place:

- the mapper: the camera as a `mapping.SensorSpec`, the local map (cells of the map's geometry,
  obstacles up to the body's height), the global map's size and the crop (`RobotConfig.mapper`);
- the planners: the costmap's inscribed radius and the follower's radius, step and turn are the
  body's (`RobotConfig.navigator`, `RobotConfig.explorer`);
- the camera policies and the look-ahead guard: the camera's pan step and the body's turn
  (`activenav.camera.make_camera_policy(..., robot=)`, `activenav.agent.Agent`).

The simulator is built from the same object (`World(agent=robot.body, camera=robot.camera)`),
and the episode loop checks that the world and the agent agree on it. Map settings are in metres
(mapping.geometry); learned models record the ones they were trained with and refuse another.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

from activenav.sim.config import AgentConfig, CameraConfig
from mapping.geometry import DEFAULT_MAP, MapGeometry

if TYPE_CHECKING:  # the adapters import what they build when called: the CLI's parser needs none of it
    from mapping.mapper import Mapper
    from mapping.projection import LocalMapSpec, SensorSpec
    from planners.fbe import ExplorerConfig
    from planners.navigator import NavigatorConfig


@dataclass(frozen=True)
class RobotConfig:
    body: AgentConfig = field(default_factory=AgentConfig)
    """The body: radius and height, the motion of one FORWARD / TURN action."""
    camera: CameraConfig = field(default_factory=CameraConfig)
    """The RGB-D camera: image, field of view, height, depth range, pan step."""
    map: MapGeometry = DEFAULT_MAP
    """The maps the agent builds: resolution and the global / local / crop extents, in metres."""

    def sensor(self) -> SensorSpec:
        """The camera as the mapper's projection sees it."""
        from activenav.sim.camera import mapping_sensor

        return mapping_sensor(self.camera)

    def local_map(self) -> LocalMapSpec:
        """The local map of one frame: the map's cells; points above the body's height cannot block it."""
        from mapping.projection import LocalMapSpec

        return LocalMapSpec(size_cells=self.map.local_cells, resolution_m=self.map.resolution_m,
                            obstacle_max_height_m=self.body.height_m)

    def mapper(self) -> Mapper:
        """The mapper of this robot (the global map centred on the first pose of each episode)."""
        from mapping.mapper import Mapper

        return Mapper(sensor=self.sensor(), local=self.local_map(), crop_cells=self.map.crop_cells,
                      global_cells=self.map.global_cells)

    def navigator(self, navigator: NavigatorConfig) -> NavigatorConfig:
        """`navigator` with the body's costmap radius and follower radius, step and turn."""
        body = self.body
        return replace(navigator, costmap=replace(navigator.costmap, robot_radius_m=body.radius_m),
                       follower=replace(navigator.follower, robot_radius_m=body.radius_m, step_m=body.step_m,
                                        turn_deg=body.turn_deg))

    def explorer(self, unknown_weight: float = 1.0) -> ExplorerConfig:
        """FBE's settings (also the OccAnt explorers') for this body; `unknown_weight` is the costmap's
        weight of unexplored cells (planners.costmap.CostmapConfig; 1, the default, treats them as free)."""
        from planners.fbe import ExplorerConfig

        config = ExplorerConfig()
        navigator = self.navigator(config.navigator)
        return replace(config, navigator=replace(navigator, costmap=replace(navigator.costmap,
                                                                             unknown_weight=unknown_weight)))
