"""The raycast renderer against pybullet's rasteriser (the reference), hand geometry and itself
without culling."""

import math

import numpy as np
import pytest
from scipy import ndimage

from activenav.sim.camera import focal_px, pixel_ray_slopes
from activenav.sim.config import CameraConfig, GoalConfig
from activenav.sim.raycast import Raycaster
from activenav.sim.scene import Box, Scene
from activenav.sim.world import World

WALL_H = 2.5
T = 0.05  # wall half thickness
CAM = CameraConfig()
GOALS = [(0, 2.0, 2.0), (1, 5.5, 4.0), (2, 7.2, 2.2), (3, 1.5, 5.3), (4, 3.0, 0.6), (5, 5.3, 0.5)]


def rooms() -> Scene:
    """8 x 6 m, an inner wall with a door, a rotated partition, rotated fixtures of mixed heights
    (below, at and above the 0.88 m camera)."""
    walls = (Box(4.0, -T, 4.0 + 2 * T, T, WALL_H), Box(4.0, 6.0 + T, 4.0 + 2 * T, T, WALL_H),
             Box(-T, 3.0, T, 3.0, WALL_H), Box(8.0 + T, 3.0, T, 3.0, WALL_H),
             Box(4.5, 1.0, T, 1.0, WALL_H), Box(4.5, 4.5, T, 1.5, WALL_H), Box(6.5, 3.0, 0.8, T, WALL_H, 0.35))
    fixtures = (Box(1.2, 1.0, 0.5, 0.3, 0.75, 0.4), Box(2.5, 4.5, 0.6, 0.25, 0.45, -0.8),
                Box(3.6, 2.6, 0.2, 0.4, 1.8, 0.2), Box(6.8, 1.2, 0.4, 0.4, 1.0, 0.78),
                Box(6.5, 5.0, 0.7, 0.3, 0.9, -0.3), Box(1.0, 3.2, 0.25, 0.25, 0.88, 1.1))
    return Scene("test/rooms", walls=walls, fixtures=fixtures, bounds_m=(-0.1, -0.1, 8.1, 6.1))


def both(sc: Scene, cam: CameraConfig = CAM) -> tuple[World, World]:
    return World(sc, camera=cam), World(sc, camera=cam, renderer="raycast")


def observe_both(ref: World, ray: World, pose: tuple[float, ...]):
    ref.reset_agent(*pose)
    ray.reset_agent(*pose)
    return ref.observe(rgb=False), ray.observe(rgb=False)


def random_free_poses(world: World, rng: np.random.Generator, n: int, box: tuple[float, ...]) -> list:
    poses = []
    while len(poses) < n:
        pose = (rng.uniform(box[0], box[2]), rng.uniform(box[1], box[3]), rng.uniform(-math.pi, math.pi))
        try:
            world.reset_agent(*pose)
        except ValueError:
            continue
        poses.append(pose)
    return poses


def near_edge(depth: np.ndarray, jump_m: float = 0.05) -> np.ndarray:
    """Pixels whose 3x3 neighbourhood spans a depth jump (a silhouette or a grazing face)."""
    return ndimage.maximum_filter(depth, 3, mode="nearest") - ndimage.minimum_filter(depth, 3, mode="nearest") > jump_m


def label_within_one_px(ours: np.ndarray, theirs: np.ndarray) -> np.ndarray:
    """Pixels where `theirs` equals `ours` at the pixel or one of its 8 neighbours."""
    pad = np.pad(ours, 1, mode="edge")
    h, w = ours.shape
    ok = np.zeros(ours.shape, dtype=bool)
    for dv in (-1, 0, 1):
        for du in (-1, 0, 1):
            ok |= pad[1 + dv:1 + dv + h, 1 + du:1 + du + w] == theirs
    return ok


def test_matches_pybullet_over_random_poses():
    sc = rooms()
    rng = np.random.default_rng(0)
    ref, ray = both(sc)
    with ref, ray:
        for w in (ref, ray):
            w.set_goals(GOALS)
        poses = random_free_poses(ref, rng, 60, (0.2, 0.2, 7.8, 5.8))
        bad_depth, off_edge, bad_sem, sem_far, goal_px = [], 0, [], 0, 0
        for pose in poses:
            a, b = observe_both(ref, ray, pose)
            bad = np.abs(a.depth - b.depth) > 0.01
            bad_depth.append(bad.mean())
            off_edge += int((bad & ~near_edge(b.depth)).sum())
            sem = a.semantic != b.semantic
            bad_sem.append(sem.mean())
            sem_far += int((~label_within_one_px(b.semantic, a.semantic)).sum())
            goal_px += int((a.semantic > 0).sum())
    n_px = len(poses) * CAM.width_px * CAM.height_px
    # Measured (seed 0): 0.07 % of depth pixels off by > 1 cm, 0.6 % in the worst frame; 0.03 % semantic.
    # The README's claim: depth within 1 cm on 99.9% of pixels.
    assert max(bad_depth) < 0.01 and np.mean(bad_depth) < 0.001
    assert max(bad_sem) < 0.01 and np.mean(bad_sem) < 0.001
    # Every disagreement is a one-pixel edge effect, but for pybullet's faceted goal cylinder (16
    # facets, 1 mm hull margin) whose silhouette columns read up to ~1 cm deeper: about 3e-5 of pixels.
    assert off_edge / n_px < 2e-4
    assert sem_far == 0
    assert goal_px > 2000  # the goals were in view


@pytest.mark.parametrize("renderer", ["pybullet", "raycast"])
def test_floor_depth_follows_row_convention(renderer):
    """Open floor: planar depth h / -up[v] with pybullet's row convention (sample at v + 1)."""
    sc = Scene("test/floor", walls=(Box(-3.0, 0.0, T, 6.0, WALL_H),))  # behind the camera
    with World(sc, renderer=renderer) as w:
        w.reset_agent(0.0, 0.0, 0.3)
        depth = w.observe(rgb=False).depth
    _, up = pixel_ray_slopes(CAM)
    rows = np.nonzero(up < -CAM.height_m / 4.9)[0]  # floor nearer than 4.9 m
    expected = CAM.height_m / -up[rows]
    assert np.abs(depth[rows] - expected[:, None]).max() < 0.005
    # By hand: the bottom row looks down by 64 / f, f = 64 / tan(39.5 deg) = 77.64 px: 0.88 * 77.64 / 64.
    assert depth[127, 64] == pytest.approx(0.88 / math.tan(math.radians(39.5)), abs=0.005)
    assert (depth[:int(rows[0])] == CAM.max_depth_m).all()


def test_floor_ends_like_pybullet():
    """No walls: the floor rectangle (2 m beyond the lone fixture's reach) ends inside the range."""
    sc = Scene("test/floor-edge", walls=(), fixtures=(Box(0.0, 0.0, 0.2, 0.2, 0.5),))
    ref, ray = both(sc)
    with ref, ray:
        reach = 0.2 * math.sqrt(2.0) + 2.0  # the box reach plus the World's floor margin
        a, b = observe_both(ref, ray, (-1.0, 0.0, 0.0))
    _, up = pixel_ray_slopes(CAM)
    col = CAM.width_px // 2
    t_edge = reach + 1.0  # planar depth of the floor's far edge along the optical axis
    beyond = (up < 0) & (CAM.height_m / -np.minimum(up, -1e-9) > t_edge + 0.05)
    assert (b.depth[beyond, col] == CAM.max_depth_m).all() and beyond.sum() > 3
    assert np.mean(np.abs(a.depth - b.depth) > 0.01) < 0.001  # measured: 0


def test_far_goals_labelled_and_hidden_like_pybullet():
    """A 30 m corridor: one goal in the open at 12 m, one at 20 m behind a partition at 15 m (both
    beyond the cull radius); pybullet labels goals at any distance, and so must we."""
    walls = (Box(15.0, 1.0 + T, 15.5, T, WALL_H), Box(15.0, -1.0 - T, 15.5, T, WALL_H),
             Box(30.0 + T, 0.0, T, 1.0, WALL_H), Box(15.0, -0.45, T, 0.55, WALL_H))  # partition, y < 0.1
    sc = Scene("test/corridor", walls=walls, bounds_m=(-1.0, -1.1, 30.1, 1.1))
    ref, ray = both(sc)
    with ref, ray:
        for w in (ref, ray):
            w.set_goals([(3, 12.0, 0.5), (6, 20.0, -0.5)])
        a, b = observe_both(ref, ray, (0.0, 0.0, 0.0))
    assert 4 in set(np.unique(b.semantic)) and 7 not in set(np.unique(b.semantic))
    assert (b.depth[b.semantic == 4] == CAM.max_depth_m).all()
    assert (~label_within_one_px(b.semantic, a.semantic)).sum() == 0
    assert abs(int((a.semantic == 4).sum()) - int((b.semantic == 4).sum())) <= 8


def test_standing_in_a_goal_sees_its_top():
    """Goals do not block: from the goal's centre, the camera (0.88 m) looks down on its top (0.8 m)."""
    sc = Scene("test/goal-top", walls=(Box(3.0 + T, 0.0, T, 6.0, WALL_H),))
    ref, ray = both(sc)
    goal = GoalConfig()
    with ref, ray:
        for w in (ref, ray):
            w.set_goals([(2, 0.0, 0.0)])
        a, b = observe_both(ref, ray, (0.0, 0.0, 0.0))
    _, up = pixel_ray_slopes(CAM)
    col = CAM.width_px // 2
    # The top disc is hit while its depth (h - H) / -s lies within the radius along the optical axis.
    on_top = (up < 0) & ((CAM.height_m - goal.height_m) / -np.minimum(up, -1e-9) < goal.radius_m - 0.005)
    assert (b.semantic[on_top, col] == 3).all() and (b.depth[on_top, col] == CAM.min_depth_m).all()
    assert (b.semantic[:int(np.argmax(on_top)) - 1, col] == 0).all()
    # pybullet's rasteriser drops parts of the top polygon, whose vertices lie around and behind the
    # camera (measured: 280 of our 2406 goal pixels missing, the bottom rows); what it does label, we do.
    assert ((a.semantic > 0) & ~label_within_one_px(b.semantic, a.semantic)).sum() == 0


class _NoCull(Raycaster):
    """The same renderer testing every box in every column (the reference for culling)."""

    def cull(self, x_m: float, y_m: float, yaw_rad: float) -> np.ndarray:
        return np.arange(self.n_boxes)


def clutter(rng: np.random.Generator, n: int, size_m: float) -> tuple[list[Box], list[float]]:
    boxes = [Box(*rng.uniform(0.0, size_m, 2), *rng.uniform(0.05, 0.8, 2), 0.0, rng.uniform(-math.pi, math.pi))
             for _ in range(n)]
    heights = list(rng.choice([0.3, 0.8, 0.88, 1.2, 2.5], size=n))
    return boxes, heights


def test_culling_changes_nothing():
    """Hundreds of random boxes over 40 x 40 m (walls and fixtures of 5 heights), eight goals far and
    near: the culled render equals the brute-force one exactly (depth to the clipping range)."""
    rng = np.random.default_rng(1)
    boxes, heights = clutter(rng, 600, 40.0)
    floor = (-2.0, -2.0, 42.0, 42.0)
    fast, brute = Raycaster(boxes, heights, floor, CAM), _NoCull(boxes, heights, floor, CAM)
    goals = rng.uniform(0.0, 40.0, (8, 2))
    for r in (fast, brute):
        r.set_goals(goals, range(8))
    culled = []
    for x, y, yaw in zip(*rng.uniform(0.0, 40.0, (2, 40)), rng.uniform(-math.pi, math.pi, 40)):
        d1, s1 = fast.render(x, y, yaw)
        d2, s2 = brute.render(x, y, yaw)
        assert np.array_equal(np.minimum(d1, CAM.max_depth_m), np.minimum(d2, CAM.max_depth_m))
        assert np.array_equal(s1, s2)
        culled.append(len(fast.cull(x, y, yaw)))
    assert np.mean(culled) < 0.1 * len(boxes)  # the culling did cull


def test_fixtures_only_scene_matches_pybullet():
    """No walls: the tallest fixtures (1.5 m) are the occluders; lower ones must still show in front."""
    rng = np.random.default_rng(2)
    fixtures = tuple(Box(*rng.uniform(0.0, 6.0, 2), *rng.uniform(0.1, 0.5, 2), float(h), rng.uniform(-1.5, 1.5))
                     for h in rng.choice([0.4, 0.9, 1.5], size=14))
    sc = Scene("test/fixtures", walls=(), fixtures=fixtures, bounds_m=(0.0, 0.0, 6.0, 6.0))
    ref, ray = both(sc)
    with ref, ray:
        for w in (ref, ray):
            w.set_goals([(1, 3.0, 3.0), (7, 1.0, 5.0)])
        bad = []
        for pose in random_free_poses(ref, rng, 20, (0.0, 0.0, 6.0, 6.0)):
            a, b = observe_both(ref, ray, pose)
            bad.append(np.mean(np.abs(a.depth - b.depth) > 0.01))
            assert np.mean(a.semantic != b.semantic) < 0.01
    assert max(bad) < 0.01


def test_hfov_edge_column_by_hand():
    """A wall ending 20 deg left of the axis on a 160 x 120 image: first wall column W/2 - f tan 20."""
    cam = CameraConfig(width_px=160, height_px=120)
    edge_y = 2.0 * math.tan(math.radians(20.0))
    r = Raycaster([Box(2.05, (edge_y - 6.0) / 2, T, (edge_y + 6.0) / 2, WALL_H)], [WALL_H], (-9, -9, 9, 9), cam)
    depth, _ = r.render(0.0, 0.0, 0.0)
    row = depth[50]
    first = int(np.argmax(row < 4.99))
    assert abs(first - (cam.width_px / 2 - focal_px(cam) * math.tan(math.radians(20.0)))) <= 1.0
    assert np.allclose(row[first:], 2.0)


def test_observe_rgb_flag_and_renderer_choice():
    sc = rooms()
    ref, ray = both(sc)
    with ref, ray:
        for w in (ref, ray):
            w.reset_agent(2.0, 3.0, 0.4)
        assert ray.observe(rgb=False).rgb is None and ref.observe(rgb=False).rgb is None
        full = ray.observe()
        assert full.rgb.shape == (CAM.height_px, CAM.width_px, 3) and full.rgb.dtype == np.uint8
        assert np.array_equal(full.rgb, ref.observe().rgb)
        assert np.array_equal(full.depth, ray.observe(rgb=False).depth)
    with pytest.raises(ValueError):
        World(sc, renderer="opengl")
