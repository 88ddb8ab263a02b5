"""Frames to a sparse reconstruction with pycolmap, in a worker process that reports
progress and cannot take the caller down with it; and its georegistration.

Matching suits an orbit: sequential within ``overlap`` neighbours, and the loop
closed by matching the last frames with the first ones (pycolmap's sequential
matching never pairs them). The intrinsics are known (the camera model), so the
bundle adjustment keeps them fixed. Georegistration is the Sim3 that
`pycolmap.align_reconstruction_to_locations` finds from the camera centres to the
frames' positions (ENU metres about the plot centre), applied to the model.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import queue
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from processing.errors import ProcessingError


class ReconstructionError(ProcessingError):
    """The frames did not make a model: too few registered, or the worker failed."""


@dataclass(frozen=True)
class Intrinsics:
    width_px: int
    height_px: int
    fx: float
    fy: float
    cx: float
    cy: float


@dataclass(frozen=True)
class SparseModel:
    model_dir: Path
    registered: tuple[str, ...]  # image names with a pose
    images_total: int
    points: int
    mean_reprojection_px: float
    timings_s: dict

    @property
    def registered_fraction(self) -> float:
        return len(self.registered) / max(self.images_total, 1)


def _pairs_file(names: list[str], path: Path, loop: int) -> Path:
    """The pairs that close the orbit: each of the last ``loop`` frames with each of
    the first ``loop``."""
    n = len(names)
    lines = [
        f"{names[i]} {names[j]}"
        for i in range(max(n - loop, 0), n)
        for j in range(min(loop, n))
        if i != j and abs(i - j) >= loop
    ]
    path.write_text("\n".join(lines) + "\n")
    return path


def _work(
    images_dir: str,
    names: list[str],
    intr: Intrinsics,
    work_dir: str,
    overlap: int,
    loop: int,
    max_image_px: int | None,
    out: mp.Queue,
) -> None:
    from processing.lifetime import exit_with_parent

    exit_with_parent()  # an hour of COLMAP for nobody, else
    os.environ.setdefault("GLOG_minloglevel", "2")  # COLMAP's log: warnings and up
    import pycolmap

    work = Path(work_dir)
    db = work / "database.db"
    if db.exists():
        db.unlink()
    # the same frames give the same model: RANSAC draws from one seeded generator,
    # and each step runs on one thread (on several, COLMAP's CPU SIFT gives some
    # frames other keypoints from run to run, and the pairs' and the mapper's RANSAC
    # draw in another order)
    pycolmap.set_random_seed(0)
    t = {}
    t0 = time.perf_counter()
    out.put(("stage", "features", len(names)))
    ro = pycolmap.ImageReaderOptions()
    ro.camera_model = "PINHOLE"
    ro.camera_params = f"{intr.fx},{intr.fy},{intr.cx},{intr.cy}"
    eo = pycolmap.FeatureExtractionOptions()
    eo.num_threads = 1
    if max_image_px:
        eo.max_image_size = int(max_image_px)
    pycolmap.extract_features(
        db,
        images_dir,
        image_names=names,
        camera_mode=pycolmap.CameraMode.SINGLE,
        reader_options=ro,
        extraction_options=eo,
    )
    t["features"] = time.perf_counter() - t0
    out.put(("stage", "matching", len(names)))
    po = pycolmap.SequentialPairingOptions()
    po.overlap = overlap
    mo = pycolmap.FeatureMatchingOptions()
    mo.num_threads = 1  # the pairs' RANSAC, seeded, in one order
    pycolmap.match_sequential(db, matching_options=mo, pairing_options=po)
    if loop and len(names) > 2 * loop:
        ip = pycolmap.ImportedPairingOptions()
        ip.match_list_path = str(_pairs_file(names, work / "loop_pairs.txt", loop))
        pycolmap.match_image_pairs(db, matching_options=mo, pairing_options=ip)
    t["matching"] = time.perf_counter() - t0 - t["features"]
    out.put(("stage", "mapping", len(names)))
    opts = pycolmap.IncrementalPipelineOptions()
    opts.num_threads = 1  # the mapper's RANSAC and bundle adjustment in one order
    opts.ba_refine_focal_length = False
    opts.ba_refine_principal_point = False
    opts.ba_refine_extra_params = False
    # an orbit's down-sun sector has little contrast: accept poses on fewer inliers
    opts.mapper.abs_pose_min_num_inliers = 15
    opts.mapper.abs_pose_min_inlier_ratio = 0.15
    sparse = work / "sparse"
    sparse.mkdir(parents=True, exist_ok=True)
    recs = pycolmap.incremental_mapping(
        db,
        images_dir,
        sparse,
        options=opts,
        next_image_callback=lambda: out.put(("registered", 1, len(names))),
    )
    t["mapping"] = time.perf_counter() - t0 - t["features"] - t["matching"]
    if not recs:
        out.put(("result", None, t))
        return
    best = max(recs.values(), key=lambda r: r.num_reg_images())
    model = sparse / "best"
    model.mkdir(exist_ok=True)
    best.write(model)
    names_reg = tuple(sorted(best.image(i).name for i in best.reg_image_ids()))
    out.put(
        (
            "result",
            (
                str(model),
                names_reg,
                best.num_points3D(),
                best.compute_mean_reprojection_error(),
            ),
            t,
        )
    )


def reconstruct(
    images_dir: str | Path,
    names: list[str],
    intr: Intrinsics,
    work_dir: str | Path,
    overlap: int = 10,
    loop: int = 6,
    min_fraction: float = 0.5,
    progress=None,
    timeout_s: float = 3600.0,
    max_image_px: int | None = None,
) -> SparseModel:
    work = Path(work_dir)
    work.mkdir(parents=True, exist_ok=True)
    if len(names) < 3:
        raise ReconstructionError(
            f"{images_dir}: {len(names)} frames: at least 3 needed"
        )
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    proc = ctx.Process(
        target=_work,
        args=(
            str(images_dir),
            list(names),
            intr,
            str(work),
            overlap,
            loop,
            max_image_px,
            q,
        ),
        daemon=True,
    )
    proc.start()
    result, done = None, False
    t0 = time.monotonic()
    while not done:
        try:
            msg = q.get(timeout=0.5)
        except queue.Empty:
            if not proc.is_alive():
                raise ReconstructionError(
                    f"the reconstruction worker stopped (exit {proc.exitcode}) "
                    f"before a model was made from {images_dir}"
                ) from None
            if time.monotonic() - t0 > timeout_s:
                proc.kill()
                raise ReconstructionError(
                    f"reconstruction took over {timeout_s:g} s"
                ) from None
            continue
        if msg[0] == "result":
            result, timings, done = msg[1], msg[2], True
        elif progress:
            progress(*msg)
    proc.join(10)
    if result is None:
        raise ReconstructionError(f"{images_dir}: no two frames could start a model")
    model_dir, reg, points, err = result
    model = SparseModel(Path(model_dir), reg, len(names), points, err, timings)
    if model.registered_fraction < min_fraction:
        raise ReconstructionError(
            f"{images_dir}: only {len(reg)} of {len(names)} frames registered "
            f"(at least {100 * min_fraction:.0f} % needed): too blurred, too few or "
            "too far apart"
        )
    return model


@dataclass(frozen=True)
class Georegistration:
    scale: float  # metres per model unit
    rms_m: float  # camera centres against the frames' positions, after the fit
    centres_enu_m: dict  # image name -> camera centre in ENU metres


def georegister(
    model: SparseModel,
    positions_enu_m: dict,
    out_dir: str | Path,
    max_error_m: float = 3.0,
) -> Georegistration:
    """Fit and apply the Sim3 from the model to the frames' ENU positions; the
    georegistered model goes to ``out_dir``."""
    import pycolmap

    rec = pycolmap.Reconstruction(str(model.model_dir))
    names = [n for n in model.registered if n in positions_enu_m]
    if len(names) < 3:
        raise ReconstructionError("fewer than 3 registered frames have a position")
    tgt = np.array([positions_enu_m[n] for n in names], float)
    ro = pycolmap.RANSACOptions()
    ro.max_error = max_error_m
    sim = pycolmap.align_reconstruction_to_locations(rec, names, tgt, 3, ro)
    if sim is None:
        raise ReconstructionError(
            "the model could not be aligned to the frames' positions"
        )
    rec.transform(sim)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rec.write(out)
    centres = {}
    for i in rec.reg_image_ids():
        im = rec.image(i)
        centres[im.name] = np.asarray(im.projection_center(), float)
    res = np.array([centres[n] - positions_enu_m[n] for n in names])
    return Georegistration(
        float(sim.scale), float(np.sqrt((res**2).sum(1).mean())), centres
    )
