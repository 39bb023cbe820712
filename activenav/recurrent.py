"""The GRU of the recurrent policies (EXPO, the end-to-end agents) over a rollout's sequences.

A policy holds one `nn.GRUCell`; one step (episodes, rollout collection) runs the cell, and a
sequence of T steps of N envs (the PPO update) runs torch's GRU sequence kernel on the cell's own
weights over the stretches between episode starts (`gru_segments`), so a checkpoint keeps one
layout. Equal to T cell steps up to float rounding, and much cheaper to differentiate.
"""

from __future__ import annotations

import torch
from torch import nn


def gru_segments(gru: nn.GRUCell, feats: torch.Tensor, hidden: torch.Tensor, masks: torch.Tensor, training: bool):
    """(T, N, F) features, hidden (N, H), masks (T, N) (0 where a step starts an episode: the state
    is reset before it) -> (out (T, N, H), hidden after the last step): one sequence-kernel call
    per stretch of steps in which no env starts an episode."""
    t_len = masks.shape[0]
    starts = [0, *((masks[1:] == 0).any(dim=1).nonzero()[:, 0] + 1).tolist(), t_len]
    weights = [gru.weight_ih, gru.weight_hh, gru.bias_ih, gru.bias_hh]
    h, outs = hidden.unsqueeze(0), []
    for start, stop in zip(starts[:-1], starts[1:]):
        h0 = h * masks[start].view(1, -1, 1)
        out, h = torch._VF.gru(feats[start:stop], h0, weights, True, 1, 0.0, training, False, False)
        outs.append(out)
    return torch.cat(outs), h[0]


def recurrent_steps(gru: nn.GRUCell, feats: torch.Tensor, hidden: torch.Tensor, masks: torch.Tensor, training: bool):
    """The GRU over (T, N, F) features: the cell for one step, `gru_segments` for a sequence."""
    if feats.shape[0] == 1:
        hidden = gru(feats[0], hidden * masks[0].unsqueeze(1))
        return hidden.unsqueeze(0), hidden
    return gru_segments(gru, feats, hidden, masks, training)
