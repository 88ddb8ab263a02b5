"""The dense step's fusion: fused in tiles spilled to disk it keeps exactly the
points that fusing everything at once keeps."""

from __future__ import annotations

import numpy as np

from processing.fusion import Fusion, fuse, support, thin, unique

FUSE_M, VOXEL_M, MIN_VIEWS = 0.01, 0.004, 4


def _pairs(n_pairs=30, seed=0):
    """Pairs that each see part of a surface with a few plants, plus noise only one
    pair sees. Coordinates on a 1/1024 m grid, so float32 offsets are exact."""
    rng = np.random.default_rng(seed)
    soil = np.c_[rng.uniform(0, 4, 60_000), rng.uniform(0, 3, 60_000), np.zeros(60_000)]
    stems = np.c_[
        np.repeat(rng.uniform(0.2, 3.8, 40), 300),
        np.repeat(rng.uniform(0.2, 2.8, 40), 300),
        rng.uniform(0, 0.6, 12_000),
    ]
    surface = np.vstack([soil, stems])
    parts = []
    for _ in range(n_pairs):
        seen = surface[rng.random(len(surface)) < 0.4]
        xyz = seen + rng.normal(0, 0.003, seen.shape)
        stray = np.c_[
            rng.uniform(0, 4, 500), rng.uniform(0, 3, 500), rng.uniform(0, 1, 500)
        ]
        xyz = np.round(np.vstack([xyz, stray]) * 1024) / 1024
        rgb = rng.integers(0, 256, (len(xyz), 3), dtype=np.uint8)
        parts.append(thin(xyz, rgb, VOXEL_M))
    return parts


def _fused(parts, tile_points, spill_dir):
    f = Fusion(
        np.array([0.0, 0.0]),
        np.array([4.0, 3.0]),
        len(parts),
        spill_dir,
        fuse_m=FUSE_M,
        voxel_m=VOXEL_M,
        min_views=MIN_VIEWS,
        tile_points=tile_points,
    )
    for p in parts:
        f.add(*p)
    return f, f.result()


def test_tiled_fusion_keeps_what_fusing_at_once_keeps(tmp_path):
    parts = _pairs()
    xyz, rgb = fuse(parts, FUSE_M, VOXEL_M, MIN_VIEWS)
    # spills after the third pair, into tiles of about 40 k points
    f, (xyz_t, rgb_t) = _fused(parts, 100_000, tmp_path)
    assert f.tiles >= 9
    assert len(xyz) > 10_000
    np.testing.assert_array_equal(xyz_t, xyz)
    np.testing.assert_array_equal(rgb_t, rgb)
    assert not list(tmp_path.iterdir())  # the spilled tiles are gone


def test_fusion_in_memory_while_points_are_few(tmp_path):
    parts = _pairs(n_pairs=8, seed=1)
    f, (xyz, _) = _fused(parts, 10**9, tmp_path)
    assert f.tiles == 0 and not list(tmp_path.iterdir())
    np.testing.assert_array_equal(xyz, fuse(parts, FUSE_M, VOXEL_M, MIN_VIEWS)[0])


def test_fusion_drops_what_too_few_pairs_see():
    parts = _pairs(n_pairs=12, seed=2)
    xyz, _ = fuse(parts, FUSE_M, VOXEL_M, MIN_VIEWS)
    # the stray points (uniform in the air) are seen by one pair each
    assert np.mean(xyz[:, 2] > 0.7) < 0.001
    # the stems (up to 0.6 m) that every pair sees are kept
    assert np.sum((xyz[:, 2] > 0.2) & (xyz[:, 2] < 0.6)) > 1000
    # a point only its own pair sees has no support
    lone = np.array([[10.0, 10.0, 10.0]])
    pid = np.array([0])
    assert support(lone, pid, FUSE_M)[0] == 0


def test_unique_is_numpys():
    a = np.random.default_rng(3).integers(0, 50, 1000)
    np.testing.assert_array_equal(unique(a), np.unique(a))
    assert len(unique(np.zeros(0, np.int64))) == 0


def test_a_spill_folder_that_cannot_be_written_is_one_clear_error(
    tmp_path, monkeypatch
):
    import pytest

    from processing import dense
    from processing.errors import ProcessingError

    # three frames round an orbit: the dense step gets as far as its spill folder
    views = [
        dense.View(
            f"{k}.jpg", np.eye(3), np.array([np.cos(a), np.sin(a), 10.0]), np.eye(3)
        )
        for k, a in enumerate(np.radians([0.0, 10.0, 20.0]))
    ]
    monkeypatch.setattr(dense, "views_of", lambda _d: views)
    crop = dense.Crop(np.array([[0, 0], [1, 0], [1, 1], [0, 1.0]]), 0.5, -1.0, 2.0)
    missing = tmp_path / "not-here"
    with pytest.raises(
        ProcessingError, match="not-here: the dense step could not write"
    ):
        dense.densify(tmp_path, tmp_path, crop, spill_dir=missing)
