"""The agent loop: initial sweep, heuristic only when needed, extra fixed views, run == eval."""

import numpy as np
import pytest

from activenav.agent import Agent, StackConfig
from activenav.camera import make_camera_policy
from activenav.episode_loop import WorldCache, agent_observation, episode_context, run_episode
from activenav.errors import CheckpointError
from activenav.navigation import nav_policy_factory
from activenav.robot import RobotConfig
from activenav.sim.actions import CameraAction, NavAction
from activenav.suite import EpisodeSuite, SuiteSpec
from activenav.task.multion import MultiONTask


def _task(suite, episode, worlds):
    world = worlds.get(suite, episode.scene_id)
    return MultiONTask(world, suite.navgrid(episode.scene_id))


def _start(agent, task, episode, context=None):
    """Reset `task` to `episode` and `agent` to its context; the first observation."""
    frame = task.reset(episode)
    agent.reset(np.random.default_rng(0), context if context is not None else episode_context(task, agent.robot))
    return agent_observation(task, agent, frame)


def _step(agent, task, obs):
    """One step of the loop: the agent acts on `obs`, the task steps; the next observation."""
    nav, cam, _ = agent.act(obs)
    step = task.step(nav, cam)
    return agent_observation(task, agent, step.observation, step)


def test_initial_sweep_then_policy_and_heuristic_only_when_needed():
    suite, worlds = EpisodeSuite(SuiteSpec(num_goals=1)), WorldCache()
    episode = suite.episode(2)
    for camera, wants in (("fixed", False), ("heuristic", True)):
        agent = Agent(nav_policy_factory("fbe"), make_camera_policy(camera))
        task = _task(suite, episode, worlds)
        obs = _start(agent, task, episode)
        actions = []
        for _ in range(5):
            nav, cam, decision = agent.act(obs)
            actions.append((nav, cam))
            assert decision is agent.decision and (decision.heuristic is not None) == wants
            step = task.step(nav, cam)
            obs = agent_observation(task, agent, step.observation, step)
        # official start: three body-left + camera-left steps (a 90 degree sweep)
        assert actions[:3] == [(NavAction.TURN_LEFT, CameraAction.LEFT)] * 3
    worlds.close()


def test_multi_fixed_maps_four_views_at_once():
    suite, worlds = EpisodeSuite(SuiteSpec(num_goals=1)), WorldCache()
    episode = suite.episode(0)
    areas = {}
    for camera in ("fixed", "multi-fixed"):
        agent = Agent(nav_policy_factory("fbe"), make_camera_policy(camera))
        task = _task(suite, episode, worlds)
        obs = _start(agent, task, episode)
        assert len(obs.extra_views) == (3 if camera == "multi-fixed" else 0)
        agent.observe(obs)
        areas[camera] = agent.mapper.explored_area_m2
    # four 79-degree views cover far more of the surroundings than one
    assert areas["multi-fixed"] > 1.5 * areas["fixed"] > 0
    worlds.close()


def test_same_seed_same_trajectory_and_metrics():
    suite = EpisodeSuite(SuiteSpec(num_goals=2))
    episode = suite.episode(1)

    def once():
        poses = []

        def hook(step_index, task, agent, step):
            p = task.world.pose
            poses.append((p.x_m, p.y_m, p.yaw_rad, p.camera_yaw_rad))

        agent = Agent(nav_policy_factory("fbe"), make_camera_policy("naive"))
        result = run_episode(suite, episode, agent, np.random.default_rng(7), max_steps=120, hook=hook,
                             worlds=WorldCache())
        return poses, result.metrics

    first, second = once(), once()
    assert first[0] == second[0] and first[1] == second[1]


def test_ground_truth_planners_need_the_truth_and_others_do_not():
    """The agent sees the scene only through its EpisodeContext: FBE runs without ground truth
    (as on a robot); the oracle refuses a context without it instead of reading the simulator."""
    import dataclasses

    suite, worlds = EpisodeSuite(SuiteSpec(num_goals=1)), WorldCache()
    episode = suite.episode(0)
    task = _task(suite, episode, worlds)
    first = task.reset(episode)
    blind = dataclasses.replace(episode_context(task, RobotConfig()), truth=None)
    agent = Agent(nav_policy_factory("fbe"), make_camera_policy("fixed"))
    obs = _start(agent, task, episode, blind)
    for _ in range(10):
        obs = _step(agent, task, obs)
    first = task.reset(episode)
    oracle = Agent(nav_policy_factory("oracle"), make_camera_policy("fixed"))
    oracle.reset(np.random.default_rng(0), blind)
    with pytest.raises(ValueError, match="oracle planner plans on the ground truth"):
        oracle.observe(agent_observation(task, oracle, first))
    multi = Agent(nav_policy_factory("fbe"), make_camera_policy("multi-fixed"))
    multi.reset(np.random.default_rng(0), blind)
    with pytest.raises(ValueError, match="takes 3 extra views"):  # an observation without them
        multi.observe(agent_observation(task, agent, first))
    worlds.close()


def test_the_planners_assume_the_robots_body():
    """One adapter (activenav.robot.RobotConfig.navigator) gives the costmap and the follower the
    body's radius, step and turn; for the default body it changes nothing."""
    from activenav.sim.config import AgentConfig
    from planners.fbe import ExplorerConfig
    from planners.navigator import NavigatorConfig

    assert RobotConfig().explorer() == ExplorerConfig()
    wide = RobotConfig(body=AgentConfig(radius_m=0.25, step_m=0.1, turn_deg=15.0)).navigator(NavigatorConfig())
    assert wide.costmap.robot_radius_m == wide.follower.robot_radius_m == 0.25
    assert (wide.follower.step_m, wide.follower.turn_deg) == (0.1, 15.0)
    assert wide.astar == NavigatorConfig().astar  # the rest is untouched


def test_one_robot_config_reaches_every_part():
    """A robot other than the default (wider body turning 15 deg, a 90 deg camera panning 45 deg,
    0.1 m cells) reaches the mapper, the guard, the camera policies, the planners and the
    episode's world; an episode whose world simulates another robot is refused."""
    import math

    from activenav.app.run import build_agent
    from activenav.camera.guard import GuardConfig
    from activenav.sim.config import AgentConfig, CameraConfig
    from mapping.geometry import MapGeometry

    robot = RobotConfig(body=AgentConfig(radius_m=0.15, turn_deg=15.0), camera=CameraConfig(hfov_deg=90.0, pan_deg=45.0),
                        map=MapGeometry(resolution_m=0.1, global_extent_m=100.0, local_extent_m=5.1, crop_extent_m=8.1))
    agent = build_agent("fbe", "naive", None, np.random.default_rng(0), robot=robot)
    mapper = agent.mapper
    assert mapper.projector.sensor.hfov_deg == 90.0 and mapper.projector.local.size_cells == 51
    assert mapper.projector.local.resolution_m == 0.1 and mapper.crop_cells == 81 and mapper.maps.shape[1:] == (1000, 1000)
    assert agent.camera_policy._pan_rad == math.radians(45.0) and agent.camera_policy._turn_rad == math.radians(15.0)
    guarded = Agent(nav_policy_factory("fbe"), make_camera_policy("fixed"), StackConfig(guard=GuardConfig()), robot=robot)
    assert (guarded._guard._pan_rad, guarded._guard._turn_rad) == (math.radians(45.0), math.radians(15.0))

    suite = EpisodeSuite(SuiteSpec(num_goals=1), agent=robot.body)
    worlds = WorldCache(camera=robot.camera)
    episode = suite.episode(0)
    task = _task(suite, episode, worlds)
    task.reset(episode)
    context = episode_context(task, robot)
    assert context.robot is robot
    obs = _start(agent, task, episode, context)
    agent.observe(obs)
    follower = agent.nav_policy.config.navigator.follower
    assert (follower.robot_radius_m, follower.turn_deg) == (0.15, 15.0)
    assert agent.mapper.grid.resolution_m == 0.1 and agent.mapper.grid.rows == 1000
    assert agent.nav_policy.layers.margin_cells == 16  # the costmap's 1.6 m margin, in 0.1 m cells
    for _ in range(5):
        obs = _step(agent, task, obs)
    for planner in ("oracle", "occant-gt"):  # the ground-truth planners plan for the robot's body too
        gt = build_agent(planner, "fixed", None, np.random.default_rng(0), robot=robot)
        gt.observe(_start(gt, task, episode, context))
        navigator = gt.nav_policy.config.navigator if planner == "oracle" else gt.nav_policy.explorer.config.navigator
        assert (navigator.follower.robot_radius_m, navigator.costmap.robot_radius_m) == (0.15, 0.15)
    occant = build_agent("occant", "fixed", None, np.random.default_rng(0), robot=robot)
    with pytest.raises(CheckpointError, match="occant.pt: the anticipation model works on 61-cell windows of 0.08 m"):
        occant.observe(_start(occant, task, episode, context))  # the shipped model was made for 0.08 m cells
    with pytest.raises(RuntimeError, match="before Agent.reset"):
        build_agent("fbe", "fixed", None, np.random.default_rng(0), robot=robot).observe(obs)
    with pytest.raises(ValueError, match="the world simulates"):
        episode_context(task, RobotConfig())
    with pytest.raises(ValueError, match="is not the one this agent was built for"):
        build_agent("fbe", "fixed", None, np.random.default_rng(0)).reset(np.random.default_rng(0), context)
    worlds.close()


def test_the_lookahead_camera_gets_the_bearing_of_the_path_ahead():
    # checked in world coordinates, independently of the planners' (row, col) bearing: the point
    # 2 m along the followed path, measured cell by cell from the path cell nearest the body
    suite, worlds = EpisodeSuite(SuiteSpec(num_goals=1)), WorldCache()
    episode = suite.episode(1)
    camera = make_camera_policy("lookahead", ahead_m=2.0)
    agent = Agent(nav_policy_factory("fbe"), camera)
    task = _task(suite, episode, worlds)
    step_obs = _start(agent, task, episode)
    checked, off_body = 0, 0
    for _ in range(60):
        nav, cam, _ = agent.act(step_obs)
        obs, path = agent.decision.camera_obs, agent.nav_policy.path
        if agent.steps >= agent.config.initial_sweep_steps:
            assert (obs.path_angle_rad is None) == (path is None or not len(path))
        if obs.path_angle_rad is not None:
            grid = agent.mapper.grid
            x_m, y_m, _ = agent.decision.pose
            xs, ys = grid.cell_to_world(path[:, 0], path[:, 1])
            start = int(np.argmin(np.hypot(xs - x_m, ys - y_m)))
            walked, i = 0.0, start
            while i + 1 < len(path) and walked < 2.0 - 1e-9:
                walked += float(np.hypot(xs[i + 1] - xs[i], ys[i + 1] - ys[i]))
                i += 1
            world = np.arctan2(ys[i] - y_m, xs[i] - x_m)
            expected = (world - obs.camera_yaw_rad + np.pi) % (2 * np.pi) - np.pi
            assert abs((obs.path_angle_rad - expected + np.pi) % (2 * np.pi) - np.pi) < 1e-9
            checked += 1
            off_body += abs(obs.camera_offset_rad) > 0.1  # camera yaw, not body yaw, is the reference
        if task.done:
            break
        step = task.step(nav, cam)
        step_obs = agent_observation(task, agent, step.observation, step)
    assert checked > 20 and off_body > 0
    worlds.close()
