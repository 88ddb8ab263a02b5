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
import os
import tempfile
import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from processing.errors import ProcessingError
from processing.fusion import Fusion, thin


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
    # points fused at once: fusion holds about 100 bytes a point, so 2 GB; more
    # than this and the points are fused in tiles spilled to disk
    tile_points: int = 20_000_000
    # pairs matched at once (0: one per core, at most 4: a 4K pair in flight
    # holds about 1 GB)
    threads: int = 0

    def params(self) -> dict:
        """The settings that shape the cloud (the manifest's record): how many
        threads match and how many points are fused at once do not."""
        out = asdict(self)
        del out["threads"], out["tile_points"]
        return out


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


def densify(
    model_dir: str | Path,
    images_dir: str | Path,
    crop: Crop,
    settings: DenseSettings = DenseSettings(),
    progress=None,
    spill_dir: str | Path | None = None,
) -> DenseCloud:
    """The fused cloud of ``crop`` from the model's registered frames. Where the
    points are too many to fuse at once they are spilled to a temporary folder in
    ``spill_dir`` (the system's temporary folder if None), removed at the end."""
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

    def image(v: View) -> np.ndarray:
        img = cv2.imread(str(images_dir / v.name), cv2.IMREAD_COLOR)
        if img is None:
            raise DenseError(f"{images_dir / v.name}: cannot be read")
        return img

    def pair_points(ij: tuple[int, int]):
        va, vb = views[ij[0]], views[ij[1]]
        res = _stereo(image(va), image(vb), va, vb, crop, settings)
        if res is None or not len(res[0]):
            return 0, None
        return len(res[0]), thin(*res, settings.voxel_m)

    raw = 0
    workers = settings.threads or min(os.cpu_count() or 1, 4)
    try:
        with (
            tempfile.TemporaryDirectory(prefix=".dense-spill-", dir=spill_dir) as tmp,
            ThreadPoolExecutor(workers) as pool,
        ):
            box = _box_corners(crop)
            fusion = Fusion(
                box[:, :2].min(0),
                box[:, :2].max(0),
                len(pairs),
                Path(tmp),
                fuse_m=settings.fuse_m,
                voxel_m=settings.voxel_m,
                min_views=settings.min_views,
                tile_points=settings.tile_points,
            )
            # pairs run side by side (OpenCV lets go of the GIL) and are fused in
            # order, so the cloud is the same whatever the number of threads
            ahead: deque = deque()
            todo = iter(pairs)
            for k in range(len(pairs)):
                while len(ahead) < 2 * workers and (ij := next(todo, None)) is not None:
                    ahead.append(pool.submit(pair_points, ij))
                n_raw, pts = ahead.popleft().result()
                if pts is not None:
                    raw += n_raw
                    fusion.add(*pts)
                if progress:
                    progress("stereo", k, len(pairs))
            t1 = time.perf_counter()
            if progress:
                progress("fusion", -1, 0)
            xyz, rgb = fusion.result()
    except OSError as exc:  # the spill folder: full, or not writable
        where = spill_dir or tempfile.gettempdir()
        raise ProcessingError(
            f"{where}: the dense step could not write its points there "
            f"({exc.strerror or exc}); a 4K survey needs a few GB free there"
        ) from None
    t2 = time.perf_counter()
    return DenseCloud(
        xyz,
        rgb,
        len(pairs),
        raw,
        {"stereo": round(t1 - t0, 2), "fusion": round(t2 - t1, 2)},
    )
