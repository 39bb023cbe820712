"""mapping.geometry: the map in metres, cell counts derived in one place."""

import pytest

from mapping.crop import CROP_CELLS
from mapping.geometry import DEFAULT_MAP, MapGeometry
from mapping.grid import GridSpec
from mapping.projection import LocalMapSpec


def test_default_map_is_designs_and_every_default_follows_it():
    # DESIGN.md: 0.08 m cells, 3000 x 3000 global, 61 x 61 local, 125 x 125 crop.
    assert (DEFAULT_MAP.global_cells, DEFAULT_MAP.local_cells, DEFAULT_MAP.crop_cells) == (3000, 61, 125)
    assert GridSpec().shape == (3000, 3000) and GridSpec().resolution_m == 0.08
    assert (LocalMapSpec().size_cells, LocalMapSpec().resolution_m) == (61, 0.08)
    assert CROP_CELLS == 125


def test_cells_follow_the_resolution_and_bad_geometry_is_refused():
    coarse = MapGeometry(resolution_m=0.1)
    assert (coarse.global_cells, coarse.crop_cells) == (2400, 100)
    with pytest.raises(ValueError, match="resolution_m"):
        MapGeometry(resolution_m=0.0)
    with pytest.raises(ValueError, match="crop_extent_m"):
        MapGeometry(crop_extent_m=0.01)
