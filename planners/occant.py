"""OccAnt-style occupancy anticipation: a small UNet that completes one egocentric local window.

Input: the (obstacle, explored) channels of a heading-up local map as `mapping.Projector` makes it
(size x size cells, camera at the middle of the bottom edge); any nonzero cell counts as set.
Output: per cell two logits, P(occupied) and P(explored) (explored = part of the building: free
floor or obstacle), for the whole window, including cells depth has not seen.

Architecture (chosen for about 2 ms per window on one CPU core; see benchmarks/bench_occant.py):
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
"""

import math
from dataclasses import asdict, dataclass, fields

import cv2
import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from mapping.cells import EMPTY, EXPLORED, MARKED, OBSTACLE
from mapping.geometry import DEFAULT_MAP

CHECKPOINT_FORMAT = "activenav-occant-v1"
"""`format` entry of a model checkpoint (`occant_payload`)."""
IN_CHANNELS = 2
"""Input channels: (obstacle, explored) of the depth projection, in mapping.cells order."""
OUT_CHANNELS = 2
"""Output logits: (occupied, explored)."""
_SHUFFLE = 2
"""Pixel-unshuffle factor at the input (and pixel-shuffle at the output)."""
_LEVELS = 3
"""UNet levels (two poolings): the padded side must divide by _SHUFFLE * 2 ** (_LEVELS - 1)."""


@dataclass(frozen=True)
class OccAntConfig:
    size_cells: int = DEFAULT_MAP.local_cells
    """Side of the local window (mapping.LocalMapSpec.size_cells)."""
    resolution_m: float = DEFAULT_MAP.resolution_m
    """Cell side of the window (mapping.LocalMapSpec.resolution_m)."""
    widths: tuple[int, int, int] = (12, 24, 48)
    """Feature channels of the three UNet levels (32x32, 16x16, 8x8 for a 61-cell window)."""
    inferable_radius_m: float = 1.2
    """Anticipation is claimed (and trained) only within this distance of a cell depth explored."""
    occupied_threshold: float = 0.5
    """P(occupied) at or above this marks an anticipated obstacle."""
    explored_threshold: float = 0.5
    """P(explored) at or above this marks an anticipated explored cell."""

    def __post_init__(self):
        if len(self.widths) != _LEVELS or min(self.widths) < 1:
            raise ValueError(f"widths {self.widths}: expected {_LEVELS} positive channel counts")
        if self.size_cells < 1 or self.resolution_m <= 0 or self.inferable_radius_m < 0:
            raise ValueError(f"size_cells {self.size_cells}, resolution_m {self.resolution_m}, inferable_radius_m "
                             f"{self.inferable_radius_m}: must be positive")
        for name in ("occupied_threshold", "explored_threshold"):
            if not 0.0 < getattr(self, name) <= 1.0:
                raise ValueError(f"{name} {getattr(self, name)}: must lie in (0, 1]")


def _conv(cin: int, cout: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, padding=1), nn.ReLU(inplace=True))


def inferable_mask(explored: np.ndarray, radius_m: float, resolution_m: float) -> np.ndarray:
    """bool (n, n): cells within radius_m (Euclidean, cell centres) of a nonzero cell of `explored`."""
    seen = np.asarray(explored) != 0
    if not seen.any():
        return np.zeros(seen.shape, dtype=bool)
    dist = cv2.distanceTransform((~seen).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return dist * resolution_m <= radius_m + 1e-6


class OccAntModel(nn.Module):
    """The anticipation UNet (module docstring); forward takes float (B, 2, n, n) in {0, 1}."""

    def __init__(self, config: OccAntConfig = OccAntConfig()):
        super().__init__()
        self.config = config
        self.checkpoint_meta: dict = {}
        """The `meta` dict of the checkpoint the model was loaded from (training summary)."""
        a, b, c = config.widths
        step = _SHUFFLE * 2 ** (_LEVELS - 1)
        padded = math.ceil(config.size_cells / step) * step
        self._pad_lo = (padded - config.size_cells) // 2
        self._pad_hi = padded - config.size_cells - self._pad_lo
        self.enc1 = _conv(IN_CHANNELS * _SHUFFLE ** 2, a)
        self.enc2 = nn.Sequential(_conv(a, b), _conv(b, b))
        self.enc3 = nn.Sequential(_conv(b, c), _conv(c, c))
        self.up2 = nn.ConvTranspose2d(c, b, 2, stride=2)
        self.dec2 = _conv(2 * b, b)
        self.up1 = nn.ConvTranspose2d(b, a, 2, stride=2)
        self.dec1 = _conv(2 * a, a)
        self.head = nn.Conv2d(a, OUT_CHANNELS * _SHUFFLE ** 2, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Logits (B, 2, n, n) of (occupied, explored) for input (B, 2, n, n)."""
        n, lo, hi = self.config.size_cells, self._pad_lo, self._pad_hi
        x = F.pixel_unshuffle(F.pad(x, (lo, hi, lo, hi)), _SHUFFLE)
        e1 = self.enc1(x)
        e2 = self.enc2(F.max_pool2d(e1, 2))
        e3 = self.enc3(F.max_pool2d(e2, 2))
        d2 = self.dec2(torch.cat([self.up2(e3), e2], dim=1))
        d1 = self.dec1(torch.cat([self.up1(d2), e1], dim=1))
        out = F.pixel_shuffle(self.head(d1), _SHUFFLE)
        return out[..., lo:lo + n, lo:lo + n]

    def to_input(self, local_maps: np.ndarray) -> torch.Tensor:
        """Float tensor (B, 2, n, n) in {0, 1} from uint8/bool (2, n, n) or (B, 2, n, n) windows."""
        arr = np.asarray(local_maps)
        n = self.config.size_cells
        if arr.ndim not in (3, 4) or arr.shape[-3:] != (IN_CHANNELS, n, n):
            raise ValueError(f"local maps: shape {arr.shape}, expected (2, {n}, {n}) or (B, 2, {n}, {n}) "
                             "(obstacle, explored)")
        return torch.from_numpy((arr.reshape(-1, IN_CHANNELS, n, n) != 0).astype(np.float32))

    @torch.inference_mode()
    def probabilities(self, local_maps: np.ndarray) -> np.ndarray:
        """float32 (B, 2, n, n) (or (2, n, n) for one window): P(occupied), P(explored)."""
        was_training = self.training
        self.eval()
        prob = torch.sigmoid(self(self.to_input(local_maps))).numpy()
        self.train(was_training)
        return prob if np.ndim(local_maps) == 4 else prob[0]

    def anticipate(self, local_maps: np.ndarray, occupied_threshold: float | None = None) -> np.ndarray:
        """uint8 window(s) like the input: observed cells kept, anticipated cells added (module docstring);
        `occupied_threshold` overrides the config's for this call."""
        return self.threshold(local_maps, self.probabilities(local_maps), occupied_threshold)

    def threshold(self, local_maps: np.ndarray, prob: np.ndarray, occupied_threshold: float | None = None) -> np.ndarray:
        """`anticipate` given the probabilities (same leading shape) the network gave for local_maps."""
        single = prob.ndim == 3
        arr = np.asarray(local_maps)[None] if single else np.asarray(local_maps)
        prob = prob[None] if single else prob
        out = np.zeros(arr.shape, dtype=np.uint8)
        cfg = self.config
        for i in range(arr.shape[0]):
            seen_obstacle = arr[i, OBSTACLE] != 0
            seen = (arr[i, EXPLORED] != 0) | seen_obstacle
            region = inferable_mask(seen, cfg.inferable_radius_m, cfg.resolution_m)
            confidence = np.maximum(np.rint(prob[i] * MARKED), 1).astype(np.uint8)
            occupied = region & ~seen & (prob[i, 0] >= (occupied_threshold or cfg.occupied_threshold))
            explored = region & (prob[i, 1] >= cfg.explored_threshold)
            out[i, OBSTACLE] = np.where(occupied, confidence[0], EMPTY)
            out[i, OBSTACLE][seen_obstacle] = MARKED
            out[i, EXPLORED] = np.where(explored, confidence[1], EMPTY)
            np.maximum(out[i, EXPLORED], out[i, OBSTACLE], out=out[i, EXPLORED])
            out[i, EXPLORED][seen] = MARKED
        return out[0] if single else out


def occant_payload(model: OccAntModel, meta: dict | None = None) -> dict:
    """What a model checkpoint holds besides its format (written by activenav.io.checkpoint):
    {config, state_dict, meta}."""
    return {"config": asdict(model.config), "state_dict": model.state_dict(), "meta": dict(meta or {})}


def occant_from_payload(payload: dict) -> OccAntModel:
    """The model of an `occant_payload`, in eval mode; ValueError ("checkpoint does not match the
    OccAnt model: ...") for a payload of another or a corrupt model."""
    try:
        raw = dict(payload["config"])
        known = {f.name for f in fields(OccAntConfig)}
        if set(raw) != known:
            raise KeyError(f"config keys {sorted(raw)} != {sorted(known)}")
        raw["widths"] = tuple(raw["widths"])
        model = OccAntModel(OccAntConfig(**raw))
        model.load_state_dict(payload["state_dict"])
        bad = [name for name, t in model.state_dict().items() if t.is_floating_point() and not torch.isfinite(t).all()]
        if bad:
            raise ValueError(f"{bad[0]} holds NaN or infinite values")
    except (KeyError, TypeError, ValueError, RuntimeError) as err:
        problem = str(err).splitlines()[0][:200]
        raise ValueError(f"checkpoint does not match the OccAnt model: {problem}") from None
    model.checkpoint_meta = dict(payload.get("meta", {}))
    return model.eval()
