"""OccAnt-style occupancy anticipation: a small UNet that completes one egocentric local window.

Input: the (obstacle, explored) channels of a heading-up local map as `mapping.Projector` makes it
(size x size cells, camera at the middle of the bottom edge); any nonzero cell counts as set.
Output: per cell two logits, P(occupied) and P(explored) (explored = part of the building: free
floor or obstacle), for the whole window, including cells depth has not seen.

Architecture (chosen for about 2 ms per window on one CPU core in torch, 0.9 ms in numpy; see
benchmarks/bench_occant.py):
pad the window to a multiple of 8, pixel-unshuffle by 2 (2 x 64 x 64 -> 8 x 32 x 32), a 3-level
UNet (3x3 conv + ReLU; max-pool down, 2x2 transposed conv up, skip connections), a 1x1 conv to
8 channels and pixel-shuffle back to 2 x 64 x 64, cropped to the window.

Inferable region: anticipation is only claimed within `inferable_radius_m` of a cell depth saw
(explored by the projection). The trainer masks its loss to the same region (activenav.learn.occant_data),
so outside it the network was never taught anything and `anticipate` writes nothing there.

`anticipate` returns a uint8 window (2, size, size) in the `mapping.cells` encoding, ready for
`Mapper.register_local(window, pose, channels=(OBSTACLE, EXPLORED))`: a cell predicted set holds
max(1, round(p * 255)), a cell depth marked holds MARKED (255), everything else EMPTY (0). So
"nonzero = set" consumers (frontiers, A*) see the thresholded map, and max-pool registration
keeps the most confident value. Depth evidence wins: a cell depth saw as free floor is never turned
into an obstacle, depth obstacles always stay, and every obstacle cell is explored.

This module is the trainer's (torch). The config, those cell rules and the forward pass episodes
run (numpy, the same function without importing torch) are in `planners.anticipation`.
"""

from dataclasses import asdict

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from planners.anticipation import IN_CHANNELS, OUT_CHANNELS, SHUFFLE, OccAntConfig, anticipation_window, check_windows


def _conv(cin: int, cout: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, padding=1), nn.ReLU(inplace=True))


class OccAntModel(nn.Module):
    """The anticipation UNet (module docstring); forward takes float (B, 2, n, n) in {0, 1}."""

    def __init__(self, config: OccAntConfig = OccAntConfig()):
        super().__init__()
        self.config = config
        self.checkpoint_meta: dict = {}
        """The `meta` dict of the checkpoint the model was loaded from (training summary)."""
        a, b, c = config.widths
        self._pad_lo, self._pad_hi = config.padding()
        self.enc1 = _conv(IN_CHANNELS * SHUFFLE ** 2, a)
        self.enc2 = nn.Sequential(_conv(a, b), _conv(b, b))
        self.enc3 = nn.Sequential(_conv(b, c), _conv(c, c))
        self.up2 = nn.ConvTranspose2d(c, b, 2, stride=2)
        self.dec2 = _conv(2 * b, b)
        self.up1 = nn.ConvTranspose2d(b, a, 2, stride=2)
        self.dec1 = _conv(2 * a, a)
        self.head = nn.Conv2d(a, OUT_CHANNELS * SHUFFLE ** 2, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Logits (B, 2, n, n) of (occupied, explored) for input (B, 2, n, n)."""
        n, lo, hi = self.config.size_cells, self._pad_lo, self._pad_hi
        x = F.pixel_unshuffle(F.pad(x, (lo, hi, lo, hi)), SHUFFLE)
        e1 = self.enc1(x)
        e2 = self.enc2(F.max_pool2d(e1, 2))
        e3 = self.enc3(F.max_pool2d(e2, 2))
        d2 = self.dec2(torch.cat([self.up2(e3), e2], dim=1))
        d1 = self.dec1(torch.cat([self.up1(d2), e1], dim=1))
        out = F.pixel_shuffle(self.head(d1), SHUFFLE)
        return out[..., lo:lo + n, lo:lo + n]

    def to_input(self, local_maps: np.ndarray) -> torch.Tensor:
        """Float tensor (B, 2, n, n) in {0, 1} from uint8/bool (2, n, n) or (B, 2, n, n) windows."""
        return torch.from_numpy((check_windows(self.config, local_maps) != 0).astype(np.float32))

    @torch.inference_mode()
    def probabilities(self, local_maps: np.ndarray) -> np.ndarray:
        """float32 (B, 2, n, n) (or (2, n, n) for one window): P(occupied), P(explored)."""
        was_training = self.training
        self.eval()
        prob = torch.sigmoid(self(self.to_input(local_maps))).numpy()
        self.train(was_training)
        return prob if np.ndim(local_maps) == 4 else prob[0]

    def anticipate(self, local_maps: np.ndarray, occupied_threshold: float | None = None) -> np.ndarray:
        """`planners.anticipation.anticipation_window` of the network's probabilities for local_maps."""
        return anticipation_window(self.config, local_maps, self.probabilities(local_maps), occupied_threshold)


def occant_payload(model: OccAntModel, meta: dict | None = None) -> dict:
    """What a model checkpoint holds besides its format (written by activenav.io.checkpoint):
    {config, state_dict, meta}."""
    return {"config": asdict(model.config), "state_dict": model.state_dict(), "meta": dict(meta or {})}


def occant_from_payload(payload: dict) -> OccAntModel:
    """The model of an `occant_payload`, in eval mode; ValueError ("checkpoint does not match the
    OccAnt model: ...") for a payload of another or a corrupt model."""
    try:
        model = OccAntModel(OccAntConfig.from_dict(payload["config"]))
        model.load_state_dict(payload["state_dict"])
        bad = [name for name, t in model.state_dict().items() if t.is_floating_point() and not torch.isfinite(t).all()]
        if bad:
            raise ValueError(f"{bad[0]} holds NaN or infinite values")
    except (KeyError, TypeError, ValueError, RuntimeError) as err:
        problem = str(err).splitlines()[0][:200]
        raise ValueError(f"checkpoint does not match the OccAnt model: {problem}") from None
    model.checkpoint_meta = dict(payload.get("meta", {}))
    return model.eval()
