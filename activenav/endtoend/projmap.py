"""The learned map of the `multion` agent (MultiON's ProjNeural): image features projected with
depth and pose into an allocentric map of the episode, read back as an egocentric crop.

Per step, a 1 x 1 convolution turns the visual encoder's last feature map (4 x 4 at 64 px) into
`channels` non-negative features, read at a `points` x `points` grid of image pixels: each
pixel takes the features of the encoder cells whose receptive fields are centred nearest it
(bilinear in the centres, 8 px apart 18 px in from the image's edge at 64 px; pixels outside the
centres' span take the edge cells'); each grid point is placed on the floor plane by the
pixel's depth, its ray (`FrameGeometry.left_per_m`, the simulator's camera model
`sim.camera.pixel_ray_slopes`) and the camera's pose; with several fixed views (the 4-camera rig
of Table A) each view's points by its own heading, the camera's plus the view's offset
(`view_yaws_rad`), and a frame is all the views of a step. A frame's points are averaged per cell they fall in
(MultiON max-pools them: the mean's gradient is a gather, several times cheaper on a CPU), and the
map keeps the maximum over frames of each cell's features (MultiON). Pixels without a return (at
or past the depth clip, or at the near clip) project nothing.

The map: `cells` x `cells` cells of `resolution_m`, centred on the body's position at the
episode's first observation, axes those of the world (MultiON: 275 x 275 cells of 0.8 m, 32
features). The network reads a `crop` x `crop` window of it centred on the body, heading up (row
0 ahead, column 0 to the left; MultiON: 51 x 51), sampled bilinearly at the crop cells' centres,
and max-pooled with the current frame's projection placed directly in crop cells; a small CNN
(MultiON's MapCNN: 4 x 4 stride 2, 3 x 3, 2 x 2 convolutions with 32, 64, 32 channels, then an FC
layer with ReLU) encodes it. As in MultiON, gradients reach the projection only through the
current frame: the map of earlier frames is memory, not differentiated (the official update
reuses the maps of the rollout; here the trainer's replay rebuilds it from the rollout's frames
with the network of the moment, as it rebuilds the GRU state).

The map is part of the recurrent state: `initial_state` of the network is the GRU state followed
by the flattened map (zero: nothing seen), and the masks that reset the GRU reset it.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

MAP_KERNELS, MAP_STRIDES, MAP_CHANNELS = (4, 3, 2), (2, 1, 1), (32, 64, 32)
"""The map encoder's convolutions (MultiON's MapCNN)."""

POSE_KEYS = ("x_m", "y_m", "yaw_rad", "camera_yaw_rad")
"""The order of the "pose" observation: body position relative to the episode's first
observation (world axes), the body's and the camera's world headings."""


@dataclass(frozen=True)
class FrameGeometry:
    """What the map needs to know of the camera and the visual encoder's last feature map."""

    left_per_m: tuple[float, ...]
    """Per image column, the leftward offset of its ray per metre of planar depth (square images)."""
    min_depth_m: float
    """Near clip: pixels at it project nothing."""
    max_depth_m: float
    """Far clip and the uint8 depth's full scale: pixels at it project nothing."""
    trunk_cells: int
    """Side of the encoder's feature map."""
    trunk_stride_px: int
    """Pixels between the receptive fields of neighbouring feature-map cells."""
    trunk_field_px: int
    """Side of a feature-map cell's receptive field (cell j sees pixels [stride j, stride j + field))."""


class ProjectedMap(nn.Module):
    """See the module docstring. forward: one sequence's map inputs and the map after it."""

    def __init__(self, in_channels: int, channels: int, cells: int, resolution_m: float, crop: int, points: int,
                 features: int, frame: FrameGeometry, view_yaws_rad: tuple[float, ...] = (0.0,)):
        super().__init__()
        image_px = len(frame.left_per_m)
        if cells % 2 or crop % 2 == 0 or crop > cells or image_px % points:
            raise ValueError(f"a {cells}-cell map with a {crop}-cell crop and {points} points of {image_px} px "
                             "images: the map needs an even side, an odd crop no larger and points dividing the image")
        self.channels, self.cells, self.resolution_m, self.crop, self.points = channels, cells, resolution_m, crop, points
        self.features = nn.Sequential(nn.Conv2d(in_channels, channels, 1), nn.ReLU(inplace=True))
        layers, c_in, size = [], channels, crop
        for kernel, stride, out in zip(MAP_KERNELS, MAP_STRIDES, MAP_CHANNELS):
            layers += [nn.Conv2d(c_in, out, kernel, stride), nn.ReLU(inplace=True)]
            c_in, size = out, (size - kernel) // stride + 1
        if size < 1:
            raise ValueError(f"a map crop of {crop} cells is too small for the map encoder")
        self.encoder = nn.Sequential(*layers, nn.Flatten(), nn.Linear(c_in * size * size, features), nn.ReLU(inplace=True))
        for m in (*self.features, *self.encoder):
            if isinstance(m, (nn.Conv2d, nn.Linear)):
                nn.init.kaiming_normal_(m.weight, nn.init.calculate_gain("relu"))
                nn.init.zeros_(m.bias)
        self.encoder.to(memory_format=torch.channels_last)  # its input is channels-last (forward)
        stride = image_px // points
        px = torch.arange(points) * stride + stride // 2  # the pixel at the centre of each grid cell
        self.register_buffer("pixels", px, persistent=False)
        self.register_buffer("left_per_m", torch.tensor(frame.left_per_m, dtype=torch.float32)[px], persistent=False)
        # the pixels' places among the feature-map cells' receptive-field centres, as grid_sample's [-1, 1]
        cell = (px + 0.5 - frame.trunk_field_px / 2.0) / frame.trunk_stride_px  # cell j's centre at j
        at = cell * (2.0 / max(frame.trunk_cells - 1, 1)) - 1.0
        grid = torch.stack([at[None, :].expand(points, points), at[:, None].expand(points, points)], dim=-1)
        self.register_buffer("trunk_grid", grid[None].float().contiguous(), persistent=False)
        # each view's heading relative to the camera's, (V, 1, 1) to turn its (V, P, P) points
        self.register_buffer("view_yaws_rad", torch.tensor(view_yaws_rad, dtype=torch.float32)[:, None, None],
                             persistent=False)
        self.depth_scale_m = frame.max_depth_m / 255.0  # observation.encode_views' quantisation
        self.min_code = round(frame.min_depth_m / frame.max_depth_m * 255.0)
        m = crop // 2
        ahead = (m - torch.arange(crop, dtype=torch.float32)) * resolution_m
        self.register_buffer("crop_ahead_m", ahead[:, None].expand(crop, crop).clone(), persistent=False)
        self.register_buffer("crop_left_m", ahead[None, :].expand(crop, crop).clone(), persistent=False)

    @property
    def state_size(self) -> int:
        return self.channels * self.cells * self.cells

    def ground_points(self, depth: torch.Tensor):
        """(B, V, P, P) forward and left offsets in metres from its view's camera of the grid points
        of B steps' uint8 depth images (B, V, S, S) of the V views, and whether each has a return."""
        code = depth[:, :, self.pixels][:, :, :, self.pixels]
        valid = (code > self.min_code) & (code < 255)
        ahead = code.float() * self.depth_scale_m
        return ahead, ahead * self.left_per_m, valid

    def frame_features(self, trunk: torch.Tensor) -> torch.Tensor:
        """(B * V * P * P, C) features of the grid points (row-major per image, the images of a step
        in view order) from the visual trunk's (B * V, F, h, w) output."""
        feats = self.features(trunk)
        grid = self.trunk_grid.expand(len(feats), -1, -1, -1)
        at_points = F.grid_sample(feats, grid, mode="bilinear", padding_mode="border", align_corners=True)
        return at_points.permute(0, 2, 3, 1).reshape(-1, self.channels)

    def _world_cells(self, ahead, left, valid, pose):
        """(B, V * P * P) flat map cells of the points (0 where they project nothing) and the validity."""
        x, y = _turned(ahead, left, pose[:, 3, None, None, None] + self.view_yaws_rad)  # each view's heading
        x, y, valid = pose[:, 0, None] + x.flatten(1), pose[:, 1, None] + y.flatten(1), valid.flatten(1)
        half = self.cells // 2
        col = torch.floor(x / self.resolution_m).long() + half
        row = torch.floor(y / self.resolution_m).long() + half
        ok = valid & (col >= 0) & (col < self.cells) & (row >= 0) & (row < self.cells)
        return torch.where(ok, row * self.cells + col, 0), ok

    def _crop_cells(self, ahead, left, valid, pose):
        """(B, V * P * P) flat crop cells of the points (0 where outside) and the validity."""
        # each view's heading on the body's
        fwd, lft = _turned(ahead, left, (pose[:, 3] - pose[:, 2])[:, None, None, None] + self.view_yaws_rad)
        fwd, lft, valid = fwd.flatten(1), lft.flatten(1), valid.flatten(1)
        m = self.crop // 2
        row = torch.floor(m - fwd / self.resolution_m + 0.5).long()
        col = torch.floor(m - lft / self.resolution_m + 0.5).long()
        ok = valid & (row >= 0) & (row < self.crop) & (col >= 0) & (col < self.crop)
        return torch.where(ok, row * self.crop + col, 0), ok

    def _sample_crop(self, maps: torch.Tensor, pose: torch.Tensor) -> torch.Tensor:
        """(B, C, crop, crop) egocentric crops of (B, C, cells, cells) maps at the body poses."""
        x, y = _turned(self.crop_ahead_m, self.crop_left_m, pose[:, 2, None, None])  # the body's heading
        x, y = pose[:, 0, None, None] + x, pose[:, 1, None, None] + y
        scale = 2.0 / (self.resolution_m * self.cells)  # grid_sample's [-1, 1] over the map's width
        grid = torch.stack([x * scale, y * scale], dim=-1)
        return F.grid_sample(maps, grid, mode="bilinear", padding_mode="zeros", align_corners=False)

    def forward(self, trunk: torch.Tensor, depth: torch.Tensor, pose: torch.Tensor, state: torch.Tensor,
                masks: torch.Tensor):
        """T steps of N envs: trunk (T * N * V, F, h, w) visual trunk outputs of the V views, depth
        (T * N, V, S, S) uint8, pose (T * N, 4) (`POSE_KEYS`), state (N, state_size) the map before
        the first step, masks (T, N) -> ((T * N, features) map encodings, (N, state_size) the map
        after the last step).
        The map's layout in the state: (channels, cells, cells) per env, rows along world y."""
        t_len, n = masks.shape
        c, g, k = self.channels, self.cells, self.crop
        points = self.frame_features(trunk)  # (T * N * V * P * P, C)
        with torch.no_grad():
            ahead, left, valid = self.ground_points(depth)
            cells, in_map = self._world_cells(ahead, left, valid, pose)
            crop_cells, in_crop = self._crop_cells(ahead, left, valid, pose)
            rows, in_map = cells.view(t_len, n, -1), in_map.view(t_len, n, -1)
            envs = torch.arange(n)[:, None].expand(n, rows.shape[-1])
            written, poses = points.detach().view(t_len, n, -1, c), pose.view(t_len, n, 4)
            maps = state.reshape(n, c, g * g).clone()
            before = []
            for t in range(t_len):
                maps.mul_(masks[t].view(n, 1, 1))
                before.append(self._sample_crop(maps.view(n, c, g, g), poses[t]))
                sel = in_map[t]
                hit, slot = torch.unique(envs[sel] * (g * g) + rows[t][sel], return_inverse=True)
                pooled, _ = _mean_into(len(hit), slot, written[t][sel])
                env, cell = hit // (g * g), hit % (g * g)
                maps[env, :, cell] = torch.maximum(maps[env, :, cell], pooled)
            before = torch.cat(before).contiguous(memory_format=torch.channels_last)
            frame_rows = (crop_cells + torch.arange(t_len * n)[:, None] * k * k)[in_crop]
        frame, _ = _mean_into(t_len * n * k * k, frame_rows, points[in_crop.flatten()])
        frame = frame.view(t_len * n, k, k, c).permute(0, 3, 1, 2)  # channels-last strides, as `before`
        return self.encoder(torch.maximum(before, frame)), maps.reshape(n, -1)


def _turned(ahead: torch.Tensor, left: torch.Tensor, angle_rad: torch.Tensor):
    """(x, y) of offsets `ahead` / `left` of a frame whose forward axis points `angle_rad`
    anticlockwise of x (broadcast)."""
    cos, sin = torch.cos(angle_rad), torch.sin(angle_rad)
    return ahead * cos - left * sin, ahead * sin + left * cos


def _mean_into(rows: int, index: torch.Tensor, values: torch.Tensor):
    """(rows, C) means of the `values` (M, C) falling in each row `index` (M,) (0 where none) and
    the (rows,) counts."""
    sums = torch.zeros(rows, values.shape[1], dtype=values.dtype).index_add(0, index, values)
    count = torch.zeros(rows, dtype=values.dtype).index_add_(0, index, torch.ones_like(index, dtype=values.dtype))
    return sums / count.clamp(min=1.0)[:, None], count
