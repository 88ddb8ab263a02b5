"""The stages of `survey process` (DESIGN.md), each a plain function from files to
files with its inputs and parameters as arguments, as hloc's are. They know nothing
of the manifest: `processing.pipeline` chains them and records what each read and
wrote, and `processing.batch` hands the whole chain to a dask worker.

  extract_frames   video + log   -> frames/, frames.csv (key frames)
  reconstruct_sfm  frames/       -> sfm/model (pycolmap, in its worker)
  georegister_sfm  model + log   -> sfm/enu, frames.csv, georegistration.json
  densify_plot     sfm/enu       -> cloud.ply, cloud.las (cropped to the plot)
  locate_plants    cloud.ply     -> plants.csv, plants.geojson, summary.json, report.png

Each returns a small JSON-able dict of what it found (the manifest keeps it).
``progress(stage, k, n, note)`` is told of the work; k = -1 for a note alone.
"""

from __future__ import annotations

import json
import math
import os
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np

from processing import frames as frames_mod
from processing.atomic import write_text
from processing.cloud import GeoReference, PointCloud
from processing.dense import Crop, DenseSettings, densify
from processing.errors import ProcessingError, VideoError
from processing.flight_log import FlightTrack, read_dji_srt, read_flight_log
from processing.georef import wgs84_to_enu
from processing.reconstruct import Intrinsics, georegister, reconstruct
from processing.survey_params import PlotInfo

Progress = Callable[[str, int, int, str], None]
MIN_KEY_FRAMES = 20  # fewer than a frame per 18° of the orbit cannot close the ring
PLANT_MARGIN_M = 0.5  # the dense cloud kept round the plants the sparse model shows


def _quiet(*_a) -> None:
    pass


# --- the inputs ----------------------------------------------------------------


def read_track(log_path: Path) -> FlightTrack:
    """Our flight.csv, or a DJI .SRT."""
    if Path(log_path).suffix.lower() == ".srt":
        return read_dji_srt(log_path)
    return read_flight_log(log_path)


def find_log(video: Path) -> Path | None:
    """A DJI .SRT beside the video (VID.SRT or VID.srt)."""
    for suf in (".SRT", ".srt"):
        p = video.with_suffix(suf)
        if p.is_file():
            return p
    return None


def enu_origin(track: FlightTrack, plot: PlotInfo) -> tuple[float, float, float]:
    """The plot centre at the launch point's altitude (AMSL): the map's origin."""
    amsl, rel = track.values["alt_amsl"], track.values["alt_rel"]
    ok = np.isfinite(amsl) & np.isfinite(rel)
    ground = float(np.median((amsl - rel)[ok][:50])) if ok.any() else 0.0
    return (*plot.centre_lat_lon_deg, ground)


def plot_polygon_en_m(plot: PlotInfo, origin) -> np.ndarray:
    """The plot's boundary in the map's east-north metres."""
    ring = plot.boundary_lat_lon_deg
    return _enu(
        [p[0] for p in ring],
        [p[1] for p in ring],
        np.full(len(ring), origin[2]),
        origin,
    )[:, :2]


def _enu(lat, lon, alt, origin) -> np.ndarray:
    return wgs84_to_enu(np.column_stack([lat, lon, alt]), origin)


def _replace_dir(src: Path, dst: Path) -> None:
    """Move a finished directory into place (the old one goes only after)."""
    old = dst.with_name(f".{dst.name}.old")
    if old.exists():
        shutil.rmtree(old)
    if dst.exists():
        os.replace(dst, old)
    os.replace(src, dst)
    if old.exists():
        shutil.rmtree(old)


# --- frames --------------------------------------------------------------------


def extract_frames(
    video: Path,
    flight_log: Path,
    out: Path,
    spacing_deg: float,
    frames_in_video: int,
    fps: float,
    progress: Progress = _quiet,
) -> dict:
    """Key frames every ``spacing_deg`` of the orbit, the sharpest of each bin:
    ``out/frames/`` and ``out/frames.csv``."""
    track = read_track(flight_log)
    tmp = out / ".frames.tmp"
    if tmp.exists():
        shutil.rmtree(tmp)
    keys = frames_mod.select(
        video,
        track,
        tmp,
        spacing_deg=spacing_deg,
        progress=lambda k, n: progress("frames", k - 1, n, ""),
    )
    if len(keys) < MIN_KEY_FRAMES:
        raise VideoError(
            f"{video}: only {len(keys)} usable key frames round the orbit "
            f"(at least {MIN_KEY_FRAMES} needed): refly with the whole orbit filmed"
        )
    _replace_dir(tmp / "frames", out / "frames")
    os.replace(tmp / "frames.csv", out / "frames.csv")
    shutil.rmtree(tmp, ignore_errors=True)
    return {
        "video_start_s": track.video_windows()[0][0],
        "frames_in_video": frames_in_video,
        "fps": fps,
        "key_frames": [
            [k.index, k.image, k.video_time_s, k.sharpness, k.luma] for k in keys
        ],
    }


# --- reconstruct ---------------------------------------------------------------


def reconstruct_sfm(
    frames_dir: Path,
    names: list[str],
    intrinsics: Intrinsics,
    sfm_dir: Path,
    overlap: int,
    loop: int,
    min_registered: float,
    progress: Progress = _quiet,
    max_image_px: int | None = None,
) -> dict:
    """The sparse model of the key frames (pycolmap, in its worker): ``sfm_dir/model``;
    SIFT on frames no wider than ``max_image_px`` (None: the full frame)."""
    seen = {"registered": 0}

    def report(kind, a, n):
        if kind == "registered":
            seen["registered"] += 1
            progress("reconstruct", seen["registered"] - 1, n, "registered")
        else:
            progress("reconstruct", -1, n, a)

    model = reconstruct(
        frames_dir,
        names,
        intrinsics,
        sfm_dir / "work",
        overlap=overlap,
        loop=loop,
        min_fraction=min_registered,
        progress=report,
        max_image_px=max_image_px,
    )
    tmp = sfm_dir / ".model.tmp"
    if tmp.exists():
        shutil.rmtree(tmp)
    shutil.copytree(model.model_dir, tmp)
    _replace_dir(tmp, sfm_dir / "model")
    return {
        "registered": list(model.registered),
        "images": model.images_total,
        "points": model.points,
        "mean_reprojection_px": round(model.mean_reprojection_px, 4),
        "timings_s": {k: round(v, 2) for k, v in model.timings_s.items()},
    }


# --- georegister ---------------------------------------------------------------


def georegister_sfm(
    out: Path,
    flight_log: Path,
    key_frames: list,
    video_start_s: float,
    registered: list[str],
    points: int,
    origin: tuple[float, float, float],
    estimate_clock: bool,
) -> dict:
    """The Sim3 from ``out/sfm/model`` to the frames' GPS, with the camera clock's
    offset estimated from the camera centres first: ``out/sfm/enu``,
    ``out/georegistration.json``, and ``out/frames.csv`` with the corrected times."""
    from processing.clock_offset import estimate_offset
    from processing.reconstruct import SparseModel

    track = read_track(flight_log)
    names = [k[1] for k in key_frames]
    vt = {k[1]: k[2] for k in key_frames}

    def positions_at(t):
        at = track.at(np.asarray(t, float))
        return _enu(at["lat"], at["lon"], at["alt_amsl"], origin)

    model = SparseModel(
        out / "sfm" / "model", tuple(registered), len(names), points, 0.0, {}
    )
    reg_set = set(registered)
    reg = [n for n in names if n in reg_set]
    nominal = np.array([video_start_s + vt[n] for n in reg])
    offset, note = 0.0, "not estimated"
    est = None
    if estimate_clock:
        import pycolmap

        r = pycolmap.Reconstruction(str(model.model_dir))
        by_name = {r.image(i).name: r.image(i) for i in r.reg_image_ids()}
        centres = np.array([by_name[n].projection_center() for n in reg])
        est = estimate_offset(centres, nominal, positions_at)
        if est.observable:
            offset, note = est.offset_s, "estimated from the camera path"
        else:
            note = (
                "not observable (the path does not pin it down); the camera's own "
                "recording start (or the logged video_start) is used"
            )
    pos = positions_at(nominal + offset)
    gps = {n: p for n, p in zip(reg, pos) if np.isfinite(p).all()}
    tmp = out / "sfm" / ".enu.tmp"
    if tmp.exists():
        shutil.rmtree(tmp)
    g = georegister(model, gps, tmp)
    _replace_dir(tmp, out / "sfm" / "enu")
    keys = frames_mod.place(
        track,
        [(k[0], k[1], k[2], k[3], k[4]) for k in key_frames],
        video_start_s + offset,
    )
    frames_mod.write_table(out / "frames.csv", keys)
    result = {
        "scale": round(g.scale, 6),
        "rms_m": round(g.rms_m, 4),
        "frames_used": len(gps),
        "clock_offset_s": round(offset, 3),
        "clock_offset_note": note,
        "clock_offset_fit_rms_m": None if est is None else round(est.rms_m, 4),
    }
    write_text(out / "georegistration.json", json.dumps(result, indent=2) + "\n")
    return result


# --- dense ---------------------------------------------------------------------


def densify_plot(
    enu_dir: Path,
    frames_dir: Path,
    out: Path,
    polygon_en_m: np.ndarray,
    plot: PlotInfo,
    margin_m: float,
    settings: DenseSettings,
    origin: tuple[float, float, float],
    progress: Progress = _quiet,
) -> dict:
    """The dense cloud of the plot from the georegistered model: ``out/cloud.ply``
    (ENU about ``origin``) and ``out/cloud.las`` (UTM)."""
    crop = plant_crop(enu_dir, polygon_en_m, plot, margin_m)
    dc = densify(
        enu_dir,
        frames_dir,
        crop,
        settings,
        progress=lambda stage, k, n: progress("dense", k, n, stage),
        spill_dir=out,
    )
    if len(dc.xyz) < 1000:
        raise ProcessingError(
            f"{enu_dir}: the dense step found {len(dc.xyz)} points on "
            "the plot: the frames do not see it (wrong plot, or the camera looked away)"
        )
    write_clouds(out, dc.xyz, dc.rgb, origin)
    return {
        "points": len(dc.xyz),
        "raw_points": dc.raw_points,
        "pairs": dc.pairs,
        "crop": {
            "polygon_en_m": np.round(crop.polygon_en_m, 3).tolist(),
            "z_min_m": crop.z_min_m,
            "z_max_m": crop.z_max_m,
            "margin_m": crop.margin_m,
        },
        "timings_s": dc.timings_s,
    }


def plant_crop(
    model_dir: Path, poly: np.ndarray, plot: PlotInfo, margin: float
) -> Crop:
    """Where the dense cloud is kept: the plants the sparse model found within the
    plot polygon grown by ``margin`` (the GPS's error), with PLANT_MARGIN_M round
    them; the polygon so grown where the sparse model shows no plants. From below
    the soil to above the crop; the soil's height from the sparse points there."""
    import pycolmap

    r = pycolmap.Reconstruction(str(model_dir))
    xyz = np.array([p.xyz for p in r.points3D.values()]).reshape(-1, 3)
    inside = Crop(poly, margin, -np.inf, np.inf).contains(xyz)
    if not np.any(inside):
        raise ProcessingError(
            f"{model_dir}: no reconstructed point lies on the plot: is it the "
            "right plot for this video?"
        )
    z = xyz[inside, 2]
    soil = float(np.percentile(z, 5))
    top = float(np.percentile(z, 99.5))
    z_range = (soil - 0.5, max(top, soil + plot.crop_height_m) + 0.5)
    tall = inside & (xyz[:, 2] > soil + 0.3 * plot.crop_height_m)
    if tall.sum() < 50:
        return Crop(poly, margin, *z_range)
    lo, hi = np.percentile(xyz[tall, :2], [0.5, 99.5], axis=0)
    box = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
    return Crop(box, PLANT_MARGIN_M, *z_range)


def write_clouds(out: Path, xyz, rgb, origin) -> None:
    """cloud.ply in ENU about ``origin``; cloud.las in the UTM zone, with its CRS."""
    from pyproj import CRS, Transformer

    from processing.cloud_io import write_cloud
    from processing.georef import enu_to_wgs84

    write_cloud(
        out / "cloud.ply",
        PointCloud(xyz, rgb, GeoReference(origin_lat_lon_alt=tuple(origin))),
    )
    lat, lon = origin[0], origin[1]
    zone = int(math.floor((lon + 180) / 6)) + 1
    utm = CRS.from_epsg((32600 if lat >= 0 else 32700) + zone)
    lla = enu_to_wgs84(xyz, tuple(origin))
    t = Transformer.from_crs(CRS.from_epsg(4326), utm, always_xy=True)
    e, n = t.transform(lla[:, 1], lla[:, 0])
    write_cloud(
        out / "cloud.las",
        PointCloud(
            np.column_stack([e, n, lla[:, 2]]), rgb, GeoReference(crs_wkt=utm.to_wkt())
        ),
    )


# --- locate --------------------------------------------------------------------


def locate_plants(cloud: Path, cfg, out: Path, progress: Progress = _quiet) -> dict:
    """The plant map of a cloud (processing.locate): ``out/plants.csv``,
    ``plants.geojson``, ``summary.json``, ``report.png``. Returns what it wrote."""
    from processing import locate

    written = locate.main(
        cfg,
        Path(cloud),
        out,
        progress=lambda stage, k, n: progress("locate", k, n, stage),
    )
    return {k: str(v) for k, v in written.items()}


def add_survey(summary: Path, survey: dict, warnings: list[str] = ()) -> dict:
    """``summary.json`` gains the survey's own figures (its ``survey`` key), and
    any warnings of the survey's into the self-check's."""
    from processing.plantmap_io import write_summary

    data = json.loads(Path(summary).read_text())
    data["survey"] = survey
    check = data.setdefault("self_check", {}).setdefault("warnings", [])
    check += [w for w in warnings if w not in check]
    write_summary(Path(summary), data)
    return data
