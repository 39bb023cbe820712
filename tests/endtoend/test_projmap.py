"""The multion agent's projected feature map: points land where the pinhole geometry puts them,
the crop turns with the body, the map remembers earlier frames (without differentiating them) and
forgets them at an episode start (the whole network's sequence = steps: tests/endtoend/test_nets.py)."""

import math

import pytest
import torch

from activenav.endtoend.nets import NavNetConfig, frame_geometry
from activenav.endtoend.projmap import ProjectedMap

CELLS, RES_M, CROP = 80, 0.6, 25
MID = CROP // 2


def projected_map(channels: int = 4) -> ProjectedMap:
    torch.manual_seed(0)
    return ProjectedMap(32, channels, CELLS, RES_M, CROP, 16, 64, frame_geometry(NavNetConfig(), 4))


def wall(depth_m: float) -> torch.Tensor:
    """One step's one 64 x 64 uint8 depth image (observation.encode_views' coding) of a flat wall."""
    return torch.full((1, 1, 64, 64), round(depth_m / 5.0 * 255), dtype=torch.uint8)


def test_a_wall_ahead_lands_in_the_cells_the_pinhole_model_gives():
    m = projected_map()
    code = round(3.0 / 5.0 * 255)  # 153 -> 3.0 m exactly
    ahead, left, valid = m.ground_points(wall(3.0))
    assert valid.all() and torch.allclose(ahead, torch.full_like(ahead, code * 5.0 / 255))
    f = 32 / math.tan(math.radians(39.5))  # 64 px, 79 deg
    # grid point j looks through pixel u = 4 j + 2, whose ray the raycaster casts at -(u - 32) / f
    expected_left = torch.tensor([-(4 * j + 2 - 32) / f * 3.0 for j in range(16)])
    torch.testing.assert_close(left[0, 0, 5], expected_left)
    # facing +y from the origin: the wall is the row 3 m up, x = -left
    cells, ok = m._world_cells(ahead, left, valid, torch.tensor([[0.0, 0.0, math.pi / 2, math.pi / 2]]))
    assert ok.all()
    rows, cols = cells[0] // CELLS, cells[0] % CELLS
    assert set(rows.tolist()) == {math.floor(3.0 / RES_M) + CELLS // 2}
    assert set(cols.tolist()) == {math.floor(-x / RES_M) + CELLS // 2 for x in expected_left.tolist()}


def test_each_point_takes_the_features_of_the_receptive_fields_centred_near_it():
    """The encoder's 4 x 4 cells see pixels [8 j, 8 j + 36): centres 18, 26, 34, 42. A feature in
    cell column 1 only reaches the grid points (pixels 4 i + 2, centres 4 i + 2.5) within 8 px of
    26, linearly; points left of 18 or right of 42 take the edge columns' features."""
    m = projected_map(channels=1)
    with torch.no_grad():
        m.features[0].weight.zero_()
        m.features[0].weight[0, 0] = 1.0
        m.features[0].bias.zero_()
    trunk = torch.zeros(1, 32, 4, 4)
    trunk[0, 0, :, 1] = 1.0
    at_points = m.frame_features(trunk).view(16, 16)
    centres = torch.arange(16) * 4 + 2.5
    expected = (1.0 - (centres - 26.0).abs() / 8.0).clamp(min=0.0)
    torch.testing.assert_close(at_points, expected.expand(16, 16))
    trunk[0, 0, :, 1], trunk[0, 0, :, 0] = 0.0, 1.0
    at_points = m.frame_features(trunk).view(16, 16)[0]
    assert (at_points[centres <= 18] == 1.0).all() and (at_points[centres >= 26] == 0.0).all()


def test_without_a_return_nothing_is_projected():
    m = projected_map()
    for depth in (wall(5.0), wall(0.5), torch.zeros(1, 1, 64, 64, dtype=torch.uint8)):
        assert not m.ground_points(depth)[2].any()


def test_a_camera_turned_left_of_the_body_puts_the_wall_left_in_the_crop():
    m = projected_map()
    ahead, left, valid = m.ground_points(wall(3.0))
    cells, ok = m._crop_cells(ahead, left, valid, torch.tensor([[0.0, 0.0, 0.0, math.pi / 2]]))
    rows, cols = cells[0][ok[0]] // CROP, cells[0][ok[0]] % CROP
    assert set(cols.tolist()) == {MID - 5}  # 3 m to the left
    assert rows.min() < MID < rows.max()  # spread along the body's heading, around it


@pytest.mark.parametrize("yaw_rad,cell", [(math.pi / 2, (MID - 5, MID)), (0.0, (MID, MID - 5)),
                                          (-math.pi / 2, (MID + 5, MID)), (math.pi, (MID, MID + 5))])
def test_the_crop_turns_with_the_body(yaw_rad, cell):
    """A feature 3 m north of the body (+y) is ahead when the body faces north, to its left facing
    east (+x), behind facing south, to its right facing west; the body stands at a cell centre so
    the bilinear crop reads it whole."""
    m = projected_map()
    maps = torch.zeros(1, 4, CELLS, CELLS)
    maps[0, :, CELLS // 2 + 5, CELLS // 2] = 1.0  # the cell whose centre is (0.3, 3.3)
    crop = m._sample_crop(maps, torch.tensor([[0.3, 0.3, yaw_rad, 0.0]]))[0, 0]
    assert crop[cell] == pytest.approx(1.0, abs=1e-5) and crop.sum() == pytest.approx(1.0, abs=1e-4)


def test_the_map_remembers_a_frame_but_is_not_differentiated_through_it():
    """Step 1 sees nothing (no return): its map encoding reads step 0's frame from the memory, yet
    sends no gradient into the projection's features (MultiON's update differentiates the current
    frame only)."""
    m = projected_map(channels=16)
    trunk = torch.rand(2, 32, 4, 4)
    depth = torch.cat([wall(3.0), wall(5.0)])
    pose = torch.tensor([[0.0, 0.0, 0.0, 0.0]] * 2)
    state = torch.zeros(1, m.state_size)
    encoded, after = m(trunk, depth, pose, state, torch.ones(2, 1))
    blind, _ = m(trunk, torch.cat([wall(5.0), wall(5.0)]), pose, state, torch.ones(2, 1))
    assert after.gt(0).any() and not torch.allclose(encoded[1], blind[1])
    encoded[1].sum().backward(retain_graph=True)
    assert m.features[0].weight.grad.abs().max() == 0.0 and m.encoder[0].weight.grad.abs().max() > 0.0
    m.zero_grad()
    encoded[0].sum().backward()  # the current frame is differentiated
    assert m.features[0].weight.grad.abs().max() > 0.0
    # an episode start clears the memory: step 1 reads nothing of step 0
    restarted, _ = m(trunk, depth, pose, state, torch.tensor([[1.0], [0.0]]))
    torch.testing.assert_close(restarted[1], blind[1])


def test_each_view_of_the_rig_projects_by_its_own_heading():
    """The 4-camera rig (front, left, right, back at 0, +90, -90, 180 deg from the camera): a wall
    3 m away seen by the left view only, the body and camera facing +y, is the column 3 m to the
    world's -x (the body's left) in the map and the crop column 3 m left; the front view, which
    sees nothing, writes nothing; the left view's wall is the front view's wall turned 90 deg."""
    torch.manual_seed(0)
    m = ProjectedMap(32, 4, CELLS, RES_M, CROP, 16, 64, frame_geometry(NavNetConfig(), 4),
                     (0.0, math.pi / 2, -math.pi / 2, math.pi))
    depth = torch.cat([wall(5.0), wall(3.0), wall(5.0), wall(5.0)], dim=1)  # (1, 4, 64, 64)
    ahead, left, valid = m.ground_points(depth)
    assert ahead.shape == (1, 4, 16, 16) and valid[0, 1].all() and not valid[0, [0, 2, 3]].any()
    pose = torch.tensor([[0.0, 0.0, math.pi / 2, math.pi / 2]])
    cells, ok = m._world_cells(ahead, left, valid, pose)
    assert cells.shape == ok.shape == (1, 4 * 256) and ok[0].sum() == 256
    cols = set((cells[0][ok[0]] % CELLS).tolist())
    assert cols == {math.floor(-3.0 / RES_M) + CELLS // 2}
    # the same wall seen ahead by a one-view map from a body facing -x lands in the same cells
    one = projected_map()
    a1, l1, v1 = one.ground_points(wall(3.0))
    same, _ = one._world_cells(a1, l1, v1, torch.tensor([[0.0, 0.0, math.pi, math.pi]]))
    assert cells[0][ok[0]].tolist() == same[0].tolist()
    crop_cells, in_crop = m._crop_cells(ahead, left, valid, pose)
    assert set((crop_cells[0][in_crop[0]] % CROP).tolist()) == {MID - 5}
    # the whole forward pass takes the four views' trunks and writes the left view's features
    encoded, after = m(torch.rand(4, 32, 4, 4), depth, pose, torch.zeros(1, m.state_size), torch.ones(1, 1))
    written = after.view(4, CELLS, CELLS).sum(0).nonzero()
    assert encoded.shape == (1, 64) and set(written[:, 1].tolist()) == cols
