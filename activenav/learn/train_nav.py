"""What `activenav train-nav` trains: the end-to-end navigation agents (`activenav.endtoend`) with
the project's PPO (`learn.ppo.train_policy`) on `learn.nav_env.NavTrainingEnv`s spread over
worker processes. Scenes as train-camera's (`train_camera.training_scene_ids`: procedural
training houses, the house benchmark's train split, LIFULL train plans; never val or test)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from activenav.endtoend.actions import ACTION_SPACES
from activenav.endtoend.observation import E2E_ROBOT
from activenav.endtoend.nets import MULTION_MAP_CELLS, NavNet, NavNetConfig, read_nav_checkpoint, save_nav_checkpoint
from activenav.endtoend.warm_start import CAMERA_VARIANT_LOGIT_OFFSET, fixed_from_fixed, joint_from_fixed
from activenav.learn.nav_env import STATS, TERMS, NavEnvConfig, observed_offset_bins
from activenav.learn.ppo import PolicyFiles, PPOConfig, seeded, train_policy


@dataclass(frozen=True)
class NavEnvFactory:
    """Picklable make_env(index) for the worker processes."""

    scene_ids: tuple[str, ...]
    config: NavEnvConfig = NavEnvConfig()

    def __call__(self, index: int):
        from activenav.learn.nav_env import NavTrainingEnv

        return NavTrainingEnv(self.scene_ids, self.config)


def net_config_for(env: NavEnvConfig, agent: str = "ddppo") -> NavNetConfig:
    """The network an env's observations and action space ask for (multion: the env must observe
    the pose; a map of `nets.MULTION_MAP_CELLS`, on the end-to-end camera `E2E_ROBOT.camera`)."""
    if env.pose != (agent == "multion"):
        raise ValueError(f"the {agent} agent {'needs' if agent == 'multion' else 'takes no'} pose observations")
    camera = E2E_ROBOT.camera
    mapped = {"map_cells": MULTION_MAP_CELLS, "hfov_deg": camera.hfov_deg, "min_depth_m": camera.min_depth_m,
              "max_depth_m": camera.max_depth_m} if agent == "multion" else {}
    return NavNetConfig(agent=agent, camera=env.camera, views=env.views, num_actions=ACTION_SPACES[env.camera],
                        camera_offsets=observed_offset_bins(env), image_px=E2E_ROBOT.camera.width_px,
                        camera_inputs=env.camera_inputs, **mapped)


def train_nav(cfg: PPOConfig, factory: NavEnvFactory, out_dir: str | Path, agent: str = "ddppo", resume: bool = False,
              stop_after_updates: int | None = None, on_update=None, init_from: NavNet | None = None,
              init_variant_logit_offset: float = CAMERA_VARIANT_LOGIT_OFFSET) -> NavNet:
    """Train (or resume) an end-to-end agent; files as `train_policy`'s (checkpoint.pt of format
    nets.CHECKPOINT_FORMAT, metrics.jsonl). `init_from`: a fixed-camera network the network of a
    new run starts as (a joint one: `warm_start.joint_from_fixed` with `init_variant_logit_offset`; a
    fixed one: `warm_start.fixed_from_fixed`, reading the inputs the env adds; a resumed run starts from
    its checkpoint)."""
    net_config = net_config_for(factory.config, agent)
    seeded(cfg)
    net = NavNet(net_config)
    if init_from is not None:
        env = factory.config
        net = joint_from_fixed(init_from, init_variant_logit_offset, env.camera_inputs) if env.camera == "joint" \
            else fixed_from_fixed(init_from, net_config.camera_offsets > 0, env.camera_inputs)
        if net.config != net_config:
            raise ValueError(f"the warm-started network {net.config} is not the one the env asks for ({net_config})")
    files = PolicyFiles(save_nav_checkpoint, read_nav_checkpoint,
                        lambda payload, path: NavNetConfig.from_dict(payload.get("net_config"), path), net_config)
    return train_policy(cfg, factory, out_dir, net, files, TERMS, STATS, resume, stop_after_updates, on_update)


def export_nav_model(run_checkpoint: str | Path, dest: str | Path) -> dict:
    """Write the network of a train-nav checkpoint without its optimizer / RNG / env state (the
    files shipped as activenav/data/ddppo_<camera>.pt); returns the metadata kept beside the weights."""
    from activenav.endtoend.nets import load_nav_net

    payload = read_nav_checkpoint(run_checkpoint)
    meta = {"update": int(payload["update"]), "env_steps": int(payload["env_steps"]),
            "ppo_config": payload.get("ppo_config", {})}
    save_nav_checkpoint(dest, load_nav_net(run_checkpoint), **meta)
    return meta
