"""Multi-view fusion of the dense step's points (DESIGN.md, "densify"): a point is
kept when points of at least ``min_views`` other stereo pairs fall in its
``fuse_m`` voxel, and the kept points are thinned to one per ``voxel_m`` voxel.

``fuse`` does it at once in memory. ``Fusion`` takes the pairs one by one and does
the same in memory while they are few; when they are many (a 4K orbit gives
hundreds of millions of points, and fusing them at once passed this machine's
24 GB) it spills them to disk in square tiles and fuses tile by tile, with the
same result.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

# the spilled points: float32 metres from the origin (1 µm at 20 m)
_SPILL = np.dtype(
    [("xyz", "<f4", 3), ("rgb", "u1", 3), ("pair", "<u4"), ("core", "u1")]
)


def voxel_keys(xyz: np.ndarray, size: float) -> np.ndarray:
    """One int64 per voxel of ``size`` metres (21 bits per axis: 20 km at 1 cm)."""
    ijk = _cell(xyz, size)
    key = ijk[:, 0] << 42
    key |= ijk[:, 1] << 21
    key |= ijk[:, 2]
    return key


def _cell(x: np.ndarray, size: float) -> np.ndarray:
    """The ``size`` voxel index of each coordinate; the offset makes every index
    positive, so truncation is the floor."""
    return (np.asarray(x) * (1.0 / size) + float(1 << 20)).astype(np.int64)


def unique(a: np.ndarray) -> np.ndarray:
    """np.unique by sorting. numpy 2.4's np.unique with no return_* hashes, and on
    16 M int64 keys that are nearly all distinct it took 33 s here against 0.9 s."""
    s = np.sort(a)
    return s[np.r_[True, s[1:] != s[:-1]]] if len(s) else s


def thin(xyz: np.ndarray, rgb: np.ndarray, voxel: float):
    """The first point of each ``voxel`` (in the points' order), sorted by voxel."""
    _, idx = np.unique(voxel_keys(xyz, voxel), return_index=True)
    return xyz[idx], rgb[idx]


def support(xyz: np.ndarray, pid: np.ndarray, fuse_m: float) -> np.ndarray:
    """How many pairs other than its own have points in each point's voxel."""
    n = int(pid.max()) + 1 if len(pid) else 1
    out = np.zeros(len(xyz), np.int64)
    # two voxel grids half a voxel apart: a surface split by one grid is whole in
    # the other; a point's support is the better of the two
    for shift in (0.0, 0.5 * fuse_m):
        key = voxel_keys(xyz + shift, fuse_m)
        vox, inv = np.unique(key, return_inverse=True)
        pairs_in = unique(inv * n + pid)  # (voxel, pair) once each
        n_pairs = np.bincount(pairs_in // n, minlength=len(vox))
        out = np.maximum(out, n_pairs[inv] - 1)
    return out


def fuse(
    parts: list[tuple[np.ndarray, np.ndarray]],
    fuse_m: float,
    voxel_m: float,
    min_views: int,
):
    """Each pair's (xyz, rgb), in pair order, fused at once."""
    if not parts:
        return np.zeros((0, 3)), np.zeros((0, 3), np.uint8)
    xyz = np.vstack([p[0] for p in parts])
    rgb = np.vstack([p[1] for p in parts])
    pid = np.concatenate([np.full(len(p[0]), k, np.int64) for k, p in enumerate(parts)])
    keep = support(xyz, pid, fuse_m) >= min_views
    return thin(xyz[keep], rgb[keep], voxel_m)


class Fusion:
    """The pairs' points, taken one pair at a time, fused as ``fuse`` would.

    They stay in memory up to ``tile_points``; past that they go to files in
    ``spill_dir``, one per square tile of the region [lo_en_m, hi_en_m]. A tile's
    side is whole ``voxel_m`` cells, so no thinned voxel is split, and its file
    also holds the points within two ``fuse_m`` of its edge, marked as not its
    own, so that a point's support is counted over its whole fuse voxel. Points
    are written in pair order, so each tile keeps the same first point per voxel
    as the whole would; the result is sorted by voxel, as ``fuse`` sorts it."""

    def __init__(
        self,
        lo_en_m: np.ndarray,
        hi_en_m: np.ndarray,
        n_pairs: int,
        spill_dir: Path,
        *,
        fuse_m: float,
        voxel_m: float,
        min_views: int,
        tile_points: int,
    ):
        self.fuse_m, self.voxel_m, self.min_views = fuse_m, voxel_m, min_views
        self.tile_points, self.n_pairs, self.spill_dir = tile_points, n_pairs, spill_dir
        self.lo = np.asarray(lo_en_m, float) - 2 * fuse_m
        self.hi = np.asarray(hi_en_m, float) + 2 * fuse_m
        # whole metres, so that coordinates on a binary grid stay exact in float32
        self.origin = np.r_[np.floor(self.lo), 0.0]
        self.parts: list[tuple[np.ndarray, np.ndarray]] = []
        self.buffered = 0
        self.files: dict[tuple[int, int], object] | None = None
        self.added = 0
        self.tiles = 0

    def add(self, xyz: np.ndarray, rgb: np.ndarray) -> None:
        """One pair's points, in pair order."""
        pair = self.added
        self.added += 1
        if self.files is None:
            self.parts.append((xyz, rgb))
            self.buffered += len(xyz)
            if self.buffered > self.tile_points:
                self._start_spilling()
        else:
            self._spill(xyz, rgb, pair)

    def _start_spilling(self) -> None:
        expected = self.buffered * self.n_pairs / self.added
        # the pairs to come may see more of the plot than the first did: room for 2×
        n_tiles = max(2, math.ceil(2.0 * expected / self.tile_points))
        span = self.hi - self.lo
        side = math.sqrt(span[0] * span[1] / n_tiles)
        self.cells = max(1, int(side / self.voxel_m))  # voxel cells to a side
        self.side_m = self.cells * self.voxel_m
        self.base = _cell(self.lo, self.voxel_m)
        self.n_xy = np.maximum(np.ceil(span / self.side_m).astype(np.int64), 1)
        self.files = {}
        parts, self.parts, self.buffered = self.parts, [], 0
        for k, (xyz, rgb) in enumerate(parts):
            self._spill(xyz, rgb, k)

    def _spill(self, xyz: np.ndarray, rgb: np.ndarray, pair: int) -> None:
        halo = 2 * self.fuse_m
        # the tile of each point's thinned voxel, as thin() will index it
        tile = (_cell(xyz[:, :2], self.voxel_m) - self.base) // self.cells
        tile = np.clip(tile, 0, self.n_xy - 1)
        rel = xyz[:, :2] - self.lo
        rec = np.empty(len(xyz), _SPILL)
        rec["xyz"] = xyz - self.origin
        rec["rgb"] = rgb
        rec["pair"] = pair
        rec["core"] = 1
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                t = tile + (dx, dy)
                if dx or dy:  # near enough the neighbour's edge to share a voxel
                    near = np.all(
                        (rel >= t * self.side_m - halo)
                        & (rel < (t + 1) * self.side_m + halo)
                        & (t >= 0)
                        & (t < self.n_xy),
                        axis=1,
                    )
                    if not near.any():
                        continue
                    sel, t = rec[near], t[near]  # a copy, marked not its own
                    sel["core"] = 0
                else:
                    sel = rec
                self._write(sel, t)

    def _write(self, rec: np.ndarray, tile: np.ndarray) -> None:
        key = tile[:, 0] * self.n_xy[1] + tile[:, 1]
        order = np.argsort(key, kind="stable")  # keeps the points' order per tile
        key, rec = key[order], rec[order]
        cuts = np.flatnonzero(np.diff(key)) + 1
        for chunk, k in zip(np.split(rec, cuts), key[np.r_[0, cuts]], strict=True):
            ij = divmod(int(k), int(self.n_xy[1]))
            if ij not in self.files:
                self.files[ij] = open(self._path(ij), "wb")
            chunk.tofile(self.files[ij])

    def _path(self, ij: tuple[int, int]) -> Path:
        return self.spill_dir / f"tile_{ij[0]}_{ij[1]}.bin"

    def result(self):
        """The fused (xyz, rgb); spilled files are removed as they are read."""
        if self.files is None:
            return fuse(self.parts, self.fuse_m, self.voxel_m, self.min_views)
        for f in self.files.values():
            f.close()
        xyz_out, rgb_out = [], []
        for ij in sorted(self.files):
            rec = np.fromfile(self._path(ij), _SPILL)
            self._path(ij).unlink()
            xyz = rec["xyz"].astype(np.float64) + self.origin
            sup = support(xyz, rec["pair"].astype(np.int64), self.fuse_m)
            keep = (sup >= self.min_views) & (rec["core"] == 1)
            x, c = thin(xyz[keep], rec["rgb"][keep], self.voxel_m)
            xyz_out.append(x)
            rgb_out.append(c)
        self.tiles = len(self.files)
        xyz = np.vstack(xyz_out)
        rgb = np.vstack(rgb_out)
        order = np.argsort(voxel_keys(xyz, self.voxel_m), kind="stable")
        return xyz[order], rgb[order]
