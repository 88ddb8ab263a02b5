"""`survey merge`: four views of one generated field, each seen from its own side
and moved by a known rigid transform, come back onto the first within 1 cm."""

from __future__ import annotations

import numpy as np
import pytest

from mission.cli import main
from processing.cloud import PointCloud
from processing.cloud_io import read_cloud, write_cloud
from processing.merge import MergeError, merge


def _rot_z(deg: float) -> np.ndarray:
    a = np.radians(deg)
    return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])


MOVES = [  # (yaw deg, translation m) for views 1..3; view 0 is the reference
    (12.0, (0.35, -0.20, 0.05)),
    (-25.0, (-0.40, 0.30, -0.03)),
    (40.0, (0.10, 0.45, 0.10)),
]


def _views(tof_small):
    _, sc = tof_small
    xyz = sc.xyz
    c = xyz.mean(0)
    rng = np.random.default_rng(3)
    views, truths = [], []
    for k in range(4):  # each view keeps the 70 % of the plot nearest its side
        side = np.array([np.cos(k * np.pi / 2), np.sin(k * np.pi / 2)])
        s = (xyz[:, :2] - c[:2]) @ side
        keep = (s > np.percentile(s, 30)) & (rng.random(len(xyz)) < 0.5)
        pts = xyz[keep] + rng.normal(0, 0.001, (keep.sum(), 3))
        truths.append(pts)
        if k == 0:
            views.append(pts)
        else:
            yaw, t = MOVES[k - 1]
            views.append((pts - c) @ _rot_z(yaw).T + c + np.array(t))
    return views, truths


def test_views_with_known_offsets_come_back_within_1_cm(tof_small):
    views, truths = _views(tof_small)
    merged, regs = merge(
        [PointCloud(v, None, None, f"view{k}") for k, v in enumerate(views)], 0.04
    )
    assert len(merged) == sum(len(v) for v in views)
    for k in range(1, 4):
        t = regs[k].transform
        back = views[k] @ t[:3, :3].T + t[:3, 3]
        err = np.linalg.norm(back - truths[k], axis=1)
        assert err.max() < 0.01, (k, err.max())
        assert regs[k].fitness > 0.5 and regs[k].rmse < 0.01


def test_merge_cli_writes_the_cloud_and_reports(tof_small, tmp_path, capsys):
    views, _ = _views(tof_small)
    paths = []
    for k, v in enumerate(views[:2]):
        p = tmp_path / f"view{k}.ply"
        write_cloud(p, PointCloud(v))
        paths.append(str(p))
    out = tmp_path / "merged.ply"
    assert main(["merge", *paths, "--voxel", "0.04", "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "fitness" in text and "RMSE" in text
    assert len(read_cloud(out)) == len(views[0]) + len(views[1])


def test_clouds_of_different_plots_are_refused(tof_small, tmp_path, capsys):
    views, _ = _views(tof_small)
    rng = np.random.default_rng(0)
    noise = rng.uniform(-5, 5, (20000, 3))  # no plot at all
    with pytest.raises(MergeError):
        merge([PointCloud(views[0], source="a"), PointCloud(noise, source="b")], 0.04)
    a, b = tmp_path / "a.ply", tmp_path / "b.ply"
    write_cloud(a, PointCloud(views[0]))
    write_cloud(b, PointCloud(noise))
    assert main(["merge", str(a), str(b), "-o", str(tmp_path / "m.ply")]) == 2
    assert "does not register" in capsys.readouterr().err
    assert not (tmp_path / "m.ply").exists()
