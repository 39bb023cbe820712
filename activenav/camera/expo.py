"""The EXPO camera-policy network in torch, as PPO trains it (DESIGN.md section 4); episodes run
the same function in numpy (activenav.camera.expo_policy, which also holds its configuration).

Architecture (what follows the paper, what follows the official code):
- map encoder — after the official code where it is CPU-cheap, after the paper where the official
  choice costs too much on CPU: the 125x125 crop is resized to 50x50 (nearest neighbour, official),
  each cell is reduced to one category (0 unexplored, 1 explored free, 2 obstacle, 3 goal object;
  goal > obstacle > free) and one-hot encoded; then 3 convolutions with the paper's kernel sizes
  4x4, 3x3, 2x2 and the paper's strides 2, 2, 1 (the official 2, 1, 1 costs 2.5x the MACs;
  channels 32, 64, 32), ReLU after each, and an FC layer to 256 (official; the paper has 512).
  The official code embeds the cell values into 16 channels before the first convolution; an
  embedding followed by a convolution is one linear map of the one-hot input, so the first
  convolution on the 4-channel one-hot computes the same family of functions at a quarter of
  the cost (benchmarks/bench_ppo.py measures the network);
- heuristic-direction embedding: 36 bins -> 32 (paper and official);
- nav-action embedding: 4 actions -> 32 (paper and official);
- concat (320) -> 1-layer GRU (hidden 256) -> actor (3 camera actions) and critic (1) heads.

Recurrent state: `forward` takes sequences (T, N) and `masks` (T, N) with mask 0 at the first step
of a new episode; the hidden state is multiplied by the mask before that step, so it restarts
from zero at every episode boundary. One step (T = 1: episodes, rollout collection) runs the GRU
cell `self.gru`; a sequence (the PPO update) runs torch's GRU sequence kernel on the same weights
over the stretches between episode starts (`activenav.recurrent`), so checkpoints keep one layout.
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

import torch
from torch import nn

from activenav.camera.expo_policy import (CHECKPOINT_FORMAT, KERNELS, NUM_CATEGORIES, ExpoNetConfig,
                                          resize_index)
from activenav.errors import CheckpointError
from activenav.io.checkpoint import read_checkpoint as read_versioned
from activenav.io.checkpoint import write_checkpoint
from activenav.recurrent import recurrent_steps


def map_encoder_layers(c: ExpoNetConfig) -> tuple[nn.Sequential, nn.Sequential]:
    """EXPO's map encoder (module docstring): its convolutions on the one-hot cells, and its FC."""
    layers, size, ch = [], c.resized, NUM_CATEGORIES
    for kernel, stride, out in zip(KERNELS, c.conv_strides, c.conv_channels):
        layers += [nn.Conv2d(ch, out, kernel, stride), nn.ReLU(inplace=True)]
        size, ch = (size - kernel) // stride + 1, out
    return nn.Sequential(*layers), nn.Sequential(nn.Flatten(), nn.Linear(ch * size * size, c.map_features),
                                                 nn.ReLU(inplace=True))


def one_hot_cells(crop: torch.Tensor, c: ExpoNetConfig, index: torch.Tensor) -> torch.Tensor:
    """`ExpoNet.one_hot_cells` of config `c`, `index` its `resize_index`."""
    small = crop
    if crop.shape[-1] != c.resized:
        small = crop.index_select(2, index).index_select(3, index)
    goal = small[:, c.goal_channel] > 0
    obstacle = (small[:, c.obstacle_channel] > 0) & ~goal
    explored = (small[:, c.explored_channel] > 0) & ~(goal | obstacle)
    unexplored = ~(goal | obstacle | explored)
    return torch.stack([unexplored, explored, obstacle, goal], dim=-1).float().permute(0, 3, 1, 2)


class ExpoNet(nn.Module):
    def __init__(self, config: ExpoNetConfig = ExpoNetConfig()):
        super().__init__()
        self.config = config
        c = config
        self.register_buffer("resize_index", torch.from_numpy(resize_index(c)), persistent=False)
        self.convs, self.map_fc = map_encoder_layers(c)
        self.heading_embed = nn.Embedding(c.num_heading_bins, c.heading_embedding)
        self.nav_embed = nn.Embedding(c.num_nav_actions, c.nav_embedding)
        self.gru = nn.GRUCell(c.map_features + c.heading_embedding + c.nav_embedding, c.hidden)
        self.actor = nn.Linear(c.hidden, c.num_actions)
        self.critic = nn.Linear(c.hidden, 1)
        for name, p in self.gru.named_parameters():
            if "bias" in name:
                nn.init.zeros_(p)
            else:
                nn.init.orthogonal_(p)
        nn.init.orthogonal_(self.actor.weight, gain=0.01)
        nn.init.zeros_(self.actor.bias)
        nn.init.orthogonal_(self.critic.weight, gain=1.0)
        nn.init.zeros_(self.critic.bias)

    def one_hot_cells(self, crop: torch.Tensor) -> torch.Tensor:
        """(B, C, S, S) uint8 crop -> (B, 4, resized, resized) float32 one-hot cell categories
        (0 unexplored, 1 explored free, 2 obstacle, 3 goal object; goal > obstacle > free).

        S is crop_size (resized here by nearest neighbour) or already `resized` (a crop sampled at
        the same cells beforehand, as the training env does: activenav.learn.camera_env). The four
        planes are stacked last and viewed channels-first: the memory layout (strides) the
        convolutions have always run on, which fixes their floating-point results."""
        return one_hot_cells(crop, self.config, self.resize_index)

    def encode(self, crop: torch.Tensor, heading_bin: torch.Tensor, nav_action: torch.Tensor) -> torch.Tensor:
        """Per-step features (B, 320) from a batch of observations (B, ...)."""
        cells = self.one_hot_cells(crop)
        map_feat = self.map_fc(self.convs(cells))
        return torch.cat([map_feat, self.heading_embed(heading_bin), self.nav_embed(nav_action)], dim=1)

    def initial_state(self, num_envs: int) -> torch.Tensor:
        return torch.zeros(num_envs, self.config.hidden)

    def forward(
        self,
        crop: torch.Tensor,
        heading_bin: torch.Tensor,
        nav_action: torch.Tensor,
        hidden: torch.Tensor,
        masks: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Run T steps for N environments.

        crop (T, N, C, S, S) uint8; heading_bin, nav_action (T, N) int64; hidden (N, H);
        masks (T, N) float, 0 where step t starts a new episode. Returns logits (T, N, 3),
        values (T, N) and the hidden state after the last step (N, H).
        """
        t_len, n = masks.shape
        feats = self.encode(crop.reshape(t_len * n, *crop.shape[2:]), heading_bin.reshape(-1), nav_action.reshape(-1))
        feats = feats.reshape(t_len, n, -1)
        out, hidden = recurrent_steps(self.gru, feats, hidden, masks, self.training)
        return self.actor(out), self.critic(out).squeeze(-1), hidden

    def forward_obs(self, obs: dict[str, torch.Tensor], hidden: torch.Tensor, masks: torch.Tensor):
        """`forward` on the camera-training env's observation dict (learn.ppo.RecurrentPolicy)."""
        return self(obs["crop"], obs["heuristic_bin"], obs["nav_action"], hidden, masks)


def save_expo_checkpoint(path: str | Path, net: ExpoNet, **extra) -> None:
    """Write {format, net_config, model, **extra} atomically (activenav.io.checkpoint)."""
    write_checkpoint(path, CHECKPOINT_FORMAT, {"net_config": asdict(net.config), "model": net.state_dict(), **extra})


def read_checkpoint(path: str | Path) -> dict:
    """The payload of an EXPO checkpoint (tensors and plain Python values only), or CheckpointError."""
    return read_versioned(path, CHECKPOINT_FORMAT, "an EXPO")


def load_expo_net(path: str | Path) -> ExpoNet:
    """The network stored in a checkpoint written by save_expo_checkpoint (or the PPO trainer)."""
    payload = read_checkpoint(path)
    net = ExpoNet(ExpoNetConfig.from_dict(payload.get("net_config"), path))
    try:
        net.load_state_dict(payload["model"])
    except (KeyError, TypeError, RuntimeError) as err:
        problem = str(err).splitlines()[0][:200]
        raise CheckpointError(path, f"model does not match the EXPO network: {problem}") from None
    net.eval()
    return net


def count_parameters(net: nn.Module) -> int:
    return sum(p.numel() for p in net.parameters())

