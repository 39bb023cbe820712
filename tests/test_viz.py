"""The rerun step hook: frames in map pixel coordinates, a short .rrd that rerun itself verifies,
and the matplotlib snapshot."""

import math
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from activenav.agent import Agent
from activenav.app.viz import RerunLogger, render_snapshot
from activenav.app.viz_frame import MAP_COLOURS, _direction_px, colourise
from activenav.camera import make_camera_policy
from activenav.episode_loop import run_episode
from activenav.navigation import nav_policy_factory
from activenav.suite import EpisodeSuite, SuiteSpec
from mapping.cells import EXPLORED, GOAL, OBSTACLE, goal_bit
from planners.policy import NavigationPolicy, PlanOverlay

RERUN = Path(sys.executable).with_name("rerun")


def test_colourise_by_hand():
    maps = np.zeros((3, 2, 3), dtype=np.uint8)
    maps[EXPLORED, 0, :] = 255
    maps[OBSTACLE, 0, 2] = 255
    maps[GOAL, 1, 1] = goal_bit(2)  # blue
    img = colourise(maps)
    assert tuple(img[0, 0]) == MAP_COLOURS["explored"]
    assert tuple(img[0, 2]) == MAP_COLOURS["obstacle"]
    assert tuple(img[1, 0]) == MAP_COLOURS["unknown"]
    assert tuple(img[1, 1]) == (0, 0, 255)


def test_headings_in_pixel_coordinates():
    # rows grow southwards: east is +x in the image, north is -y.
    np.testing.assert_allclose(_direction_px(0.0, 10.0), (10.0, 0.0), atol=1e-12)
    np.testing.assert_allclose(_direction_px(math.pi / 2, 10.0), (0.0, -10.0), atol=1e-12)
    np.testing.assert_allclose(_direction_px(math.pi, 2.0), (-2.0, 0.0), atol=1e-12)


class FrontierOracle(NavigationPolicy):
    """The oracle plus an overlay of frontiers and a target as FBE's, to check they are drawn."""

    def __init__(self, inner, grid):
        self.inner = inner
        r, c = grid.rows // 2, grid.cols // 2
        self.cells = np.array([[r - 5, c + 3], [r - 5, c + 4], [r - 6, c + 4]], dtype=np.int64)

    @property
    def path(self):
        return self.inner.path

    def overlay(self):
        return PlanOverlay(path=self.path, frontier_cells=(self.cells,), frontier_centroids=self.cells.mean(axis=0)[None],
                           target_cell=self.cells[1])

    def reset(self):
        self.inner.reset()

    def act(self, maps, pose, goal, window=None):
        return self.inner.act(maps, pose, goal)

    def observe_result(self, collided, moved_m):
        self.inner.observe_result(collided, moved_m)


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("viz")
    suite = EpisodeSuite(SuiteSpec(num_goals=2, seed=0))
    episode = suite.episode(0)
    oracle = nav_policy_factory("oracle")
    agent = Agent(lambda task, grid, rng: FrontierOracle(oracle(task, grid, rng), grid), make_camera_policy("heuristic"))
    logger = RerunLogger.open(episode, save=out / "short.rrd", snapshot=out / "view.png")
    frames = []

    def hook(step_index, task, agent_, step):
        logger(step_index, task, agent_, step)
        frames.append((logger.last_frame, agent_.mapper.grid, logger.builder.window))

    result = run_episode(suite, episode, agent, np.random.default_rng(0), max_steps=5, hook=hook, want_rgb=True)
    logger.close()
    return out, result, frames


def test_frames_are_in_map_pixel_coordinates(short_run):
    _, result, frames = short_run
    assert [f.step for f, _, _ in frames] == list(range(result.steps + 1))
    first, grid, (r0, r1, c0, c1) = frames[0]
    # the global map is centred on the first camera position: continuous cell (rows/2, cols/2)
    assert first.agent_px == pytest.approx((grid.cols // 2 - c0, grid.rows // 2 - r0))
    last = frames[-1][0]
    assert last.map_rgb.shape == (r1 - r0, c1 - c0, 3)
    assert len(last.trajectory_px) == result.steps + 1
    assert last.rgb is not None and last.rgb.shape == (128, 128, 3)
    assert last.depth.shape == (128, 128) and last.crop_rgb.shape == (125, 125, 3)
    # the fake FBE attributes: three frontier cells, target = cell (r-5, c+4) drawn at its centre
    assert last.frontier_cells_px.shape == (3, 2)
    assert last.target_px == pytest.approx((grid.cols // 2 + 4 - c0 + 0.5, grid.rows // 2 - 5 - r0 + 0.5))
    assert last.path_px is not None and len(last.path_px) >= 2
    assert [g.found for g in last.goals] == [False, False] and last.goals[0].label.startswith("1 ")
    assert last.scalars["explored_m2"] == pytest.approx(result.explored_m2)
    assert {"reward/area", "reward/heading", "reward/turn", "reward/total", "distance_to_goal_m"} <= set(last.scalars)
    # the area term of the camera reward is the explored-area gain of the step
    assert last.scalars["reward/area"] == pytest.approx(result.explored_curve_m2[-1] - result.explored_curve_m2[-2])


@pytest.mark.skipif(not RERUN.exists() and shutil.which("rerun") is None, reason="rerun CLI not installed")
def test_rrd_is_verified_by_rerun_and_holds_the_entities(short_run):
    out, result, _ = short_run
    exe = str(RERUN) if RERUN.exists() else shutil.which("rerun")
    rrd = out / "short.rrd"
    verify = subprocess.run([exe, "rrd", "verify", str(rrd)], capture_output=True, text=True, timeout=120)
    assert verify.returncode == 0, verify.stderr
    printed = subprocess.run([exe, "rrd", "print", str(rrd)], capture_output=True, text=True, timeout=120)
    assert printed.returncode == 0, printed.stderr
    rows: dict[str, int] = {}
    for n, entity in re.findall(r"with (\d+) rows .*? - (/\S+) - data columns", printed.stdout):
        rows[entity] = rows.get(entity, 0) + int(n)
    steps = result.steps + 1
    for entity in ("/map/image", "/crop/image", "/world/camera/rgb", "/world/camera/depth", "/world/agent",
                   "/map/trajectory", "/map/camera/frustum", "/map/goals", "/metrics/explored_m2"):
        assert rows.get(entity) == steps, (entity, rows.get(entity))
    assert rows.get("/metrics/reward/total") == result.steps  # no reward before the first step
    assert rows.get("/map/plan/frontiers") == steps and rows.get("/map/plan/target") == steps
    assert "/world/scene" in rows and "/viewport" in rows  # static scene boxes and the blueprint


def test_snapshot_png(short_run, tmp_path):
    out, _, frames = short_run
    assert (out / "view.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    path = render_snapshot(frames[0][0], tmp_path / "first.png", title="step 0")
    assert path.stat().st_size > 10_000


RERUN_BIN = Path(sys.executable).with_name("rerun")


@pytest.mark.skipif(not RERUN_BIN.exists(), reason="the rerun command of the install is not beside this Python")
def test_run_streams_to_stdout_and_to_a_viewer_at_a_url(tmp_path):
    """rerun's --stdout and --connect: the recording piped to a file verifies, the episode's text
    goes to stderr; a recording sent to a rerun server at a URL arrives there."""
    entry = Path(sys.executable).with_name("activenav")
    with open(tmp_path / "piped.rrd", "wb") as out:
        done = subprocess.run([str(entry), "run", "--episode", "0", "--max-steps", "3", "--stdout"], stdout=out,
                              stderr=subprocess.PIPE, text=False, timeout=180, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert b"result: success" in done.stderr
    verify = subprocess.run([str(RERUN_BIN), "rrd", "verify", str(tmp_path / "piped.rrd")], capture_output=True,
                            text=True, timeout=120)
    assert verify.returncode == 0, verify.stderr
    with socket.socket() as s:  # a free port for the server
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    server = subprocess.Popen([str(RERUN_BIN), "--serve-grpc", "--port", str(port), "--save", str(tmp_path / "got.rrd")],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        time.sleep(3)
        done = subprocess.run([str(entry), "run", "--episode", "0", "--max-steps", "3", "--connect",
                               f"rerun+http://127.0.0.1:{port}/proxy"], capture_output=True, text=True, timeout=180)
        assert done.returncode == 0, done.stderr
        time.sleep(1)
    finally:
        os.killpg(server.pid, signal.SIGINT)
        server.wait(timeout=30)
    stats = subprocess.run([str(RERUN_BIN), "rrd", "stats", str(tmp_path / "got.rrd")], capture_output=True, text=True,
                           timeout=120)
    paths = [line for line in stats.stdout.splitlines() if line.startswith("num_entity_paths")]
    assert paths and int(paths[0].split("=")[1]) >= 20, stats.stdout + stats.stderr  # the map layers, agent, camera...


@pytest.mark.parametrize("camera", ["joint", "separated"])
def test_end_to_end_agents_are_drawn(tmp_path, camera):
    """An end-to-end agent (no navigation policy, no modular decision) and the fixed model inside
    the modular loop (separated: EXPO moves the camera) draw frames of their 64 px camera: the map
    of what the camera saw, the pose, no plan overlays; the camera's reward terms only where a
    camera policy decides."""
    import torch

    from activenav.camera import SHIPPED_EXPO_CHECKPOINT
    from activenav.endtoend.actions import MODEL_SETTINGS, model_setting
    from activenav.endtoend.agent import make_end_to_end_agent
    from activenav.endtoend.nets import NavNet, save_nav_checkpoint
    from activenav.endtoend.observation import E2E_ROBOT
    from activenav.learn.nav_env import NavEnvConfig
    from activenav.learn.train_nav import net_config_for

    space, views = MODEL_SETTINGS[model_setting(camera)]
    torch.manual_seed(0)
    path = tmp_path / "model.pt"
    save_nav_checkpoint(path, NavNet(net_config_for(NavEnvConfig(camera=space, views=views))))
    agent = make_end_to_end_agent("ddppo", camera, path, E2E_ROBOT, np.random.default_rng(0), SHIPPED_EXPO_CHECKPOINT)
    suite = EpisodeSuite(SuiteSpec(num_goals=1, seed=0), agent=E2E_ROBOT.body)
    episode = suite.episode(0)
    logger = RerunLogger.open(episode, save=tmp_path / "e2e.rrd")
    frames, poses = [], []

    def hook(step_index, task, agent_, step):
        logger(step_index, task, agent_, step)
        frames.append(logger.last_frame)
        poses.append(task.world.pose)

    result = run_episode(suite, episode, agent, np.random.default_rng(0), max_steps=6, hook=hook, want_rgb=True)
    logger.close()
    assert len(frames) == result.steps + 1 == 7
    last = frames[-1]
    assert last.rgb.shape == (64, 64, 3) and last.depth.shape == (64, 64)
    assert last.path_px is None and last.frontier_cells_px is None and last.target_px is None
    assert last.scalars["explored_m2"] == pytest.approx(result.explored_m2) and result.explored_m2 > 0
    assert (last.map_rgb == MAP_COLOURS["explored"]).all(axis=2).any()
    # the drawn pose is the simulator's at every step (the forced sweep pans the camera left first)
    for frame, pose in zip(frames, poses):
        assert frame.pose == pytest.approx((pose.x_m, pose.y_m, pose.yaw_rad, pose.camera_yaw_rad))
    assert ("reward/total" in last.scalars) == (camera == "separated")
    assert (tmp_path / "e2e.rrd").stat().st_size > 10_000
