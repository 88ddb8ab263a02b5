"""Point clouds in and out: PLY, LAS/LAZ, PCD, XYZ/CSV/TXT, NPY.

Every reader returns a :class:`PointCloud` in the file's own frame and units, or
raises :class:`CloudFormatError` naming the file and the problem.
"""

from __future__ import annotations

import logging
import re
from pathlib import Path

import numpy as np

from processing.atomic import atomic_path
from processing.cloud import GeoReference, PointCloud
from processing.errors import CloudFormatError

log = logging.getLogger("processing")

TEXT_SUFFIXES = {".xyz", ".csv", ".txt", ".pts", ".asc"}
READABLE = {".ply", ".las", ".laz", ".pcd", ".npy", *TEXT_SUFFIXES}
_ENU_COMMENT = re.compile(r"enu_origin\s+(\S+)\s+(\S+)\s+(\S+)")


def read_cloud(path: str | Path, drop_invalid: bool = False) -> PointCloud:
    """Read any supported cloud; refuse NaN/inf coordinates unless ``drop_invalid``."""
    path = Path(path)
    if not path.is_file():
        raise CloudFormatError(f"{path}: no such file")
    if path.stat().st_size == 0:
        raise CloudFormatError(f"{path}: the file is empty")
    suffix = path.suffix.lower()
    if suffix not in READABLE:
        raise CloudFormatError(
            f"{path}: unknown point-cloud format '{suffix}' "
            f"(reads {', '.join(sorted(READABLE))})"
        )
    reader = {
        ".ply": _read_ply,
        ".las": _read_las,
        ".laz": _read_las,
        ".pcd": _read_pcd,
        ".npy": _read_npy,
    }.get(suffix, _read_text)
    try:
        xyz, rgb, georef = reader(path)
    except CloudFormatError:
        raise
    except Exception as exc:  # a library's parse error: say which file and why
        msg = (
            str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        )
        raise CloudFormatError(
            f"{path}: not a readable {suffix[1:].upper()} cloud ({msg})"
        ) from exc
    xyz = np.ascontiguousarray(xyz, dtype=np.float64)
    if xyz.ndim != 2 or xyz.shape[1] != 3 or len(xyz) == 0:
        raise CloudFormatError(f"{path}: the file holds no points")
    bad = ~np.isfinite(xyz).all(axis=1)
    if bad.any():
        if not drop_invalid:
            first = int(np.argmax(bad))
            raise CloudFormatError(
                f"{path}: {int(bad.sum())} points have NaN/inf coordinates (first is point "
                f"{first}); clean the file or pass --drop-invalid"
            )
        log.warning(
            "%s: dropped %d points with NaN/inf coordinates", path, int(bad.sum())
        )
        xyz = xyz[~bad]
        rgb = rgb[~bad] if rgb is not None else None
    return PointCloud(xyz=xyz, rgb=rgb, georef=georef, source=str(path))


def _colour_u8(channels: list[np.ndarray]) -> np.ndarray:
    rgb = np.column_stack(channels)
    if rgb.dtype.kind == "f":
        scale = 255.0 if rgb.max(initial=0) <= 1.0 else 1.0
        return np.clip(rgb * scale, 0, 255).astype(np.uint8)
    if rgb.max(initial=0) > 255:  # 16-bit colour (LAS)
        rgb = rgb >> 8
    return rgb.astype(np.uint8)


def _read_ply(path: Path):
    from plyfile import PlyData

    with open(path, "rb") as fh:
        ply = PlyData.read(fh)
    if "vertex" not in ply:
        raise CloudFormatError(f"{path}: PLY file has no vertex element")
    v = ply["vertex"].data
    names = v.dtype.names or ()
    if not {"x", "y", "z"} <= set(names):
        raise CloudFormatError(f"{path}: PLY vertices have no x, y, z properties")
    xyz = np.column_stack([v["x"], v["y"], v["z"]])
    rgb = None
    for r, g, b in (
        ("red", "green", "blue"),
        ("r", "g", "b"),
        ("diffuse_red", "diffuse_green", "diffuse_blue"),
    ):
        if {r, g, b} <= set(names):
            rgb = _colour_u8([v[r], v[g], v[b]])
            break
    georef = None
    for c in ply.comments:
        m = _ENU_COMMENT.search(c)
        if m:
            georef = GeoReference(
                origin_lat_lon_alt=tuple(float(g) for g in m.groups())
            )
    return xyz, rgb, georef


def _read_las(path: Path):
    import laspy

    las = laspy.read(path)
    xyz = np.column_stack([las.x, las.y, las.z])
    rgb = None
    if {"red", "green", "blue"} <= set(las.point_format.dimension_names):
        rgb = _colour_u8(
            [np.asarray(las.red), np.asarray(las.green), np.asarray(las.blue)]
        )
        if not rgb.any():
            rgb = None
    crs = las.header.parse_crs()
    georef = GeoReference(crs_wkt=crs.to_wkt()) if crs is not None else None
    return xyz, rgb, georef


def _read_pcd(path: Path):
    import open3d as o3d

    head = path.read_bytes()[:4096]
    if b"DATA" not in head or b"FIELDS" not in head:
        raise CloudFormatError(f"{path}: not a PCD file (no FIELDS/DATA header)")
    pcd = o3d.io.read_point_cloud(str(path), format="pcd", remove_nan_points=False)
    xyz = np.asarray(pcd.points)
    rgb = (
        _colour_u8([np.asarray(pcd.colors)[:, i] for i in range(3)])
        if pcd.has_colors()
        else None
    )
    return xyz, rgb, None


def _read_npy(path: Path):
    arr = np.load(path, allow_pickle=False)
    if arr.dtype.names:
        xyz = np.column_stack([arr["x"], arr["y"], arr["z"]])
        names = set(arr.dtype.names)
        rgb = (
            _colour_u8([arr[c] for c in ("red", "green", "blue")])
            if {"red", "green", "blue"} <= names
            else None
        )
        return xyz, rgb, None
    if arr.ndim != 2 or arr.shape[1] < 3 or arr.dtype.kind not in "fiu":
        raise CloudFormatError(
            f"{path}: NPY array must be numeric N x 3 (or N x 6 with colour), got {arr.dtype} {arr.shape}"
        )
    rgb = _colour_u8([arr[:, i] for i in (3, 4, 5)]) if arr.shape[1] >= 6 else None
    return arr[:, :3], rgb, None


def _read_text(path: Path):
    with open(path, encoding="utf-8", errors="replace") as fh:
        first = fh.readline()
    delim = "," if "," in first else (";" if ";" in first else None)
    tokens = [
        t.strip().lower() for t in (first.split(delim) if delim else first.split())
    ]
    skip, cols = 0, [0, 1, 2]
    try:
        [float(t) for t in tokens]
    except ValueError:  # a header line: find the columns by name
        skip = 1
        if not {"x", "y", "z"} <= set(tokens):
            raise CloudFormatError(
                f"{path}: header has no x, y, z columns: {first.strip()!r}"
            ) from None
        cols = [tokens.index(c) for c in ("x", "y", "z")]
        for names in (("red", "green", "blue"), ("r", "g", "b")):
            if set(names) <= set(tokens):
                cols += [tokens.index(c) for c in names]
                break
    else:
        if len(tokens) >= 6:
            cols = [0, 1, 2, 3, 4, 5]
    if len(tokens) < 3:
        raise CloudFormatError(
            f"{path}: needs at least 3 columns (x y z), line 1 has {len(tokens)}"
        )
    try:
        data = np.loadtxt(path, delimiter=delim, skiprows=skip, usecols=cols, ndmin=2)
    except ValueError as exc:
        raise CloudFormatError(f"{path}: {str(exc).splitlines()[0]}") from exc
    rgb = None
    if data.shape[1] >= 6:
        c = data[:, 3:6]
        if np.isfinite(c).all() and c.min() >= 0 and c.max() <= 255:
            rgb = _colour_u8([c[:, i] for i in range(3)])
    return data[:, :3], rgb, None


def write_cloud(path: str | Path, cloud: PointCloud) -> Path:
    """Write PLY (binary) or LAS/LAZ, atomically. Returns the path."""
    path = Path(path)
    suffix = path.suffix.lower()
    with atomic_path(path) as tmp:
        if suffix == ".ply":
            _write_ply(tmp, cloud)
        elif suffix in (".las", ".laz"):
            _write_las(tmp, cloud, compress=suffix == ".laz")
        elif suffix == ".npy":
            with open(tmp, "wb") as fh:
                np.save(fh, cloud.xyz)
        else:
            raise CloudFormatError(
                f"{path}: can write .ply, .las, .laz or .npy, not '{suffix}'"
            )
    return path


def _write_ply(path: Path, cloud: PointCloud) -> None:
    from plyfile import PlyData, PlyElement

    big = np.abs(cloud.xyz).max(initial=0) > 1e4
    ftype = "f8" if big else "f4"
    dtype = [("x", ftype), ("y", ftype), ("z", ftype)]
    if cloud.rgb is not None:
        dtype += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
    v = np.empty(len(cloud.xyz), dtype=dtype)
    v["x"], v["y"], v["z"] = cloud.xyz.T
    if cloud.rgb is not None:
        v["red"], v["green"], v["blue"] = cloud.rgb.T
    comments = []
    if cloud.georef and cloud.georef.origin_lat_lon_alt:
        comments.append(
            "enu_origin {:.9f} {:.9f} {:.3f}".format(*cloud.georef.origin_lat_lon_alt)
        )
    PlyData([PlyElement.describe(v, "vertex")], comments=comments).write(str(path))


def _write_las(path: Path, cloud: PointCloud, compress: bool) -> None:
    import laspy

    header = laspy.LasHeader(
        point_format=2 if cloud.rgb is not None else 0, version="1.4"
    )
    span = np.ptp(cloud.xyz, axis=0).max(initial=1.0)
    header.scales = np.full(3, max(span, 1e-9) / 2e8 if span < 10 else 1e-4)
    header.offsets = cloud.xyz.min(axis=0)
    if cloud.georef and cloud.georef.crs_wkt:
        import pyproj

        header.add_crs(pyproj.CRS.from_wkt(cloud.georef.crs_wkt))
    las = laspy.LasData(header)
    las.x, las.y, las.z = cloud.xyz.T
    if cloud.rgb is not None:
        las.red, las.green, las.blue = (cloud.rgb.astype(np.uint16) * 257).T
    las.write(str(path), do_compress=compress)
