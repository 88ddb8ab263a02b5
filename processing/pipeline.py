"""`survey process`: SD-card video and its flight log to the georeferenced plant map.

Stages (DESIGN.md), each files in and files out, recorded in ``manifest.json`` so a
repeated or interrupted run redoes only what changed:

  frames       video + log  -> frames/ (key frames)
  reconstruct  frames/      -> sfm/model (pycolmap, in its worker)
  georegister  model + log  -> sfm/enu, frames.csv, georegistration.json
               (the camera clock's offset estimated, the Sim3 to the frames' GPS)
  dense        sfm/enu      -> cloud.ply, cloud.las (cropped to the plot)
  locate       cloud.ply    -> plants.csv, plants.geojson, summary.json, report.png

The cloud is ENU metres about the plot centre at the launch point's altitude
(``enu_origin`` in the PLY header), so the plants get latitude and longitude.
"""

from __future__ import annotations

import json
import logging
import math
import os
import shutil
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from processing import frames as frames_mod
from processing.atomic import write_text
from processing.cloud import GeoReference, PointCloud
from processing.dense import Crop, DenseSettings, densify
from processing.errors import ProcessingError, VideoError
from processing.flight_log import FlightTrack, read_dji_srt, read_flight_log
from processing.georef import wgs84_to_enu
from processing.manifest import Manifest
from processing.reconstruct import Intrinsics, georegister, reconstruct
from processing.video import probe

log = logging.getLogger("processing")
MIN_KEY_FRAMES = 20


@dataclass(frozen=True)
class Lens:
    """The camera's optics in its video mode (mission.camera's CameraModel)."""

    sensor_w_mm: float
    sensor_h_mm: float
    focal_mm: float

    def intrinsics(self, width_px: int, height_px: int) -> Intrinsics:
        fx = self.focal_mm * width_px / self.sensor_w_mm
        fy = self.focal_mm * height_px / self.sensor_h_mm
        return Intrinsics(width_px, height_px, fx, fy, width_px / 2, height_px / 2)


@dataclass(frozen=True)
class PlotInfo:
    """What processing needs of the plot (from the plot GeoJSON)."""

    boundary_lat_lon_deg: tuple[tuple[float, float], ...]  # open ring
    row_spacing_m: float
    seed_spacing_m: float
    stalk_diameter_m: float
    crop_height_m: float = 2.5

    @property
    def centre_lat_lon_deg(self) -> tuple[float, float]:
        ring = np.array(self.boundary_lat_lon_deg)
        return float(ring[:, 0].mean()), float(ring[:, 1].mean())


PLANT_MARGIN_M = 0.5  # the dense cloud kept round the plants the sparse model shows


@dataclass(frozen=True)
class ProcessSettings:
    spacing_deg: float = 3.0  # key frames round the orbit
    overlap: int = 10  # sequential matching neighbours
    loop: int = 6  # frames matched across the orbit's seam
    min_registered: float = 0.5  # of the key frames, or the run fails
    estimate_clock: bool = True
    # the plot's boundary is placed by the drone's GPS, whose common error (1-2 m
    # for a single-frequency receiver) shifts the whole map: the plants are looked
    # for this far round it (and the cloud cropped to where they are, see _crop)
    crop_margin_m: float = 2.0
    dense: DenseSettings = field(default_factory=DenseSettings)
    method: str = "auto"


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


class _Stages:
    def __init__(self, out: Path, progress):
        self.out = out
        self.manifest = Manifest(out / "manifest.json")
        self.progress = progress or (lambda *a: None)
        self.timings: dict[str, float] = {}

    def run(self, name, inputs: dict, params: dict, fn, outputs: list[Path]):
        """Run ``fn() -> result dict`` unless the manifest says it is current."""
        digests = self.manifest.hashes(inputs)
        if self.manifest.is_current(name, digests, params):
            self.progress(name, -1, 0, "unchanged, skipped")
            log.info("stage %s: unchanged, skipped", name)
            self.timings[name] = 0.0
            return self.manifest.result(name)
        self.manifest.forget(name)
        self.progress(name, -1, 0, "")
        t0 = time.perf_counter()
        result = fn()
        dt = round(time.perf_counter() - t0, 2)
        self.timings[name] = dt
        self.manifest.record(name, digests, params, outputs, {"total": dt}, result)
        log.info("stage %s: %.1f s", name, dt)
        return self.manifest.result(name)


def _enu_origin(track: FlightTrack, plot: PlotInfo) -> tuple[float, float, float]:
    """The plot centre at the launch point's altitude (AMSL)."""
    amsl, rel = track.values["alt_amsl"], track.values["alt_rel"]
    ok = np.isfinite(amsl) & np.isfinite(rel)
    ground = float(np.median((amsl - rel)[ok][:50])) if ok.any() else 0.0
    return (*plot.centre_lat_lon_deg, ground)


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


def process(
    video: str | Path,
    flight_log: str | Path,
    plot: PlotInfo,
    out_dir: str | Path,
    lens: Lens,
    settings: ProcessSettings = ProcessSettings(),
    progress=None,
) -> dict:
    """Run (or resume) every stage; returns the survey summary (also in
    summary.json's ``survey`` key)."""
    video, flight_log, out = Path(video), Path(flight_log), Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    st = _Stages(out, progress)
    info = probe(video)
    track = read_track(flight_log)
    origin = _enu_origin(track, plot)
    intr = lens.intrinsics(info.width_px, info.height_px)
    s = settings

    # --- frames -----------------------------------------------------------
    def do_frames():
        tmp = out / ".frames.tmp"
        if tmp.exists():
            shutil.rmtree(tmp)
        keys = frames_mod.select(
            video,
            track,
            tmp,
            spacing_deg=s.spacing_deg,
            progress=lambda k, n: st.progress("frames", k - 1, n, ""),
        )
        if len(keys) < MIN_KEY_FRAMES:
            raise VideoError(
                f"{video}: only {len(keys)} usable key frames round the orbit "
                f"(at least {MIN_KEY_FRAMES} needed): refly with the whole orbit filmed"
            )
        _replace_dir(tmp / "frames", out / "frames")
        os.replace(tmp / "frames.csv", out / "frames.csv")
        shutil.rmtree(tmp, ignore_errors=True)
        start = track.video_windows()[0][0]
        return {
            "video_start_s": start,
            "frames_in_video": info.frames,
            "fps": info.fps,
            "key_frames": [
                [k.index, k.image, k.video_time_s, k.sharpness, k.luma] for k in keys
            ],
        }

    fr = st.run(
        "frames",
        {"video": video, "flight_log": flight_log},
        {"spacing_deg": s.spacing_deg},
        do_frames,
        [out / "frames"],
    )
    names = [k[1] for k in fr["key_frames"]]

    # --- reconstruct ------------------------------------------------------
    def do_reconstruct():
        work = out / "sfm" / "work"
        seen = {"registered": 0}

        def report(kind, a, n):
            if kind == "registered":
                seen["registered"] += 1
                st.progress("reconstruct", seen["registered"] - 1, n, "registered")
            else:
                st.progress("reconstruct", -1, n, a)

        model = reconstruct(
            out / "frames",
            names,
            intr,
            work,
            overlap=s.overlap,
            loop=s.loop,
            min_fraction=s.min_registered,
            progress=report,
        )
        tmp = out / "sfm" / ".model.tmp"
        if tmp.exists():
            shutil.rmtree(tmp)
        shutil.copytree(model.model_dir, tmp)
        _replace_dir(tmp, out / "sfm" / "model")
        return {
            "registered": list(model.registered),
            "images": model.images_total,
            "points": model.points,
            "mean_reprojection_px": round(model.mean_reprojection_px, 4),
            "timings_s": {k: round(v, 2) for k, v in model.timings_s.items()},
        }

    rec = st.run(
        "reconstruct",
        {"frames": out / "frames"},
        {
            "overlap": s.overlap,
            "loop": s.loop,
            "intrinsics": asdict(intr),
            "min_registered": s.min_registered,
        },
        do_reconstruct,
        [out / "sfm" / "model"],
    )

    # --- georegister ------------------------------------------------------
    def do_georegister():
        return _georegister(out, fr, rec, track, origin, s)

    geo = st.run(
        "georegister",
        {"model": out / "sfm" / "model", "flight_log": flight_log},
        {"origin": origin, "estimate_clock": s.estimate_clock, "frames": fr},
        do_georegister,
        [out / "sfm" / "enu", out / "frames.csv", out / "georegistration.json"],
    )

    # --- dense ------------------------------------------------------------
    poly = _enu(
        [p[0] for p in plot.boundary_lat_lon_deg],
        [p[1] for p in plot.boundary_lat_lon_deg],
        np.full(len(plot.boundary_lat_lon_deg), origin[2]),
        origin,
    )[:, :2]

    def do_dense():
        crop = _crop(out / "sfm" / "enu", poly, plot, s.crop_margin_m)
        dc = densify(
            out / "sfm" / "enu",
            out / "frames",
            crop,
            s.dense,
            progress=lambda stage, k, n: st.progress("dense", k, n, stage),
        )
        if len(dc.xyz) < 1000:
            raise ProcessingError(
                f"{out / 'sfm' / 'enu'}: the dense step found {len(dc.xyz)} points on "
                "the plot: the frames do not see it (wrong plot, or the camera looked away)"
            )
        _write_clouds(out, dc.xyz, dc.rgb, origin)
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

    den = st.run(
        "dense",
        {"model": out / "sfm" / "enu"},
        {"dense": asdict(s.dense), "margin_m": s.crop_margin_m, "plot": asdict(plot)},
        do_dense,
        [out / "cloud.ply", out / "cloud.las"],
    )

    # --- locate -----------------------------------------------------------
    from processing import locate
    from processing.localization.config import PRESETS

    cfg = PRESETS["maize"].with_(
        method=s.method,
        units="m",
        row_spacing_m=plot.row_spacing_m,
        seed_spacing_m=plot.seed_spacing_m,
        stalk_diameter_m=plot.stalk_diameter_m,
    )

    def do_locate():
        written = locate.main(
            cfg,
            out / "cloud.ply",
            out,
            progress=lambda stage, k, n: st.progress("locate", k, n, stage),
        )
        data = json.loads(Path(written["summary"]).read_text())
        measured = data["rows"]["spacing_m"]
        survey = {
            "video": str(video),
            "flight_log": str(flight_log),
            "enu_origin_lat_lon_alt": origin,
            "key_frames": len(names),
            "registered": len(rec["registered"]),
            "registered_fraction": round(len(rec["registered"]) / len(names), 4),
            "sparse_points": rec["points"],
            "georegistration": geo,
            "dense_points": den["points"],
            "scale_check": {
                "gps_scale_m_per_unit": geo["scale"],
                "row_spacing_measured_m": measured,
                "row_spacing_planted_m": plot.row_spacing_m,
                "ratio": round(measured / plot.row_spacing_m, 4),
            },
        }
        # seconds per stage when each last ran (the manifest's), locate's own
        survey["timings_s"] = {
            k: v["timings_s"]["total"] for k, v in st.manifest.data["stages"].items()
        } | {"locate": data["timings_s"].get("total", 0.0)}
        data["survey"] = survey
        from processing.plantmap_io import write_summary

        write_summary(Path(written["summary"]), data)
        return {"written": {k: str(v) for k, v in written.items()}}

    loc = st.run(
        "locate",
        {"cloud": out / "cloud.ply"},
        {"config": asdict(cfg)},
        do_locate,
        [out / "plants.csv", out / "summary.json"],
    )
    data = json.loads((out / "summary.json").read_text())
    data["survey"]["this_run_s"] = dict(st.timings)  # 0 where a stage was skipped
    data["survey"]["written"] = loc["written"]
    return data


def locate_cloud(
    cloud: str | Path, cfg, out_dir: str | Path, progress=None
) -> list[str]:
    """`survey locate` as a stage recorded in ``out_dir/manifest.json``: redone only
    when the cloud or the configuration changed (or its outputs did). Returns the
    stages that did work: ``["locate"]``, or none when it was current."""
    from dataclasses import asdict

    from processing import locate

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    st = _Stages(out, progress)
    outputs = [out / "plants.csv", out / "summary.json"]

    def do_locate():
        written = locate.main(
            cfg,
            Path(cloud),
            out,
            progress=lambda stage, k, n: st.progress("locate", k, n, stage),
        )
        return {"written": {k: str(v) for k, v in written.items()}}

    st.run(
        "locate", {"cloud": Path(cloud)}, {"config": asdict(cfg)}, do_locate, outputs
    )
    return [k for k, v in st.timings.items() if v > 0]


def _georegister(out: Path, fr: dict, rec: dict, track, origin, s) -> dict:
    """The Sim3 from the model to the frames' GPS, with the camera clock's offset
    estimated from the camera centres first; frames.csv gets the corrected times."""
    from processing.clock_offset import estimate_offset
    from processing.reconstruct import SparseModel

    t0 = fr["video_start_s"]
    key = fr["key_frames"]
    names = [k[1] for k in key]
    vt = {k[1]: k[2] for k in key}

    def positions_at(t):
        at = track.at(np.asarray(t, float))
        return _enu(at["lat"], at["lon"], at["alt_amsl"], origin)

    model = SparseModel(
        out / "sfm" / "model",
        tuple(rec["registered"]),
        len(names),
        rec["points"],
        0.0,
        {},
    )
    registered = set(rec["registered"])
    reg = [n for n in names if n in registered]
    nominal = np.array([t0 + vt[n] for n in reg])
    offset, note = 0.0, "not estimated"
    est = None
    if s.estimate_clock:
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
        track, [(k[0], k[1], k[2], k[3], k[4]) for k in key], t0 + offset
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


def _crop(model_dir: Path, poly: np.ndarray, plot: PlotInfo, margin: float) -> Crop:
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


def _write_clouds(out: Path, xyz, rgb, origin) -> None:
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


# --- the quick verdict ------------------------------------------------------


@dataclass(frozen=True)
class QuickVerdict:
    ok: bool
    reasons: tuple[str, ...]
    frames_in_video: int
    key_frames: int
    coverage_deg: float
    subset: int
    subset_registered: int
    seconds: float

    def as_dict(self) -> dict:
        return asdict(self)


def quick(
    video: str | Path,
    flight_log: str | Path,
    out_dir: str | Path,
    lens: Lens,
    spacing_deg: float = 3.0,
    subset: int = 24,
    progress=None,
) -> QuickVerdict:
    """Will the video do? Usable key frames, how much of the orbit they cover, and
    a sparse registration of ``subset`` of them spread round the orbit."""
    t0 = time.perf_counter()
    video, out = Path(video), Path(out_dir)
    progress = progress or (lambda *a: None)
    info = probe(video)
    track = read_track(flight_log)
    tmp = out / "quick"
    if tmp.exists():
        shutil.rmtree(tmp)
    progress("frames", -1, 0, "")
    keys = frames_mod.select(
        video,
        track,
        tmp,
        spacing_deg=spacing_deg,
        progress=lambda k, n: progress("frames", k - 1, n, ""),
    )
    yaw = np.array([k.yaw for k in keys])  # the log's heading at each key frame
    turned = np.degrees(np.unwrap(np.radians(yaw[np.isfinite(yaw)])))
    coverage = float(np.ptp(turned)) if len(turned) > 1 else 0.0
    reasons = []
    need = 0.8 * 360.0 / spacing_deg
    if len(keys) < need:
        reasons.append(
            f"{len(keys)} usable key frames, {need:.0f} expected (blur or exposure)"
        )
    if coverage < 330.0:
        reasons.append(f"the frames cover {coverage:.0f}° of the orbit, not all 360°")
    pick = [
        keys[i]
        for i in np.linspace(0, len(keys) - 1, min(subset, len(keys)))
        .round()
        .astype(int)
    ]
    pick = list({k.image: k for k in pick}.values())
    registered = 0
    if len(pick) >= 3:
        progress("reconstruct", -1, len(pick), "a subset")
        try:
            m = reconstruct(
                tmp / "frames",
                [k.image for k in pick],
                lens.intrinsics(info.width_px, info.height_px),
                tmp / "sfm",
                overlap=4,
                loop=3,
                min_fraction=0.0,
            )
            registered = len(m.registered)
        except ProcessingError as e:
            reasons.append(f"the sparse check failed: {e}")
    if registered < 0.8 * len(pick):
        reasons.append(
            f"{registered} of {len(pick)} frames of the sparse check registered"
        )
    v = QuickVerdict(
        not reasons,
        tuple(reasons),
        info.frames,
        len(keys),
        round(coverage, 1),
        len(pick),
        registered,
        round(time.perf_counter() - t0, 1),
    )
    write_text(out / "quick.json", json.dumps(v.as_dict(), indent=2) + "\n")
    shutil.rmtree(tmp, ignore_errors=True)
    return v
