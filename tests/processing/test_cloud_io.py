"""Point clouds in and out: every format, with and without colour; bad files refused."""

import numpy as np
import pytest

from processing.cloud import GeoReference, PointCloud
from processing.cloud_io import read_cloud, write_cloud
from processing.errors import CloudFormatError

RNG = np.random.default_rng(0)
XYZ = RNG.normal(0, 3, (500, 3))
RGB = RNG.integers(0, 256, (500, 3)).astype(np.uint8)


@pytest.mark.parametrize("suffix", [".ply", ".las", ".laz", ".npy"])
def test_round_trip(tmp_path, suffix):
    """What we write, we read back: coordinates (and colour where the format has it)."""
    path = write_cloud(tmp_path / f"c{suffix}", PointCloud(XYZ, RGB))
    back = read_cloud(path)
    assert np.allclose(back.xyz, XYZ, atol=1e-4)
    if suffix != ".npy":
        assert np.array_equal(back.rgb, RGB)


def test_ply_ascii_double_without_colour(tmp_path):
    from plyfile import PlyData, PlyElement

    v = np.array([tuple(p) for p in XYZ], dtype=[("x", "f8"), ("y", "f8"), ("z", "f8")])
    PlyData([PlyElement.describe(v, "vertex")], text=True).write(
        str(tmp_path / "a.ply")
    )
    c = read_cloud(tmp_path / "a.ply")
    assert np.allclose(c.xyz, XYZ) and c.rgb is None


def test_ply_keeps_enu_origin(tmp_path):
    geo = GeoReference(origin_lat_lon_alt=(38.9, -92.3, 240.0))
    c = read_cloud(write_cloud(tmp_path / "g.ply", PointCloud(XYZ, RGB, geo)))
    assert c.georef.origin_lat_lon_alt == pytest.approx((38.9, -92.3, 240.0))


def test_las_keeps_crs(tmp_path):
    import pyproj

    geo = GeoReference(crs_wkt=pyproj.CRS.from_epsg(32615).to_wkt())
    c = read_cloud(
        write_cloud(
            tmp_path / "g.las", PointCloud(XYZ + [500000, 4300000, 200], RGB, geo)
        )
    )
    assert pyproj.CRS.from_wkt(c.georef.crs_wkt).to_epsg() == 32615
    assert np.allclose(c.xyz, XYZ + [500000, 4300000, 200], atol=1e-3)


def test_pcd(tmp_path):
    import open3d as o3d

    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(XYZ))
    o3d.io.write_point_cloud(str(tmp_path / "c.pcd"), pcd)
    assert np.allclose(read_cloud(tmp_path / "c.pcd").xyz, XYZ, atol=1e-5)


@pytest.mark.parametrize(
    "sep,header", [(" ", ""), (",", "x,y,z,red,green,blue"), (";", "")]
)
def test_text_clouds(tmp_path, sep, header):
    path = tmp_path / "c.txt"
    np.savetxt(
        path,
        np.column_stack([XYZ, RGB]),
        fmt=["%.6f"] * 3 + ["%d"] * 3,
        delimiter=sep,
        header=header,
        comments="",
    )
    c = read_cloud(path)
    assert np.allclose(c.xyz, XYZ, atol=1e-6) and np.array_equal(c.rgb, RGB)


@pytest.mark.parametrize(
    "name,content,message",
    [
        ("missing.ply", None, "no such file"),
        ("empty.ply", b"", "empty"),
        ("garbage.ply", b"\x00\x13 not a ply at all" * 20, "not a readable PLY"),
        ("garbage.las", b"LASF" + b"\x00" * 50, "not a readable LAS"),
        ("garbage.pcd", b"hello world", "not a PCD"),
        ("words.xyz", b"1 2 3\n4 five 6\n", "five"),
        ("short.csv", b"1,2\n3,4\n", "at least 3 columns"),
        ("cloud.obj", b"v 1 2 3\n", "unknown point-cloud format"),
    ],
)
def test_bad_files_say_which_and_why(tmp_path, name, content, message):
    path = tmp_path / name
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(CloudFormatError, match=message) as err:
        read_cloud(path)
    assert name in str(err.value)


def test_truncated_binary_ply(tmp_path):
    path = write_cloud(tmp_path / "t.ply", PointCloud(XYZ, RGB))
    path.write_bytes(path.read_bytes()[:-700])
    with pytest.raises(CloudFormatError, match="t.ply"):
        read_cloud(path)


def test_nan_refused_unless_dropped(tmp_path):
    bad = XYZ.copy()
    bad[7, 1] = np.nan
    bad[9, 0] = np.inf
    path = tmp_path / "n.npy"
    np.save(path, bad)
    with pytest.raises(
        CloudFormatError, match="2 points have NaN/inf.*first is point 7"
    ):
        read_cloud(path)
    assert len(read_cloud(path, drop_invalid=True)) == len(XYZ) - 2


def test_write_is_atomic(tmp_path):
    """A failed write leaves no file behind."""
    with pytest.raises(CloudFormatError):
        write_cloud(tmp_path / "c.obj", PointCloud(XYZ))
    assert list(tmp_path.iterdir()) == []
