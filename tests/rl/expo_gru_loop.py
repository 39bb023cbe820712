"""Reference for the PPO update's equivalence test and benchmark: `ExpoNet.forward` as it was
before the GRU ran over episode segments (commit de212a4), one GRU-cell call per step.

Not part of the package: the update must match this within float tolerance (tests/rl/test_ppo.py),
and benchmarks/bench_ppo.py times it as the reference of the new update.
"""

import torch

from activenav.camera.expo import ExpoNet


class GRUCellLoopExpoNet(ExpoNet):
    """ExpoNet whose forward loops the GRU cell over the T steps (the old update path)."""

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
