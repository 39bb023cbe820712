"""The map settings, in metres, with the cell counts derived in this one place.

DESIGN.md's constants: 0.08 m cells, a 3000 x 3000 global map (240 m), a 61 x 61 local map
(4.88 m ahead of the camera) and a 125 x 125 egocentric crop (10 m). `GridSpec`, `LocalMapSpec`,
the crop, the OccAnt window and the EXPO network take their defaults from `DEFAULT_MAP`; change
the map here and every default follows (learned models record the geometry they were trained
on and refuse another).
"""

from dataclasses import dataclass


@dataclass(frozen=True)
class MapGeometry:
    resolution_m: float = 0.08
    """Side of one square cell, of every map (global, local, crop)."""
    global_extent_m: float = 240.0
    """Side of the square global map."""
    local_extent_m: float = 4.88
    """Side of the square local map of one depth frame (camera at the middle of its bottom edge)."""
    crop_extent_m: float = 10.0
    """Side of the egocentric crop the camera policy sees (camera at its centre)."""

    def __post_init__(self):
        if not self.resolution_m > 0:
            raise ValueError(f"resolution_m {self.resolution_m}: must be > 0")
        for name in ("global_extent_m", "local_extent_m", "crop_extent_m"):
            if self.cells(getattr(self, name)) < 1:
                raise ValueError(f"{name} {getattr(self, name)}: less than one {self.resolution_m} m cell")

    def cells(self, extent_m: float) -> int:
        """Cells across `extent_m` (rounded: the extents are whole numbers of cells)."""
        return cells_of(extent_m, self.resolution_m)

    @property
    def global_cells(self) -> int:
        return self.cells(self.global_extent_m)

    @property
    def local_cells(self) -> int:
        return self.cells(self.local_extent_m)

    @property
    def crop_cells(self) -> int:
        return self.cells(self.crop_extent_m)


def cells_of(length_m: float, resolution_m: float) -> int:
    """Whole cells nearest to `length_m` at `resolution_m`: how every setting given in metres
    (costmap margin, frontier size, update radius, ...) becomes a cell count at the map's resolution."""
    return int(round(length_m / resolution_m))


DEFAULT_MAP = MapGeometry()
"""The project's map (DESIGN.md); 3000 / 61 / 125 cells."""
