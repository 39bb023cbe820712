"""Layers of the global map stored only over a window that grows on demand.

A layer as large as the 3000x3000 global map costs 9 MB per byte of cell, while an episode
touches a house a few hundred cells across. `GrowingWindow` keeps named layers over one box of
the map: a cell outside the box reads as its layer's fill value, and `ensure(box)` grows the
box, by `slack` cells beyond what was asked on each side it moves (so an episode grows it a few
times, not every step), copying what was stored.
"""

import numpy as np

Box = tuple[int, int, int, int]
"""(r0, c0, r1, c1): rows r0..r1-1, columns c0..c1-1 (exclusive ends, as slices)."""


def union(a: Box | None, b: Box | None) -> Box | None:
    """Smallest box holding both (None is the empty box)."""
    if a is None or b is None:
        return a if b is None else b
    return min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3])


def grow(box: Box, cells: int, shape) -> Box:
    """The box grown by `cells` on each side, clipped to a map of `shape`."""
    return (max(box[0] - cells, 0), max(box[1] - cells, 0),
            min(box[2] + cells, shape[0]), min(box[3] + cells, shape[1]))


def intersect(a: Box, b: Box) -> Box | None:
    """The cells of both boxes (None when they share none)."""
    box = max(a[0], b[0]), max(a[1], b[1]), min(a[2], b[2]), min(a[3], b[3])
    return box if box[0] < box[2] and box[1] < box[3] else None


def inside(inner: Box, outer: Box) -> bool:
    """Whether every cell of `inner` lies in `outer`."""
    return outer[0] <= inner[0] and outer[1] <= inner[1] and inner[2] <= outer[2] and inner[3] <= outer[3]


class GrowingWindow:
    """Named layers of a map of `shape`, stored over `box` only. fills: name -> (dtype, the value
    of every cell outside the box). `layers[name]` is the stored array; `local(box)` gives the
    slices of it for a full-map box inside the window."""

    def __init__(self, shape, fills: dict[str, tuple[type, object]], slack: int):
        self.shape = tuple(shape)
        self.fills = dict(fills)
        self.slack = slack
        self.clear()

    def clear(self) -> None:
        """Store nothing: every cell reads as its fill value."""
        self.box: Box | None = None
        self.layers = {name: np.empty((0, 0), dtype) for name, (dtype, _) in self.fills.items()}

    @property
    def nbytes(self) -> int:
        """Bytes of the stored arrays."""
        return sum(layer.nbytes for layer in self.layers.values())

    def local(self, box: Box) -> tuple[slice, slice]:
        """Slices of the stored arrays for a full-map box inside the window."""
        r, c = self.box[:2]
        return slice(box[0] - r, box[2] - r), slice(box[1] - c, box[3] - c)

    def ensure(self, box: Box) -> None:
        """Grow the window until it holds `box` (clipped to the map), by `slack` cells more on each
        side it has to move; new cells take the fill values."""
        old, old_layers = self.box, self.layers
        if old is None:
            self.box = grow(box, self.slack, self.shape)
        elif inside(box, old):
            return
        else:
            (r0, c0, r1, c1), s = old, self.slack
            self.box = (r0 if box[0] >= r0 else max(box[0] - s, 0), c0 if box[1] >= c0 else max(box[1] - s, 0),
                        r1 if box[2] <= r1 else min(box[2] + s, self.shape[0]),
                        c1 if box[3] <= c1 else min(box[3] + s, self.shape[1]))
        shape = (self.box[2] - self.box[0], self.box[3] - self.box[1])
        self.layers = {name: np.full(shape, fill, dtype) for name, (dtype, fill) in self.fills.items()}
        if old is not None:
            here = self.local(old)
            for name, layer in old_layers.items():
                self.layers[name][here] = layer

    def read(self, name: str, box: Box) -> np.ndarray:
        """A copy of layer `name` over any full-map box (fill values outside the window)."""
        dtype, fill = self.fills[name]
        out = np.full((max(box[2] - box[0], 0), max(box[3] - box[1], 0)), fill, dtype)
        common = None if self.box is None else intersect(box, self.box)
        if common is not None:
            out[common[0] - box[0] : common[2] - box[0], common[1] - box[1] : common[3] - box[1]] = \
                self.layers[name][self.local(common)]
        return out
