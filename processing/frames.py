"""Key frames of an orbit video, each with its time and pose from the flight log
(DESIGN.md, "Frames"): `frames/` + `frames.csv`.

A frame's vehicle time is the recording's start in the log plus its video time
(plus ``offset_s``, the camera's start latency, which a later stage estimates).
Along the orbit the nose stays on the plot centre, so the unwrapped heading is the
angle round the orbit: frames are binned every ``spacing_deg`` of it and in each
bin the sharpest well-exposed frame is kept.
"""

from __future__ import annotations

import csv
import io
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from processing.atomic import atomic_path, write_text
from processing.errors import VideoError
from processing.flight_log import FlightTrack
from processing.video import exposure, frames, probe, sharpness

LUMA_RANGE = (0.08, 0.92)
MAX_CLIPPED = 0.05


@dataclass(frozen=True)
class KeyFrame:
    index: int
    image: str  # file name in frames/
    video_time_s: float
    vehicle_time_s: float
    lat: float
    lon: float
    alt_amsl: float
    alt_rel: float
    roll: float
    pitch: float
    yaw: float
    gimbal_pitch: float
    gimbal_yaw: float
    sharpness: float
    luma: float


def select(
    video: str | Path,
    track: FlightTrack,
    out_dir: str | Path,
    spacing_deg: float = 3.0,
    offset_s: float = 0.0,
    window: int = 0,
    progress=None,
) -> list[KeyFrame]:
    """Choose, write and return the key frames of recording ``window``."""
    video, out_dir = Path(video), Path(out_dir)
    info = probe(video)
    start, stop = track.video_windows()[window]
    if info.duration_s > (stop - start) + 2.0:
        raise VideoError(
            f"{video}: {info.duration_s:.1f} s of video, but the log has "
            f"{stop - start:.1f} s of recording: not this flight's video?"
        )
    best: dict[int, tuple[float, int, float, np.ndarray]] = {}
    yaw0 = None
    for k, tv, img in frames(video):
        t = start + offset_s + tv
        at = track.at(t)
        if not np.isfinite(at["yaw"][0]):
            continue
        yaw = float(at["yaw"][0])
        if yaw0 is None:
            yaw0, last = yaw, yaw
        else:
            last = last + ((yaw - last + 180) % 360 - 180)  # unwrap along the orbit
        luma, clipped = exposure(img)
        if not (LUMA_RANGE[0] < luma < LUMA_RANGE[1]) or clipped > MAX_CLIPPED:
            continue
        b = int(np.floor((last - yaw0) / spacing_deg))
        s = sharpness(img)
        if b not in best or s > best[b][0]:
            best[b] = (s, k, luma, img)
        if progress:
            progress(k + 1, info.frames)
    if not best:
        raise VideoError(
            f"{video}: no usable frame (all dark, bright or outside the log)"
        )
    return _write(video, track, out_dir, start + offset_s, info.fps, best)


def _write(video, track, out_dir, t0, fps, best) -> list[KeyFrame]:
    import cv2

    img_dir = out_dir / "frames"
    img_dir.mkdir(parents=True, exist_ok=True)
    keys = []
    for b in sorted(best):
        s, k, luma, img = best[b]
        name = f"{k:06d}.jpg"
        with atomic_path(img_dir / name) as tmp:
            if not cv2.imwrite(str(tmp), img, [cv2.IMWRITE_JPEG_QUALITY, 95]):
                raise VideoError(f"{img_dir / name}: could not be written")
        t = t0 + k / fps
        at = {c: float(v[0]) for c, v in track.at(t).items()}
        keys.append(
            KeyFrame(
                k,
                name,
                k / fps,
                t,
                at["lat"],
                at["lon"],
                at["alt_amsl"],
                at["alt_rel"],
                at["roll"],
                at["pitch"],
                at["yaw"],
                at["gimbal_pitch"],
                at["gimbal_yaw"],
                s,
                luma,
            )
        )
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(asdict(keys[0])), lineterminator="\n")
    w.writeheader()
    for kf in keys:
        w.writerow(
            {
                c: (
                    f"{v:.8f}"
                    if c in ("lat", "lon")
                    else f"{v:.4f}"
                    if isinstance(v, float)
                    else v
                )
                for c, v in asdict(kf).items()
            }
        )
    write_text(out_dir / "frames.csv", buf.getvalue())
    return keys
