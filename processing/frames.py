"""Key frames of an orbit video, each with its time and pose from the flight log
(DESIGN.md, "Frames"): `frames/` + `frames.csv`.

A frame's vehicle time is the recording's start in the log plus its video time
(plus ``offset_s``, the camera's start latency, which a later stage estimates).
Along the orbit the nose stays on the plot centre, so the unwrapped heading is the
angle round the orbit: frames are binned every ``spacing_deg`` of it and in each
bin the sharpest well-exposed frame is kept, unless it is still blurred (under
BLUR_FLOOR of the others' median sharpness). Where the log marks the orbit
(orbit_start, orbit_end), only frames flown on it are taken, not the lead-in.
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
BLUR_FLOOR = 0.35  # of the key frames' median sharpness


@dataclass(frozen=True)
class KeyFrame:
    index: int
    image: str  # file name in frames/
    video_time_s: float
    vehicle_time_s: float
    time_utc: str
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
    # the log at every frame's instant, once: heading unwrapped round the orbit
    times = start + offset_s + np.arange(info.frames) / info.fps
    lo, hi = track.orbit_part(start, stop)
    yaw = track.at(times)["yaw"]
    yaw[(times < lo) | (times > hi)] = np.nan  # the lead-in, the way out
    seen = np.isfinite(yaw)
    turned = np.full(info.frames, np.nan)
    if seen.any():
        unwrapped = np.degrees(np.unwrap(np.radians(yaw[seen])))
        turned[seen] = unwrapped - unwrapped[0]
    best: dict[int, tuple[float, int, float, np.ndarray]] = {}
    for k, _, img in frames(video):
        if k >= info.frames or not np.isfinite(turned[k]):
            continue
        luma, clipped = exposure(img)
        if not (LUMA_RANGE[0] < luma < LUMA_RANGE[1]) or clipped > MAX_CLIPPED:
            continue
        b = int(np.floor(turned[k] / spacing_deg))
        s = sharpness(img)
        if b not in best or s > best[b][0]:
            best[b] = (s, k, luma, img)
        if progress:
            progress(k + 1, info.frames)
    if best:  # a bin's best that is still far blurrier than the rest: motion blur
        floor = BLUR_FLOOR * float(np.median([v[0] for v in best.values()]))
        best = {b: v for b, v in best.items() if v[0] >= floor}
    if not best:
        raise VideoError(
            f"{video}: no usable frame (all dark, bright or outside the log)"
        )
    return _write(video, track, out_dir, start + offset_s, info.fps, best)


def _write(video, track, out_dir, t0, fps, best) -> list[KeyFrame]:
    import cv2

    img_dir = out_dir / "frames"
    img_dir.mkdir(parents=True, exist_ok=True)
    chosen = [best[b] for b in sorted(best)]
    for _, k, _, img in chosen:
        name = f"{k:06d}.jpg"
        with atomic_path(img_dir / name) as tmp:
            if not cv2.imwrite(str(tmp), img, [cv2.IMWRITE_JPEG_QUALITY, 95]):
                raise VideoError(f"{img_dir / name}: could not be written")
    keys = place(
        track,
        [(k, f"{k:06d}.jpg", k / fps, s, luma) for s, k, luma, _ in chosen],
        t0,
    )
    write_table(out_dir / "frames.csv", keys)
    return keys


def place(track: FlightTrack, frames_: list[tuple], t0_s: float) -> list[KeyFrame]:
    """Key frames (index, image, video_time_s, sharpness, luma) at vehicle time
    ``t0_s`` + video time, with the log interpolated there (once for all)."""
    t = t0_s + np.array([f[2] for f in frames_], float)
    at = track.at(t)
    keys = []
    for i, (k, name, vt, s, luma) in enumerate(frames_):
        pose = {c: float(v[i]) for c, v in at.items()}
        keys.append(
            KeyFrame(
                int(k),
                name,
                float(vt),
                float(t[i]),
                _iso(pose.get("utc_s", float("nan"))),
                *(
                    pose[c]
                    for c in (
                        "lat",
                        "lon",
                        "alt_amsl",
                        "alt_rel",
                        "roll",
                        "pitch",
                        "yaw",
                        "gimbal_pitch",
                        "gimbal_yaw",
                    )
                ),
                float(s),
                float(luma),
            )
        )
    return keys


def _iso(utc_s: float) -> str:
    from processing.flight_log_format import utc_text

    return utc_text(utc_s) if np.isfinite(utc_s) else ""


def write_table(path: Path, keys: list[KeyFrame]) -> Path:
    """frames.csv (DESIGN.md): one row per key frame."""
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
    return write_text(path, buf.getvalue())
