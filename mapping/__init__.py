"""Pure mapping library: depth frames + poses -> local and global occupancy maps.

Never imports `activenav`; usable with any robot's depth frames and poses.

- `mapping.geometry`: MapGeometry, the map settings in metres (resolution, global / local / crop
  extents) and the cell counts derived from them; every default of the maps comes from it.
- `mapping.grid`: GridSpec, the one world <-> cell conversion.
- `mapping.cells`: channels (OBSTACLE, EXPLORED, GOAL), cell values, goal bitmask helpers.
- `mapping.projection`: SensorSpec, LocalMapSpec, Projector (depth -> 61x61 local map, optionally
  grid-aligned to a registration plan).
- `mapping.registration`: register_reference (the specification), register (windowed, identical;
  RegistrationPlan.reads: which local cell each global cell copies).
- `mapping.crop`: the egocentric 125x125 crop.
- `mapping.mapper`: Mapper, the per-episode global maps.
"""

from mapping.cells import EMPTY, EXPLORED, GOAL, MARKED, NUM_CHANNELS, OBSTACLE, Reduce, goal_bit, goal_cells
from mapping.crop import CROP_CELLS, egocentric_crop
from mapping.grid import GridSpec
from mapping.mapper import Mapper
from mapping.projection import LocalMapSpec, Projector, SensorSpec, project
from mapping.registration import plan_registration, register, register_reference

__all__ = [
    "CROP_CELLS", "EMPTY", "EXPLORED", "GOAL", "MARKED", "NUM_CHANNELS", "OBSTACLE", "GridSpec", "LocalMapSpec",
    "Mapper", "Projector", "Reduce", "SensorSpec", "egocentric_crop", "goal_bit", "goal_cells", "plan_registration",
    "project", "register", "register_reference",
]
