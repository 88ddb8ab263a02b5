"""`survey process`: SD-card video and its flight log to the georeferenced plant map.

A short driver over the stages in `processing.stages`, each files in and files out,
recorded in ``manifest.json`` so a repeated or interrupted run redoes only what
changed (a stage whose inputs, by content, and parameters are unchanged and whose
outputs are still there is skipped):

  frames       video + log  -> frames/ (key frames)
  reconstruct  frames/      -> sfm/model (pycolmap, in its worker)
  georegister  model + log  -> sfm/enu, frames.csv, georegistration.json
  dense        sfm/enu      -> cloud.ply, cloud.las (cropped to the plot)
  locate       cloud.ply    -> plants.csv, plants.geojson, summary.json, report.png

The cloud is ENU metres about the plot centre at the launch point's altitude
(``enu_origin`` in the PLY header), so the plants get latitude and longitude.
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import asdict
from pathlib import Path

from processing import stages
from processing.dense import DenseError
from processing.errors import LocateError, NoMapError
from processing.manifest import Manifest
from processing.reconstruct import ReconstructionError
from processing.resolution import STALK_PX_MIN, resolution_warnings, stalk_pixels
from processing.survey_params import Lens, PlotInfo, ProcessSettings
from processing.video import probe

log = logging.getLogger("processing")


class StageRunner:
    """Runs a stage unless the manifest says it is current, and records it."""

    def __init__(self, out: Path, progress):
        self.out = out
        self.manifest = Manifest(out / "manifest.json")
        self.progress = progress or (lambda *a: None)
        self.timings: dict[str, float] = {}

    def run(self, name, inputs: dict, params: dict, fn, outputs: list[Path]):
        """``fn() -> result dict``; returns the result (the manifest's, if skipped)."""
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


def locate_config(plot: PlotInfo, method: str):
    """The locate configuration of a survey: metres, the planter's values."""
    from processing.localization.config import PRESETS

    return PRESETS["maize"].with_(
        method=method,
        units="m",
        row_spacing_m=plot.row_spacing_m,
        seed_spacing_m=plot.seed_spacing_m,
        stalk_diameter_m=plot.stalk_diameter_m,
        row_azimuth_deg=plot.row_azimuth_deg,
    )


def process(
    video: str | Path,
    flight_log: str | Path,
    plot: PlotInfo,
    out_dir: str | Path,
    lens: Lens,
    settings: ProcessSettings | None = None,
    progress=None,
) -> dict:
    """Run (or resume) every stage; returns the survey summary (also in
    summary.json's ``survey`` key)."""
    video, flight_log, out = Path(video), Path(flight_log), Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    st = StageRunner(out, progress)
    info = probe(video)
    track = stages.read_track(flight_log)
    origin = stages.enu_origin(track, plot)
    intr = lens.intrinsics(info.width_px, info.height_px)
    s = settings or ProcessSettings()
    stalk_px = stalk_pixels(track, plot, intr.fx, origin)
    unresolved = stalk_px is not None and stalk_px < STALK_PX_MIN
    resolution = (
        f"a {100 * plot.stalk_diameter_m:.1f} cm stalk spans {stalk_px:.1f} px at "
        f"the plot centre in this {info.width_px}x{info.height_px} video, "
        f"{STALK_PX_MIN:g} are needed"
        if stalk_px is not None
        else ""
    )
    if unresolved and not s.allow_unresolved:
        raise NoMapError(
            f"{video}: the video cannot resolve the stalks: {resolution}; fly "
            "closer or film at a higher resolution (survey plan says which), or "
            "--allow-unresolved to try anyway"
        )
    try:
        return _stages(
            video, flight_log, plot, out, (info, intr), s, st, origin, stalk_px
        )
    except (ReconstructionError, DenseError, LocateError) as e:
        why = f" ({resolution})" if unresolved else ""
        raise NoMapError(f"{video}: no map: {e}{why}") from e


def _stages(video, flight_log, plot, out, camera, s, st, origin, stalk_px) -> dict:
    """The stages of `process`, chained through the manifest; ``camera`` is the
    video's probe and intrinsics."""
    info, intr = camera

    fr = st.run(
        "frames",
        {"video": video, "flight_log": flight_log},
        {"spacing_deg": s.spacing_deg},
        lambda: stages.extract_frames(
            video, flight_log, out, s.spacing_deg, info.frames, info.fps, st.progress
        ),
        [out / "frames"],
    )
    names = [k[1] for k in fr["key_frames"]]
    rec = st.run(
        "reconstruct",
        {"frames": out / "frames"},
        {
            "overlap": s.overlap,
            "loop": s.loop,
            "intrinsics": asdict(intr),
            "min_registered": s.min_registered,
            "sfm_max_image_px": s.sfm_max_image_px,
        },
        lambda: stages.reconstruct_sfm(
            out / "frames",
            names,
            intr,
            out / "sfm",
            s.overlap,
            s.loop,
            s.min_registered,
            st.progress,
            s.sfm_max_image_px,
        ),
        [out / "sfm" / "model"],
    )
    geo = st.run(
        "georegister",
        {"model": out / "sfm" / "model", "flight_log": flight_log},
        {"origin": origin, "estimate_clock": s.estimate_clock, "frames": fr},
        lambda: stages.georegister_sfm(
            out,
            flight_log,
            fr["key_frames"],
            fr["video_start_s"],
            rec["registered"],
            rec["points"],
            origin,
            s.estimate_clock,
        ),
        [out / "sfm" / "enu", out / "frames.csv", out / "georegistration.json"],
    )
    den = st.run(
        "dense",
        {"model": out / "sfm" / "enu"},
        {"dense": s.dense.params(), "margin_m": s.crop_margin_m, "plot": asdict(plot)},
        lambda: stages.densify_plot(
            out / "sfm" / "enu",
            out / "frames",
            out,
            stages.plot_polygon_en_m(plot, origin),
            plot,
            s.crop_margin_m,
            s.dense,
            origin,
            st.progress,
        ),
        [out / "cloud.ply", out / "cloud.las"],
    )
    cfg = locate_config(plot, s.method)

    def do_locate():
        written = stages.locate_plants(out / "cloud.ply", cfg, out, st.progress)
        summary = Path(written["summary"])
        data = json.loads(summary.read_text())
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
        if stalk_px is not None:
            survey["stalk_px"] = round(stalk_px, 2)
        stages.add_survey(summary, survey, resolution_warnings(stalk_px))
        return {"written": written}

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
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    st = StageRunner(out, progress)
    st.run(
        "locate",
        {"cloud": Path(cloud)},
        {"config": asdict(cfg)},
        lambda: {"written": stages.locate_plants(Path(cloud), cfg, out, st.progress)},
        [out / "plants.csv", out / "summary.json"],
    )
    return [k for k, v in st.timings.items() if v > 0]
