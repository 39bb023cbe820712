"""The end-to-end navigation network (`ddppo`: the DD-PPO "no map" agent of MultiON's baselines).

Per view, the depth image (scaled to [0, 1]) and the current goal's semantic mask are two input
channels of MultiON's visual encoder: convolutions 8x8 stride 4, 4x4 stride 2, 3x3 stride 1 with
32, 64, 32 channels, ReLU after each, then an FC layer with ReLU (`simple_cnn.RGBCNNOracle`,
kaiming-normal init). Views share the encoder and their features are concatenated (the 4-camera
rig of Table A). The goal category (8) and the previous action are embedded (32 each, MultiON),
with the joint action space also the camera's offset from the body (12 pan-step bins, 32; not
in MultiON, whose camera is fixed: without it the agent would have to count its own pans),
everything is concatenated into a one-layer GRU, whose output feeds the actor (orthogonal init,
gain 0.01) and the critic (orthogonal, gain 1).

A network may also read the camera policy's inputs (`camera_inputs`, the paper's joint agent:
"the camera policy's inputs as well as the navigation inputs"; `endtoend.camera_inputs`): the
50 x 50 sampled map crop through EXPO's map encoder (`camera.expo.map_encoder_layers`, FC 256)
and the heuristic direction's 36 bins through an embedding of 32, into the GRU beside the rest.
A fixed-camera network with them is the joint agent's control: it sees and (with the area
reward) is paid what the joint one is, without the free camera.

Where a CPU budget made it smaller than the papers': 64 x 64 images instead of 256 x 256 (the
first convolution's stride 4 is kept, so the feature map is 4 x 4 instead of 28 x 28); visual
features 256 instead of 512 and a GRU of 256 instead of MultiON's 768 (DD-PPO's 512); depth only,
no RGB (the goal mask carries what RGB would tell about the goal's colour).

Recurrent state as EXPO's (`activenav.recurrent`): one GRU cell, a sequence over episode segments.

`multion` (MultiON's ProjNeural learned-map agent) is the same network with one more input to the
GRU: the encoding of an egocentric crop of a map of image features projected with depth and pose
(`endtoend.projmap`; its map follows the GRU state in the recurrent state). The pose (relative to
the episode's first observation, MultiON's GPS + compass) places the features in the map and the
crop, as in MultiON; the network has no other input of it. With the 4-camera rig every view's
features go into the map, each placed by that view's heading. Smaller than
MultiON's for the same CPU budget: 16 map features instead of 32, an 80 x 80 map of 0.6 m cells
(48 m) and a 25 x 25 crop (15 m) instead of 275 x 275 of 0.8 m and 51 x 51 (41 m; the houses here
are smaller than Matterport3D's; a 33-cell crop doubled the update's cost), image features
projected from a 16 x 16 grid of the image (upsampled from the encoder's 4 x 4) instead of its
28 x 28 feature map, averaged per cell within a frame instead of max-pooled (`projmap`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path

import math

import numpy as np
import torch
from torch import nn

from activenav.camera.expo import map_encoder_layers, one_hot_cells
from activenav.camera.expo_policy import resize_index
from activenav.endtoend.actions import ACTION_SPACES
from activenav.endtoend.camera_inputs import CROP_NET
from activenav.endtoend.observation import VIEW_OFFSETS_RAD, view_yaws_rad
from activenav.endtoend.projmap import FrameGeometry, ProjectedMap
from activenav.errors import CheckpointError
from activenav.io.checkpoint import read_checkpoint as read_versioned
from activenav.io.checkpoint import write_checkpoint
from activenav.recurrent import recurrent_steps
from activenav.sim.camera import pixel_ray_slopes
from activenav.sim.config import GOAL_COLOURS, CameraConfig

CHECKPOINT_FORMAT = "activenav-navnet-v1"
"""Value of the "format" key of every checkpoint holding an end-to-end navigation network."""

KERNELS, STRIDES = (8, 4, 3), (4, 2, 1)
"""The visual encoder's convolutions (MultiON / DD-PPO)."""

AGENTS = ("ddppo", "multion")
"""The end-to-end agents: without a map, and with the projected feature map (`projmap`)."""

MULTION_MAP_CELLS = 80
"""The side of the `multion` agent's map (`NavNetConfig.map_cells`; its other map settings are
the config's defaults): 48 m at 0.6 m, the episode's start in the middle."""

_FLOATS = ("map_resolution_m", "hfov_deg", "min_depth_m", "max_depth_m")


@dataclass(frozen=True)
class NavNetConfig:
    agent: str = "ddppo"
    """Which end-to-end agent (`AGENTS`); "multion" has a map (map_cells > 0), "ddppo" none."""
    camera: str = "fixed"
    """Camera mode of the action space (`endtoend.actions.ACTION_SPACES`)."""
    views: tuple[str, ...] = ("front",)
    """Fixed views whose images the agent sees (`endtoend.observation.VIEW_OFFSETS_RAD`)."""
    image_px: int = 64
    """Side of each view's image."""
    num_actions: int = 4
    """Actions of the action space (4 fixed, 10 joint)."""
    num_goal_categories: int = 8
    """Goal categories (sim.config.GOAL_COLOURS)."""
    goal_embedding: int = 32
    """Width of the goal-category embedding (MultiON)."""
    action_embedding: int = 32
    """Width of the previous-action embedding (MultiON)."""
    conv_channels: tuple[int, int, int] = (32, 64, 32)
    """Output channels of the three convolutions (MultiON)."""
    visual_features: int = 256
    """Width of each view's FC output (MultiON 512)."""
    hidden: int = 256
    """GRU hidden size (MultiON 768, DD-PPO 512)."""
    camera_offsets: int = 0
    """Bins of the camera-to-body offset input (`observation.camera_offset_bin`; 12 for the joint
    action space, whose camera moves apart from the body), 0 for none."""
    offset_embedding: int = 32
    """Width of the camera-offset embedding."""
    map_cells: int = 0
    """Side of the projected feature map in cells (`projmap`; 0: no map, the ddppo agent)."""
    map_resolution_m: float = 0.6
    """Side of a map cell."""
    map_crop: int = 25
    """Side of the egocentric crop the network reads (odd)."""
    map_channels: int = 16
    """Features per map cell."""
    map_points: int = 16
    """Side of the grid of image points projected per frame."""
    map_features: int = 256
    """Width of the map encoder's output."""
    hfov_deg: float = 79.0
    """The camera's horizontal field of view (the projection's; that of `observation.E2E_CAMERA`)."""
    min_depth_m: float = 0.5
    """The camera's near clip (pixels at it project nothing)."""
    max_depth_m: float = 5.0
    """The camera's far clip, the depth input's full scale (pixels at it project nothing)."""
    camera_inputs: bool = False
    """Read the camera policy's inputs too (`endtoend.camera_inputs`): the crop through EXPO's map
    encoder and the heuristic direction through EXPO's embedding (`CROP_NET`'s sizes)."""

    @classmethod
    def from_dict(cls, raw, source: str | Path) -> "NavNetConfig":
        """The config stored in a checkpoint; CheckpointError when it is not one."""
        defaults = {f.name: f.default for f in fields(cls)}
        # added after the first fixed-camera runs (none then), and with the multion agent (no map)
        optional = {"camera_offsets", "offset_embedding", *(k for k in defaults if k.startswith("map_")), *_FLOATS,
                    "camera_inputs"}
        if not isinstance(raw, dict) or not set(defaults) - optional <= set(raw) <= set(defaults):
            raise CheckpointError(source, "net_config is not an end-to-end navigation network configuration")
        values = {**{k: defaults[k] for k in optional}, **raw}
        for key in ("views", "conv_channels"):
            if not isinstance(values[key], (list, tuple)) or not values[key]:
                raise CheckpointError(source, f"net_config {key} is not a list")
            values[key] = tuple(values[key])
        if values["agent"] not in AGENTS or values["camera"] not in ("fixed", "joint"):
            raise CheckpointError(source, f"net_config is agent {values['agent']!r} with camera {values['camera']!r}, "
                                          "not one this version knows")
        if not isinstance(values["camera_inputs"], bool):
            raise CheckpointError(source, f"net_config camera_inputs {values['camera_inputs']!r} is not true or false")
        not_ints = ("agent", "camera", "views", "camera_offsets", "map_cells", "camera_inputs", *_FLOATS)
        ints = [v for k, v in values.items() if k not in not_ints for v in (v if isinstance(v, tuple) else (v,))]
        counts = [values["camera_offsets"], values["map_cells"]]
        if not all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in ints) \
                or not all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in counts) \
                or not all(isinstance(values[k], (int, float)) and not isinstance(values[k], bool)
                           and math.isfinite(values[k]) and values[k] > 0 for k in _FLOATS):
            raise CheckpointError(source, "net_config holds a size that is not a positive number")
        if not values["min_depth_m"] < values["max_depth_m"] or not values["hfov_deg"] < 180.0:
            raise CheckpointError(source, f"net_config's camera ({values['hfov_deg']} deg, {values['min_depth_m']}.."
                                          f"{values['max_depth_m']} m) is not a pinhole camera's")
        if values["num_actions"] != ACTION_SPACES[values["camera"]]:
            raise CheckpointError(source, f"net_config has {values['num_actions']} actions; the {values['camera']} "
                                          f"action space has {ACTION_SPACES[values['camera']]}")
        if values["num_goal_categories"] != len(GOAL_COLOURS):
            raise CheckpointError(source, f"net_config has {values['num_goal_categories']} goal categories, "
                                          f"the task {len(GOAL_COLOURS)}")
        unknown = [v for v in values["views"] if v not in VIEW_OFFSETS_RAD]
        if unknown or len(set(values["views"])) != len(values["views"]) or values["views"][0] != "front":
            raise CheckpointError(source, f"net_config views {list(values['views'])} are not distinct names of "
                                          f"{', '.join(VIEW_OFFSETS_RAD)}, front first")
        return cls(**values)  # settings that build no network (a map on a ddppo agent...): load_nav_net refuses them

    def check_map(self) -> None:
        """ValueError unless the map fits the agent: a multion agent has a map (of all its views; the
        map's own sizes: `projmap.ProjectedMap`), a ddppo agent none."""
        if (self.agent == "multion") != (self.map_cells > 0):
            raise ValueError(f"agent {self.agent} with a map of {self.map_cells} cells (multion has a map, ddppo none)")


def frame_geometry(c: NavNetConfig, trunk_cells: int) -> FrameGeometry:
    """The camera of a config (the simulator's pixel rays at its image size and field of view)
    and its visual encoder's feature map, for the map agent's projection."""
    camera = replace(CameraConfig(), width_px=c.image_px, height_px=c.image_px, hfov_deg=c.hfov_deg,
                     min_depth_m=c.min_depth_m, max_depth_m=c.max_depth_m)
    stride, field = 1, 1
    for kernel, step in zip(KERNELS, STRIDES):
        field, stride = field + (kernel - 1) * stride, stride * step
    return FrameGeometry(tuple(float(v) for v in pixel_ray_slopes(camera)[0]), c.min_depth_m, c.max_depth_m,
                         trunk_cells, stride, field)


class NavNet(nn.Module):
    """See the module docstring. forward_obs: learn.ppo.RecurrentPolicy."""

    def __init__(self, config: NavNetConfig = NavNetConfig()):
        super().__init__()
        self.config = c = config
        layers, channels, size = [], 2, c.image_px
        for kernel, stride, out in zip(KERNELS, STRIDES, c.conv_channels):
            layers += [nn.Conv2d(channels, out, kernel, stride), nn.ReLU(inplace=True)]
            channels, size = out, (size - kernel) // stride + 1
        if size < 1:
            raise ValueError(f"images of {c.image_px} px are too small for the encoder")
        self.encoder = nn.Sequential(*layers, nn.Flatten(), nn.Linear(channels * size * size, c.visual_features),
                                     nn.ReLU(inplace=True))
        for m in self.encoder:
            if isinstance(m, (nn.Conv2d, nn.Linear)):
                nn.init.kaiming_normal_(m.weight, nn.init.calculate_gain("relu"))
                nn.init.zeros_(m.bias)
        self.encoder.to(memory_format=torch.channels_last)  # with channels-last input (encode)
        self.goal_embed = nn.Embedding(c.num_goal_categories, c.goal_embedding)
        self.action_embed = nn.Embedding(c.num_actions, c.action_embedding)
        self.offset_embed = nn.Embedding(c.camera_offsets, c.offset_embedding) if c.camera_offsets else None
        c.check_map()
        if c.camera_inputs:  # EXPO's map encoder (PyTorch's default init, as EXPO's) and heading embedding
            self.register_buffer("crop_index", torch.from_numpy(resize_index(CROP_NET)), persistent=False)
            self.crop_convs, self.crop_fc = map_encoder_layers(CROP_NET)
            self.crop_convs.to(memory_format=torch.channels_last)  # the one-hot cells are laid out channels-last
            self.heading_embed = nn.Embedding(CROP_NET.num_heading_bins, CROP_NET.heading_embedding)
        self.map = ProjectedMap(channels, c.map_channels, c.map_cells, c.map_resolution_m, c.map_crop, c.map_points,
                                c.map_features, frame_geometry(c, size),
                                view_yaws_rad(c.views)) if c.map_cells else None
        inputs = (len(c.views) * c.visual_features + c.goal_embedding + c.action_embedding
                  + (c.offset_embedding if c.camera_offsets else 0)
                  + (CROP_NET.map_features + CROP_NET.heading_embedding if c.camera_inputs else 0)
                  + (c.map_features if c.map_cells else 0))
        self.gru = nn.GRUCell(inputs, c.hidden)
        for name, p in self.gru.named_parameters():
            (nn.init.orthogonal_ if "weight" in name else nn.init.zeros_)(p)
        self.actor = nn.Linear(c.hidden, c.num_actions)
        self.critic = nn.Linear(c.hidden, 1)
        for head, gain in ((self.actor, 0.01), (self.critic, 1.0)):
            nn.init.orthogonal_(head.weight, gain)
            nn.init.zeros_(head.bias)

    def initial_state(self, num_envs: int) -> torch.Tensor:
        """The GRU state, then (multion) the flattened map: zero."""
        return torch.zeros(num_envs, self.config.hidden + (self.map.state_size if self.map is not None else 0))

    def encode(self, obs: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, features) of B observations (depth, goal_mask (B, V, S, S) uint8; goal, prev_action and,
        with camera_offsets, camera_offset (B,) int64; with camera_inputs, crop (B, C, 50, 50)
        uint8 and heuristic_bin (B,) int64) and the visual trunk's (B * V, F, h, w) feature maps
        (before the encoder's FC layer)."""
        b, v, s, _ = obs["depth"].shape
        images = torch.stack([obs["depth"].float() / 255.0, obs["goal_mask"].float()], dim=2)  # (B, V, 2, S, S)
        # channels-last activations and weights: torch's CPU convolutions run them ~1.6x faster
        images = images.reshape(b * v, 2, s, s).contiguous(memory_format=torch.channels_last)
        convs = 2 * len(KERNELS)  # each convolution and its ReLU; then Flatten, Linear, ReLU
        trunk = self.encoder[:convs](images)
        visual = self.encoder[convs:](trunk).reshape(b, v * self.config.visual_features)
        parts = [visual, self.goal_embed(obs["goal"]), self.action_embed(obs["prev_action"])]
        if self.offset_embed is not None:
            parts.append(self.offset_embed(obs["camera_offset"]))
        if self.config.camera_inputs:
            cells = one_hot_cells(obs["crop"], CROP_NET, self.crop_index)
            parts += [self.crop_fc(self.crop_convs(cells)), self.heading_embed(obs["heuristic_bin"])]
        return torch.cat(parts, dim=1), trunk

    def forward_obs(self, obs: dict[str, torch.Tensor], hidden: torch.Tensor, masks: torch.Tensor):
        """T steps of N envs (obs values (T, N, ...)) -> (logits (T, N, A), values (T, N), hidden).
        multion also takes "pose" (T, N, 4) float32 (`projmap.POSE_KEYS`)."""
        t_len, n = masks.shape
        flat = {k: v.reshape(t_len * n, *v.shape[2:]) for k, v in obs.items()}
        feats, trunk = self.encode(flat)
        gru_state = hidden[:, :self.config.hidden]
        if self.map is not None:
            mapped, map_state = self.map(trunk, flat["depth"], flat["pose"], hidden[:, self.config.hidden:], masks)
            feats = torch.cat([feats, mapped], dim=1)
        out, gru_state = recurrent_steps(self.gru, feats.reshape(t_len, n, -1), gru_state, masks, self.training)
        hidden = torch.cat([gru_state, map_state], dim=1) if self.map is not None else gru_state
        return self.actor(out), self.critic(out).squeeze(-1), hidden


class NetStepper:
    """A network deciding one step at a time in an episode: its recurrent state (zero at the first
    decision, as after a reset in training) and each action sampled from its distribution with the
    episode's rng, as habitat-baselines evaluates."""

    def __init__(self, net: NavNet, rng):
        self.net, self.rng = net, rng
        self._hidden = net.initial_state(1)
        self._first = True

    @torch.no_grad()
    def decide(self, obs: dict) -> int:
        """The action for one step's input (`observation.encode_observation`'s dict)."""
        batch = {k: torch.from_numpy(np.asarray(v))[None, None] for k, v in obs.items()}
        masks = torch.tensor([[0.0 if self._first else 1.0]])
        logits, _, self._hidden = self.net.forward_obs(batch, self._hidden, masks)
        self._first = False
        probs = torch.softmax(logits[0, 0].double(), dim=0).numpy()
        return int(self.rng.choice(len(probs), p=probs / probs.sum()))


def save_nav_checkpoint(path: str | Path, net: NavNet, **extra) -> None:
    """Write {format, net_config, model, **extra} atomically (activenav.io.checkpoint)."""
    write_checkpoint(path, CHECKPOINT_FORMAT, {"net_config": asdict(net.config), "model": net.state_dict(), **extra})


def read_nav_checkpoint(path: str | Path) -> dict:
    """The payload of a navigation-network checkpoint, or CheckpointError."""
    return read_versioned(path, CHECKPOINT_FORMAT, "an end-to-end navigation")


def load_nav_net(path: str | Path) -> NavNet:
    """The network of a checkpoint written by save_nav_checkpoint (or the PPO trainer), in eval mode."""
    payload = read_nav_checkpoint(path)
    try:
        net = NavNet(NavNetConfig.from_dict(payload.get("net_config"), path))
    except ValueError as err:  # sizes that do not build a network (e.g. a crop too small for the map encoder)
        raise CheckpointError(path, f"net_config does not build a network: {err}") from None
    try:
        net.load_state_dict(payload["model"])
    except (KeyError, TypeError, RuntimeError) as err:
        problem = str(err).splitlines()[0][:200]
        raise CheckpointError(path, f"model does not match the navigation network: {problem}") from None
    net.eval()
    return net
