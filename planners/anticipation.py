"""The OccAnt-style anticipation model without torch: its configuration, the rules that turn its
probabilities into map cells, and its forward pass in numpy for episodes.

`planners.occant.OccAntModel` (torch) is the network the trainer fits; it is documented there.
In an episode one window per frame goes through it, where torch's per-call overhead is half the
cost (1.4 ms per window, against 0.8 ms for the same layers as matrix products) and importing
torch adds ~230 MB to each evaluation process. `AnticipationNet` computes the same function
from the model's weights: channels first, each 3x3 convolution one matrix product of the weights
(cout, cin * 9) with the window's "wide" patch matrix (the padded input flattened, so that each
of the nine kernel offsets is one contiguous slice of it; the two padding columns of every output
row are dropped), max-pooling as the maximum of four strided views, each 2x2 transposed
convolution (stride 2) one matrix product whose rows are the four output phases. Its
probabilities agree with the torch model's to float32 rounding (~1e-6, tests/planners/
test_anticipation.py); a threshold (0.9 in planning) lies between two of them only by chance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Protocol

import cv2
import numpy as np

from mapping.cells import EMPTY, EXPLORED, MARKED, OBSTACLE
from mapping.geometry import DEFAULT_MAP

CHECKPOINT_FORMAT = "activenav-occant-v1"
"""`format` entry of a model checkpoint (`planners.occant.occant_payload`)."""
IN_CHANNELS = 2
"""Input channels: (obstacle, explored) of the depth projection, in mapping.cells order."""
OUT_CHANNELS = 2
"""Output logits: (occupied, explored)."""
SHUFFLE = 2
"""Pixel-unshuffle factor at the input (and pixel-shuffle at the output)."""
LEVELS = 3
"""UNet levels (two poolings): the padded side must divide by SHUFFLE * 2 ** (LEVELS - 1)."""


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
        if len(self.widths) != LEVELS or min(self.widths) < 1:
            raise ValueError(f"widths {self.widths}: expected {LEVELS} positive channel counts")
        if self.size_cells < 1 or self.resolution_m <= 0 or self.inferable_radius_m < 0:
            raise ValueError(f"size_cells {self.size_cells}, resolution_m {self.resolution_m}, inferable_radius_m "
                             f"{self.inferable_radius_m}: must be positive")
        for name in ("occupied_threshold", "explored_threshold"):
            if not 0.0 < getattr(self, name) <= 1.0:
                raise ValueError(f"{name} {getattr(self, name)}: must lie in (0, 1]")

    @classmethod
    def from_dict(cls, raw) -> "OccAntConfig":
        """The config a checkpoint stores; KeyError / TypeError / ValueError when it is not one."""
        raw = dict(raw)
        known = {f.name for f in fields(cls)}
        if set(raw) != known:
            raise KeyError(f"config keys {sorted(raw)} != {sorted(known)}")
        raw["widths"] = tuple(raw["widths"])
        return cls(**raw)

    def padding(self) -> tuple[int, int]:
        """Cells added (before, after) on each side so the window divides by the UNet's steps."""
        step = SHUFFLE * 2 ** (LEVELS - 1)
        padded = math.ceil(self.size_cells / step) * step
        lo = (padded - self.size_cells) // 2
        return lo, padded - self.size_cells - lo


class Anticipator(Protocol):
    """What the OccAnt explorer needs of a model: its config and `anticipate`."""

    config: OccAntConfig

    def anticipate(self, local_maps: np.ndarray, occupied_threshold: float | None = None) -> np.ndarray: ...


def check_windows(config: OccAntConfig, local_maps) -> np.ndarray:
    """local_maps as an array (B, 2, n, n); ValueError naming the shape when it is not (2, n, n) or (B, 2, n, n)."""
    arr = np.asarray(local_maps)
    n = config.size_cells
    if arr.ndim not in (3, 4) or arr.shape[-3:] != (IN_CHANNELS, n, n):
        raise ValueError(f"local maps: shape {arr.shape}, expected (2, {n}, {n}) or (B, 2, {n}, {n}) "
                         "(obstacle, explored)")
    return arr.reshape(-1, IN_CHANNELS, n, n)


def inferable_mask(explored: np.ndarray, radius_m: float, resolution_m: float) -> np.ndarray:
    """bool (n, n): cells within radius_m (Euclidean, cell centres) of a nonzero cell of `explored`."""
    seen = np.asarray(explored) != 0
    if not seen.any():
        return np.zeros(seen.shape, dtype=bool)
    dist = cv2.distanceTransform((~seen).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return dist * resolution_m <= radius_m + 1e-6


def anticipation_window(config: OccAntConfig, local_maps: np.ndarray, prob: np.ndarray,
                        occupied_threshold: float | None = None) -> np.ndarray:
    """uint8 window(s) like local_maps, given the model's probabilities for them (same leading
    shape), in the `mapping.cells` encoding: inside the inferable region, a cell predicted set
    holds max(1, round(p * 255)); depth's cells are kept MARKED and win (seen free floor never
    becomes an obstacle, every obstacle is explored); everything else EMPTY.
    `occupied_threshold` overrides the config's."""
    single = prob.ndim == 3
    arr = np.asarray(local_maps)[None] if single else np.asarray(local_maps)
    prob = prob[None] if single else prob
    out = np.zeros(arr.shape, dtype=np.uint8)
    occupied_at = occupied_threshold or config.occupied_threshold
    for i in range(arr.shape[0]):
        seen_obstacle = arr[i, OBSTACLE] != 0
        seen = (arr[i, EXPLORED] != 0) | seen_obstacle
        region = inferable_mask(seen, config.inferable_radius_m, config.resolution_m)
        confidence = np.maximum(np.rint(prob[i] * MARKED), 1).astype(np.uint8)
        occupied = region & ~seen & (prob[i, 0] >= occupied_at)
        explored = region & (prob[i, 1] >= config.explored_threshold)
        out[i, OBSTACLE] = np.where(occupied, confidence[0], EMPTY)
        out[i, OBSTACLE][seen_obstacle] = MARKED
        out[i, EXPLORED] = np.where(explored, confidence[1], EMPTY)
        np.maximum(out[i, EXPLORED], out[i, OBSTACLE], out=out[i, EXPLORED])
        out[i, EXPLORED][seen] = MARKED
    return out[0] if single else out


_CONVS = ("enc1.0", "enc2.0.0", "enc2.1.0", "enc3.0.0", "enc3.1.0", "dec2.0", "dec1.0")
"""The 3x3 convolutions of the UNet's state dict, in the order of the forward pass."""
_CONV_LEVELS = (0, 1, 1, 2, 2, 1, 0)
"""The UNet level each of _CONVS works at (its side: the first level's halved this many times)."""


def expected_shapes(config: OccAntConfig) -> dict[str, tuple[int, ...]]:
    """Name -> shape of every weight of the model's state dict (planners.occant.OccAntModel)."""
    a, b, c = config.widths
    convs = dict(zip(_CONVS, ((IN_CHANNELS * SHUFFLE ** 2, a), (a, b), (b, b), (b, c), (c, c), (2 * b, b), (2 * a, a))))
    shapes = {}
    for name, (cin, cout) in convs.items():
        shapes[f"{name}.weight"], shapes[f"{name}.bias"] = (cout, cin, 3, 3), (cout,)
    for name, cin, cout in (("up2", c, b), ("up1", b, a)):
        shapes[f"{name}.weight"], shapes[f"{name}.bias"] = (cin, cout, 2, 2), (cout,)
    shapes["head.weight"], shapes["head.bias"] = (OUT_CHANNELS * SHUFFLE ** 2, a, 1, 1), (OUT_CHANNELS * SHUFFLE ** 2,)
    return shapes


class AnticipationNet:
    """The anticipation UNet's forward pass in numpy, one window at a time (module docstring)."""

    def __init__(self, config: OccAntConfig, weights: dict[str, np.ndarray]):
        """weights: the model's state dict as arrays; ValueError naming the first weight that is
        missing, misshapen or not finite."""
        self.config = config
        w = {}
        for key, shape in expected_shapes(config).items():
            array = weights.get(key)
            if not isinstance(array, np.ndarray) or array.shape != shape:
                got = array.shape if isinstance(array, np.ndarray) else None
                raise ValueError(f"{key} is {got}, {shape} expected")
            if not np.all(np.isfinite(array)):
                raise ValueError(f"{key} holds NaN or infinite values")
            w[key] = np.asarray(array, dtype=np.float32)
        self._lo, hi = config.padding()
        self._side = (config.size_cells + self._lo + hi) // SHUFFLE  # side of the first UNet level
        self._convs, self._buffers = {}, {}
        for name, level in zip(_CONVS, _CONV_LEVELS):
            weight = w[f"{name}.weight"]
            self._convs[name] = np.ascontiguousarray(weight.reshape(len(weight), -1)), w[f"{name}.bias"][:, None]
            # The convolution's zero-bordered input, reused: only its interior is written.
            self._buffers[name] = _padded(weight.shape[1], self._side >> level)
        self._ups = {}
        for name in ("up2", "up1"):
            weight = w[f"{name}.weight"]  # (cin, cout, 2, 2) -> rows (cout, dy, dx): output (2y + dy, 2x + dx)
            self._ups[name] = (np.ascontiguousarray(weight.transpose(1, 2, 3, 0).reshape(-1, weight.shape[0])),
                               np.repeat(w[f"{name}.bias"], SHUFFLE ** 2)[:, None])
        self._head = np.ascontiguousarray(w["head.weight"][:, :, 0, 0]), w["head.bias"][:, None]

    def _conv(self, name: str, side: int) -> np.ndarray:
        """ReLU(3x3 convolution, padding 1) of the interior of the layer's buffer: (cout, side, side)."""
        mat, bias = self._convs[name]
        buf = self._buffers[name]
        row = side + 2
        length = side * row
        cs, es = buf.strides
        cols = np.lib.stride_tricks.as_strided(buf, (buf.shape[0], 3, 3, length), (cs, row * es, es, es))
        out = mat @ cols.reshape(-1, length)
        out += bias
        np.maximum(out, 0.0, out=out)
        return out.reshape(-1, side, row)[:, :, :side]

    def _up(self, name: str, x: np.ndarray) -> np.ndarray:
        mat, bias = self._ups[name]
        c, h, w = x.shape
        out = mat @ x.reshape(c, h * w) + bias
        return out.reshape(-1, SHUFFLE, SHUFFLE, h, w).transpose(0, 3, 1, 4, 2).reshape(-1, SHUFFLE * h, SHUFFLE * w)

    def _logits(self, window: np.ndarray) -> np.ndarray:
        n, lo, s = self.config.size_cells, self._lo, self._side
        a, b, _ = self.config.widths
        full = np.zeros((IN_CHANNELS, s * SHUFFLE, s * SHUFFLE), dtype=np.float32)
        full[:, lo:lo + n, lo:lo + n] = window != 0
        # pixel_unshuffle: channel c * 4 + dy * 2 + dx holds input c at (2y + dy, 2x + dx)
        x = full.reshape(IN_CHANNELS, s, SHUFFLE, s, SHUFFLE).transpose(0, 2, 4, 1, 3).reshape(-1, s, s)
        _interior(self._buffers["enc1.0"], s)[...] = x
        e1 = self._conv("enc1.0", s)
        _interior(self._buffers["enc2.0.0"], s // 2)[...] = _pool(e1)
        _interior(self._buffers["enc2.1.0"], s // 2)[...] = self._conv("enc2.0.0", s // 2)
        e2 = self._conv("enc2.1.0", s // 2)
        _interior(self._buffers["enc3.0.0"], s // 4)[...] = _pool(e2)
        _interior(self._buffers["enc3.1.0"], s // 4)[...] = self._conv("enc3.0.0", s // 4)
        e3 = self._conv("enc3.1.0", s // 4)
        dec2 = _interior(self._buffers["dec2.0"], s // 2)
        dec2[:b], dec2[b:] = self._up("up2", e3), e2
        d2 = self._conv("dec2.0", s // 2)
        dec1 = _interior(self._buffers["dec1.0"], s)
        dec1[:a], dec1[a:] = self._up("up1", d2), e1
        d1 = self._conv("dec1.0", s)
        head, bias = self._head
        out = head @ np.ascontiguousarray(d1).reshape(a, -1) + bias
        # pixel_shuffle back: output channel c at (2y + dy, 2x + dx) from head channel c * 4 + dy * 2 + dx
        out = out.reshape(OUT_CHANNELS, SHUFFLE, SHUFFLE, s, s).transpose(0, 3, 1, 4, 2)
        return out.reshape(OUT_CHANNELS, s * SHUFFLE, s * SHUFFLE)[:, lo:lo + n, lo:lo + n]

    def probabilities(self, local_maps: np.ndarray) -> np.ndarray:
        """float32 (B, 2, n, n) (or (2, n, n) for one window): P(occupied), P(explored)."""
        windows = check_windows(self.config, local_maps)
        prob = np.stack([1.0 / (1.0 + np.exp(-self._logits(w))) for w in windows]).astype(np.float32)
        return prob if np.ndim(local_maps) == 4 else prob[0]

    def anticipate(self, local_maps: np.ndarray, occupied_threshold: float | None = None) -> np.ndarray:
        """`anticipation_window` of the network's probabilities for local_maps."""
        return anticipation_window(self.config, local_maps, self.probabilities(local_maps), occupied_threshold)


def anticipation_from_payload(payload: dict) -> AnticipationNet:
    """The numpy network of a model checkpoint's payload (`planners.occant.occant_payload`, its
    tensors read as arrays); ValueError ("checkpoint does not match the OccAnt model: ...") for a
    payload of another or a corrupt model."""
    try:
        state = payload["state_dict"]
        if not isinstance(state, dict):
            raise TypeError("state_dict is not a dict")
        return AnticipationNet(OccAntConfig.from_dict(payload["config"]), state)
    except (KeyError, TypeError, ValueError) as err:
        raise ValueError(f"checkpoint does not match the OccAnt model: {str(err).splitlines()[0][:200]}") from None


def _padded(channels: int, side: int) -> np.ndarray:
    """A zero buffer (channels, (side + 2) ** 2 + 2): a zero-padded side x side image flattened,
    with two spare cells so the last kernel offset's slice of the wide patch matrix fits."""
    return np.zeros((channels, (side + 2) ** 2 + 2), dtype=np.float32)


def _interior(buf: np.ndarray, side: int) -> np.ndarray:
    """The (channels, side, side) view of a `_padded` buffer's image inside its zero border."""
    return buf[:, :(side + 2) ** 2].reshape(len(buf), side + 2, side + 2)[:, 1:side + 1, 1:side + 1]


def _pool(x: np.ndarray) -> np.ndarray:
    """2x2 max-pooling, stride 2, of (C, H, W) with even H, W."""
    return np.maximum(np.maximum(x[:, 0::2, 0::2], x[:, 0::2, 1::2]), np.maximum(x[:, 1::2, 0::2], x[:, 1::2, 1::2]))
