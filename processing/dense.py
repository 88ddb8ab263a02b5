"""The dense cloud on the CPU: rectified stereo between neighbouring orbit frames,
fused by multi-view consistency (DESIGN.md, "densify").

pycolmap's PatchMatch needs CUDA, which no pycolmap here has; a PatchMatch path
for CUDA builds is not written yet (it could not be run or tested here). For each
registered frame, the next frame at least ``baseline_deg`` further round the orbit is its partner: the
pair is rectified from the two georegistered poses (OpenCV's stereoRectify), matched
with semi-global block matching (SGBM, with a left-right check), and its disparities
triangulated into ENU metres. Every point must then be seen by other pairs: a point
is kept when points of at least ``min_views`` other pairs fall within ``fuse_m`` of
it. The cloud is cropped to the plot (with a margin) as it is built.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from processing.errors import ProcessingError


class DenseError(ProcessingError):
    pass


@dataclass(frozen=True)
class DenseSettings:
    baseline_deg: float = 6.0  # round the orbit, between a pair's two frames
    min_views: int = 4  # other pairs that must agree with a point
    fuse_m: float = 0.01  # how close they must agree
    block: int = 5  # SGBM window, pixels
    voxel_m: float = 0.004  # each pair's points thinned to this
    max_pairs: int | None = None


@dataclass(frozen=True)
class Crop:
    """The region kept: a polygon (ENU metres) grown by ``margin_m``, between two
    heights."""

    polygon_en_m: np.ndarray  # (N, 2)
    margin_m: float
    z_min_m: float
    z_max_m: float

    def contains(self, xyz: np.ndarray) -> np.ndarray:
        from matplotlib.path import Path as MplPath

        # the sign that grows the path depends on its orientation: take both
        path = MplPath(self.polygon_en_m)
        inside = path.contains_points(
            xyz[:, :2], radius=-2 * self.margin_m
        ) | path.contains_points(xyz[:, :2], radius=2 * self.margin_m)
        return inside & (xyz[:, 2] >= self.z_min_m) & (xyz[:, 2] <= self.z_max_m)


@dataclass
class DenseCloud:
    xyz: np.ndarray  # (N, 3) float64 ENU metres
    rgb: np.ndarray  # (N, 3) uint8
    pairs: int
    raw_points: int
    timings_s: dict = field(default_factory=dict)


@dataclass(frozen=True)
class View:
    name: str
    R: np.ndarray  # cam_from_world rotation
    t: np.ndarray  # cam_from_world translation
    K: np.ndarray

    @property
    def centre(self) -> np.ndarray:
        return -self.R.T @ self.t


def views_of(model_dir: str | Path) -> list[View]:
    """The registered frames of a (georegistered) pycolmap model, in name order."""
    import pycolmap

    rec = pycolmap.Reconstruction(str(model_dir))
    views = []
    for i in rec.reg_image_ids():
        im = rec.image(i)
        cam = rec.camera(im.camera_id)
        K = np.asarray(cam.calibration_matrix(), float)
        m = np.asarray(im.cam_from_world().matrix(), float)
        views.append(View(im.name, m[:, :3], m[:, 3], K))
    return sorted(views, key=lambda v: v.name)


def _pairs(views: list[View], centre: np.ndarray, baseline_deg: float):
    """Each frame with the next one at least baseline_deg further round the centre."""
    ang = np.array([math.atan2(*(v.centre[:2] - centre[:2])[::-1]) for v in views])
    ang = np.degrees(np.unwrap(ang))
    out = []
    n = len(views)
    for i in range(n):
        for step in range(1, n):
            j = (i + step) % n
            d = (
                abs(ang[j] - ang[i])
                if j > i
                else abs(ang[j] + 360 * np.sign(ang[-1] - ang[0]) - ang[i])
            )
            if d >= baseline_deg:
                if d <= 3 * baseline_deg:
                    out.append((i, j))
                break
    return out


def _stereo(
    img_a: np.ndarray,
    img_b: np.ndarray,
    va: View,
    vb: View,
    crop: Crop,
    st: DenseSettings,
):
    """One rectified pair: (xyz ENU, rgb) of the points SGBM finds and checks."""
    import cv2

    h, w = img_a.shape[:2]
    R = vb.R @ va.R.T  # a's camera frame to b's
    T = vb.t - R @ va.t
    no_dist = np.zeros(5)
    R1, R2, P1, P2, Q, _, _ = cv2.stereoRectify(
        va.K,
        no_dist,
        vb.K,
        no_dist,
        (w, h),
        R,
        T.reshape(3, 1),
        flags=cv2.CALIB_ZERO_DISPARITY,
        alpha=-1,
    )
    # the depth range of the crop box gives the disparity range
    box = _box_corners(crop)
    cam = (R1 @ (va.R @ box.T + va.t[:, None])).T
    cam = cam[cam[:, 2] > 0.1]
    if len(cam) == 0:
        return None
    if P2[0, 3] > 0:  # b is left of a: match with b as the left image
        return _stereo(img_b, img_a, vb, va, crop, st)
    f, base = P1[0, 0], abs(P2[0, 3] / P2[0, 0])
    d_lo = max(f * base / cam[:, 2].max() - 8, 0)
    d_hi = f * base / cam[:, 2].min() + 8
    min_disp = int(math.floor(d_lo))
    num = int(math.ceil((d_hi - min_disp) / 16.0)) * 16
    num = max(16, min(num, 256))
    m1 = cv2.initUndistortRectifyMap(va.K, no_dist, R1, P1, (w, h), cv2.CV_32FC1)
    m2 = cv2.initUndistortRectifyMap(vb.K, no_dist, R2, P2, (w, h), cv2.CV_32FC1)
    ra = cv2.remap(img_a, *m1, cv2.INTER_LINEAR)
    rb = cv2.remap(img_b, *m2, cv2.INTER_LINEAR)
    ga = cv2.cvtColor(ra, cv2.COLOR_BGR2GRAY)
    gb = cv2.cvtColor(rb, cv2.COLOR_BGR2GRAY)
    bs = st.block
    sgbm = cv2.StereoSGBM_create(
        minDisparity=min_disp,
        numDisparities=num,
        blockSize=bs,
        P1=8 * bs * bs,
        P2=32 * bs * bs,
        disp12MaxDiff=1,
        uniquenessRatio=10,
        speckleWindowSize=100,
        speckleRange=2,
        mode=cv2.STEREO_SGBM_MODE_SGBM,
    )
    disp = sgbm.compute(ga, gb).astype(np.float32) / 16.0
    valid = (disp > min_disp) & (
        cv2.remap(np.ones((h, w), np.uint8), *m1, cv2.INTER_NEAREST) > 0
    )
    pts = cv2.reprojectImageTo3D(disp, Q)
    xyz_r = pts[valid].astype(np.float64)
    rgb = ra[valid][:, ::-1]
    ok = np.isfinite(xyz_r).all(1) & (xyz_r[:, 2] > 0)
    xyz_r, rgb = xyz_r[ok], rgb[ok]
    # rectified a -> camera a -> world
    xyz_c = xyz_r @ R1  # R1.T applied on the right: R1^T x
    xyz_w = (xyz_c - va.t) @ va.R
    keep = crop.contains(xyz_w)
    return xyz_w[keep], rgb[keep]


def _box_corners(crop: Crop) -> np.ndarray:
    p = crop.polygon_en_m
    lo, hi = p.min(0) - crop.margin_m, p.max(0) + crop.margin_m
    return np.array(
        [
            [x, y, z]
            for x in (lo[0], hi[0])
            for y in (lo[1], hi[1])
            for z in (crop.z_min_m, crop.z_max_m)
        ]
    )


def _thin(xyz: np.ndarray, rgb: np.ndarray, voxel: float):
    _, idx = np.unique(_voxel_keys(xyz, voxel), return_index=True)
    return xyz[idx], rgb[idx]


def _voxel_keys(xyz: np.ndarray, size: float) -> np.ndarray:
    """One int64 per voxel of ``size`` metres (21 bits per axis: 20 km at 1 cm)."""
    ijk = np.floor(xyz / size).astype(np.int64) + (1 << 20)
    return (ijk[:, 0] << 42) | (ijk[:, 1] << 21) | ijk[:, 2]


def fuse(parts: list[tuple[np.ndarray, np.ndarray]], st: DenseSettings):
    """Keep the points that at least ``min_views`` other pairs agree with (their
    points fall in the same ``fuse_m`` voxel), then thin to one per ``voxel_m``."""
    if not parts:
        return np.zeros((0, 3)), np.zeros((0, 3), np.uint8)
    xyz = np.vstack([p[0] for p in parts])
    rgb = np.vstack([p[1] for p in parts])
    pid = np.concatenate([np.full(len(p[0]), k, np.int64) for k, p in enumerate(parts)])
    support = np.zeros(len(xyz), np.int64)
    # two voxel grids half a voxel apart: a surface split by one grid is whole in
    # the other; a point's support is the better of the two
    for shift in (0.0, 0.5 * st.fuse_m):
        key = _voxel_keys(xyz + shift, st.fuse_m)
        vox, inv = np.unique(key, return_inverse=True)
        pairs_in = np.unique(inv * len(parts) + pid)  # (voxel, pair) once each
        n_pairs = np.bincount(pairs_in // len(parts), minlength=len(vox))
        support = np.maximum(support, n_pairs[inv] - 1)
    keep = support >= st.min_views
    xyz, rgb = xyz[keep], rgb[keep]
    return _thin(xyz, rgb, st.voxel_m)


def densify(
    model_dir: str | Path,
    images_dir: str | Path,
    crop: Crop,
    settings: DenseSettings = DenseSettings(),
    progress=None,
) -> DenseCloud:
    import cv2

    t0 = time.perf_counter()
    views = views_of(model_dir)
    if len(views) < 3:
        raise DenseError(f"{model_dir}: {len(views)} registered frames, 3 needed")
    centre = np.r_[crop.polygon_en_m.mean(0), 0.0]
    pairs = _pairs(views, centre, settings.baseline_deg)
    if settings.max_pairs:
        pairs = pairs[: settings.max_pairs]
    if not pairs:
        raise DenseError(
            f"{model_dir}: no two registered frames {settings.baseline_deg:g}° apart"
        )
    images_dir = Path(images_dir)
    cache: dict[str, np.ndarray] = {}

    def image(v: View) -> np.ndarray:
        if v.name not in cache:
            img = cv2.imread(str(images_dir / v.name), cv2.IMREAD_COLOR)
            if img is None:
                raise DenseError(f"{images_dir / v.name}: cannot be read")
            cache[v.name] = img
        return cache[v.name]

    parts, raw = [], 0
    for k, (i, j) in enumerate(pairs):
        res = _stereo(
            image(views[i]), image(views[j]), views[i], views[j], crop, settings
        )
        for name in list(cache):  # keep only the frames still to come
            if name not in (views[j].name, views[(j + 1) % len(views)].name):
                cache.pop(name)
        if res is not None and len(res[0]):
            raw += len(res[0])
            parts.append(_thin(*res, settings.voxel_m))
        if progress:
            progress("stereo", k, len(pairs))
    t1 = time.perf_counter()
    if progress:
        progress("fusion", -1, 0)
    xyz, rgb = fuse(parts, settings)
    t2 = time.perf_counter()
    return DenseCloud(
        xyz,
        rgb,
        len(pairs),
        raw,
        {"stereo": round(t1 - t0, 2), "fusion": round(t2 - t1, 2)},
    )
