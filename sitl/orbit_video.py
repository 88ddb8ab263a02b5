"""A survey's files without flying it: the video an ideal orbit films of the plot's
simulated field, its flight log, the plot, the camera and the truth.

`python -m sitl orbit-video PLOT -o DIR` (and the processing tests) use it where a
whole simulated flight would be slower than what is being tested: the video is a
real MP4 (mp4v), the log is `flight.csv` in mission.flightlog's format at 10 Hz
with a ``video_start``/``video_stop`` pair, the truth is the SD card's. GPS noise
and a common GPS offset can be added to the logged positions; the camera's start
latency shifts the video against the log as on the vehicle.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import asdict, dataclass
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from mission.camera import CAMERAS
from mission.orbit import LocalFrame
from mission.plot import Plot, plot_geojson
from processing.atomic import write_text
from processing.flight_log_format import COLUMNS, row_cells


@dataclass(frozen=True)
class OrbitVideo:
    radius_m: float = 9.6
    alt_m: float = 10.0
    aim_m: float = 0.4  # the camera looks at the plot centre this high
    frame_size: tuple[int, int] = (640, 360)
    fps: float = 10.0
    seconds: float = 12.0  # one lap
    latency_s: float = 0.2  # the camera starts this late after video_start
    camera_reports: bool = True  # the log has the camera's own start (capture status)
    gps_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gps_noise_m: float = 0.0  # the wander about the offset (as sitl.sensors.Gps)
    gps_walk_s: float = 60.0
    home_alt_amsl_m: float = 240.0
    seed: int = 0
    days_after_planting: float | None = None  # the plot's field on that day


def _render_one(args):
    plot, world_seed, dap, w, h, pose, k = args
    global _WORLD
    from sitl.camera import Intrinsics, render
    from sitl.world import World

    if _WORLD is None or _WORLD[0] != (plot, world_seed, dap):
        _WORLD = ((plot, world_seed, dap), World(plot, world_seed, dap))
    return render(_WORLD[1], Intrinsics(w, h), pose, rng=np.random.default_rng(k))


_WORLD = None


def make(
    plot: Plot, out: str | Path, o: OrbitVideo = OrbitVideo(), workers: int = 2
) -> dict:
    """Write DIR/sd/DCIM/100MEDIA/VID_0001.MP4, DIR/sd/truth/, DIR/survey/flight.csv,
    plot.geojson and camera.json; returns their paths."""
    import cv2

    from sitl.camera import Pose
    from sitl.world import World, write_truth

    out = Path(out)
    frame = LocalFrame(*plot.centre_lat_lon_deg)
    w, h = o.frame_size
    n = int(round(o.seconds * o.fps))
    pitch = -math.degrees(math.atan2(o.alt_m - o.aim_m, o.radius_m))
    rate = 360.0 / o.seconds

    def state(t):  # the vehicle at time t since video start (the orbit's angle)
        a = math.radians(rate * t)
        e, nn = o.radius_m * math.sin(a), o.radius_m * math.cos(a)
        yaw = (math.degrees(math.atan2(-e, -nn))) % 360
        return e, nn, yaw

    poses = []
    for k in range(n):
        e, nn, yaw = state(o.latency_s + k / o.fps)
        poses.append(Pose((e, nn, o.alt_m), yaw, pitch, 0.0, rate))
    jobs = [
        (plot, o.seed, o.days_after_planting, w, h, p, k) for k, p in enumerate(poses)
    ]
    if workers > 1:
        import multiprocessing as mp

        from processing.lifetime import exit_with_parent

        with mp.get_context("spawn").Pool(workers, exit_with_parent) as pool:
            images = pool.map(_render_one, jobs, chunksize=4)
    else:
        images = [_render_one(j) for j in jobs]
    media = out / "sd" / "DCIM" / "100MEDIA"
    media.mkdir(parents=True, exist_ok=True)
    video = media / "VID_0001.MP4"
    tmp = media / ".VID_0001.tmp.mp4"
    vw = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), o.fps, (w, h))
    for img in images:
        vw.write(img)
    vw.release()
    tmp.replace(video)
    write_truth(World(plot, o.seed, o.days_after_planting), out / "sd")

    # the log: 10 Hz from 2 s before the recording to 2 s after it
    survey = out / "survey"
    survey.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(o.seed + 7)
    boot0, t_video = 20.0, 22.0
    t_end = t_video + o.seconds + 2.0
    utc0 = datetime(2026, 6, 20, 15, 0, 0, tzinfo=timezone.utc).timestamp()
    buf = io.StringIO()
    wr = csv.writer(buf, lineterminator="\n")
    wr.writerow(COLUMNS)
    a = math.exp(-0.1 / o.gps_walk_s)
    walk = rng.normal(0, o.gps_noise_m, 3)
    for tb in np.arange(boot0, t_end + 1e-9, 0.1):
        e, nn, yaw = state(tb - t_video)
        walk = a * walk + o.gps_noise_m * math.sqrt(1 - a * a) * rng.normal(size=3)
        pe, pn, pu = np.array([e, nn, o.alt_m]) + np.array(o.gps_offset_m) + walk
        lat, lon = frame.to_geo(pe, pn)
        event = ""
        if abs(tb - t_video) < 0.05:
            event = "video_start"
        elif abs(tb - (t_video + o.seconds)) < 0.05:
            event = "video_stop"
        elif o.camera_reports and t_video < tb < t_video + o.seconds:
            if abs((tb - t_video) - round(tb - t_video)) < 0.05:  # once a second
                event = f"camera_start_ms={int(round((t_video + o.latency_s) * 1000))}"
        wr.writerow(
            row_cells(
                utc0 + float(tb),
                int(round(tb * 1000)),
                {
                    "lat": lat,
                    "lon": lon,
                    "alt_amsl": o.home_alt_amsl_m + pu,
                    "alt_rel": pu,
                    "roll": 0.0,
                    "pitch": 0.0,
                    "yaw": yaw,
                    "gimbal_pitch": pitch,
                    "vn": 0.0,
                    "ve": 0.0,
                    "vd": 0.0,
                    "battery_pct": 90.0,
                    "flight_mode": "MISSION",
                    "event": event,
                },
            )
        )
    write_text(survey / "flight.csv", buf.getvalue())
    write_text(survey / "plot.geojson", json.dumps(plot_geojson(plot), indent=2) + "\n")
    cam = CAMERAS["sitl"]
    cam_d = asdict(cam) | {"width_px": w, "height_px": h, "fps": o.fps}
    write_text(survey / "camera.json", json.dumps(cam_d, indent=2) + "\n")
    return {
        "video": video,
        "flight_log": survey / "flight.csv",
        "plot": survey / "plot.geojson",
        "truth": out / "sd" / "truth" / "truth.geojson",
        "truth_csv": out / "sd" / "truth" / "truth.csv",
    }
