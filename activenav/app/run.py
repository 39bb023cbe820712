"""`activenav run`: one episode of the full stack, printed goal by goal."""

from __future__ import annotations

import argparse
import logging
import sys
import time

from typing import TYPE_CHECKING

import numpy as np

from activenav import registry
from activenav.suite import EpisodeSuite, SuiteSpec

if TYPE_CHECKING:
    from activenav.agent import Agent
    from activenav.robot import RobotConfig

# The agent's modules (numba, cv2, the planners) are imported by the functions that build and run
# it, after the episode source and index are checked: `activenav run` answers bad input at once.

log = logging.getLogger(__name__)


def suite_from_args(args: argparse.Namespace) -> EpisodeSuite:
    return EpisodeSuite(SuiteSpec(scenes=args.scenes, dataset=args.dataset, num_goals=args.goals, seed=args.seed,
                                  split=getattr(args, "split", None)))


def build_agent(planner: str, camera: str, checkpoint, rng: np.random.Generator, occant_checkpoint=None,
                robot: RobotConfig | None = None, nav_checkpoints: dict | None = None) -> Agent:
    """The agent of one episode of `robot` (None: the default robot, the one the worlds of `run`
    and `eval` simulate; both build the agent this way, so their results agree). An end-to-end
    --planner (registry.END_TO_END_AGENTS) is an `EndToEndAgent` of its camera setting's model
    (`nav_checkpoints[camera]`, else the shipped one) on the end-to-end robot (64 px camera).

    The per-step networks (EXPO and the OccAnt UNet, both in numpy) see one frame at a time: one
    BLAS thread is faster than several (measured 10 ms -> 2.5 ms per OccAnt window, 15 ms -> 0.65 ms
    per EXPO step on a loaded machine) and keeps parallel workers from oversubscribing the cores.
    torch is imported only by the end-to-end agents."""
    from threadpoolctl import threadpool_limits

    from activenav.agent import Agent
    from activenav.camera import make_camera_policy
    from activenav.navigation import nav_policy_factory
    from activenav.robot import RobotConfig

    threadpool_limits(1)
    if planner in registry.END_TO_END_AGENTS:
        from activenav.endtoend.actions import model_setting
        from activenav.endtoend.agent import make_end_to_end_agent
        from activenav.endtoend.observation import E2E_ROBOT

        return make_end_to_end_agent(planner, camera, (nav_checkpoints or {}).get(model_setting(camera)),
                                     E2E_ROBOT if robot is None else robot, rng, checkpoint)
    robot = RobotConfig() if robot is None else robot
    return Agent(nav_policy_factory(planner, occant_checkpoint),
                 make_camera_policy(camera, rng=rng, checkpoint=checkpoint, robot=robot), robot=robot)


def run_command(args: argparse.Namespace) -> int:
    suite = suite_from_args(args)
    episode = suite.episode(args.episode)
    from activenav.episode_loop import run_episode

    rng = np.random.default_rng([args.seed, args.episode])
    agent = build_agent(args.planner, args.camera, args.checkpoint, rng, args.occant_checkpoint,
                        nav_checkpoints=args.nav_checkpoint)
    text = sys.stderr if args.stdout else sys.stdout  # stdout may carry the recording itself
    print(f"episode {episode.episode_id} on {episode.scene_id}: {episode.num_goals} goal{'s' if episode.num_goals != 1 else ''} "
          f"({', '.join(c for c, _, _ in episode.goals)}), geodesic {episode.geodesic_distance_m:.2f} m, "
          f"planner {args.planner}, camera {args.camera}", file=text)

    def on_goal(index: int, step: int, walked_m: float) -> None:
        category = episode.goals[index][0]
        print(f"  goal {index + 1}/{episode.num_goals} ({category}) found at step {step}, walked {walked_m:.2f} m",
              file=text)

    hook = None
    if (args.viz or args.save is not None or args.snapshot is not None or args.connect is not None or args.stdout
            or args.serve):
        from activenav.app.viz import GRPC_PORT, WEB_VIEWER_PORT, RerunLogger  # rerun only when asked for

        hook = RerunLogger.open(episode, save=args.save, spawn=args.viz, snapshot=args.snapshot,
                                connect=args.connect, stdout=args.stdout, serve=args.serve,
                                serve_ports=tuple(args.serve_ports or (GRPC_PORT, WEB_VIEWER_PORT)))
        if hasattr(agent, "always_heuristic"):  # a modular agent: the heuristic direction is shown whatever
            agent.always_heuristic = True       # the camera policy (an end-to-end agent has none)
        if hook.viewer_url is not None:
            print(f"viewer: {hook.viewer_url}", file=text, flush=True)
    try:
        result = run_episode(suite, episode, agent, rng, max_steps=args.max_steps, on_goal=on_goal,
                                            hook=hook, want_rgb=hook is not None)
    finally:
        if hook is not None:
            hook.close()
    m = result.metrics
    print(f"result: success {m.success:.0f}  progress {m.progress:.3f}  spl {m.spl:.3f}  ppl {m.ppl:.3f}  "
          f"steps {result.steps}  walked {result.walked_m:.2f} m  explored {result.explored_m2:.1f} m2", file=text)
    if args.serve:
        print(f"serving the recording at {hook.viewer_url} until Ctrl-C", file=text, flush=True)
        try:
            while True:
                time.sleep(3600)
        except KeyboardInterrupt:
            pass
    return 0
