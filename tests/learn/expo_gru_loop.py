"""Reference for the update-equivalence tests and the PPO benchmark: `ExpoNet.forward` as it was
before the speed work (commit de212a4): the crop's categories one-hot encoded through int64
category indices, and one GRU-cell call per step.

Not part of the package: one step of the network must equal this bit for bit and a sequence (the
PPO update) within float tolerance (tests/learn/test_update_equivalence.py); benchmarks/bench_ppo.py
times its update as the reference of the new one.
"""

import torch
from torch import nn

from activenav.camera.expo import NUM_CATEGORIES, ExpoNet, ExpoNetConfig


class GRUCellLoopExpoNet(ExpoNet):
    """ExpoNet with the old encoder input, out-of-place ReLUs, and the GRU cell looped over the T steps."""

    def __init__(self, config: ExpoNetConfig = ExpoNetConfig()):
        super().__init__(config)
        for m in self.modules():
            if isinstance(m, nn.ReLU):
                m.inplace = False

    def encode(self, crop, heading_bin, nav_action):
        c = self.config
        small = crop
        if crop.shape[-1] != c.resized:
            small = crop.index_select(2, self.resize_index).index_select(3, self.resize_index)
        cat = (small[:, c.explored_channel] > 0).long()
        cat = torch.where(small[:, c.obstacle_channel] > 0, 2, cat)
        cat = torch.where(small[:, c.goal_channel] > 0, 3, cat)
        cells = nn.functional.one_hot(cat, NUM_CATEGORIES).permute(0, 3, 1, 2).float()
        map_feat = self.map_fc(self.convs(cells))
        return torch.cat([map_feat, self.heading_embed(heading_bin), self.nav_embed(nav_action)], dim=1)

    def forward(self, crop, heading_bin, nav_action, hidden, masks):
        t_len, n = masks.shape
        feats = self.encode(crop.reshape(t_len * n, *crop.shape[2:]), heading_bin.reshape(-1), nav_action.reshape(-1))
        feats = feats.reshape(t_len, n, -1)
        outs = []
        for t in range(t_len):
            hidden = self.gru(feats[t], hidden * masks[t].unsqueeze(1))
            outs.append(hidden)
        out = torch.stack(outs)
        return self.actor(out), self.critic(out).squeeze(-1), hidden
