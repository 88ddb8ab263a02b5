"""The flight log in (DESIGN.md, "Flight log"): `flight.csv` as `survey plot`
writes it, read into arrays in vehicle time, checked, and interpolated: the pose of
the vehicle and gimbal at any instant, and the windows in which video was recorded.
"""

from __future__ import annotations

import csv
import datetime as dt
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from processing.errors import FlightLogError
from processing.flight_log_format import EVENT_SEP, NUMERIC, utc_seconds

ORBIT_PAD_S = 0.5  # frames kept either side of the logged orbit (its telemetry lags)
REQUIRED = ("time_boot_ms", "lat", "lon", "alt_amsl", "alt_rel", "yaw", "event")
MIN_RATE_HZ = 5.0


@dataclass(frozen=True)
class FlightTrack:
    path: Path
    time_s: np.ndarray  # vehicle time since boot
    values: dict[str, np.ndarray]  # NUMERIC columns (NaN where empty)
    events: tuple[tuple[float, str], ...]

    def at(self, t_s: float | np.ndarray) -> dict[str, np.ndarray]:
        """Every numeric column at these instants (yaw and gimbal yaw unwrapped
        before interpolating; NaN outside the log)."""
        t = np.atleast_1d(np.asarray(t_s, float))
        out = {}
        for k, v in self.values.items():
            ok = np.isfinite(v)
            if ok.sum() < 2:
                out[k] = np.full(t.shape, np.nan)
                continue
            tt, vv = self.time_s[ok], v[ok]
            if k in ("yaw", "gimbal_yaw"):
                vv = np.degrees(np.unwrap(np.radians(vv)))
            r = np.interp(t, tt, vv, left=np.nan, right=np.nan)
            out[k] = r % 360.0 if k in ("yaw", "gimbal_yaw") else r
        return out

    def event_times(self, name: str) -> list[float]:
        return [t for t, e in self.events if e == name]

    def orbit_part(self, start_s: float, stop_s: float) -> tuple[float, float]:
        """The part of the recording ``start_s``..``stop_s`` flown on the orbit, where
        the log marks it (orbit_start, orbit_end events); else the whole recording.
        The lead-in to the orbit is filmed too, turning and accelerating: its frames
        are blurred and off the circle."""
        lo = [t for t in self.event_times("orbit_start") if start_s - 1 <= t <= stop_s]
        hi = [t for t in self.event_times("orbit_end") if start_s <= t <= stop_s + 1]
        a = max(start_s, lo[0] - ORBIT_PAD_S) if lo else start_s
        b = min(stop_s, hi[-1] + ORBIT_PAD_S) if hi else stop_s
        return (a, b) if b > a else (start_s, stop_s)

    def video_windows(self) -> list[tuple[float, float]]:
        """(start, stop) vehicle times of each recording, in order."""
        starts, stops = self.event_times("video_start"), self.event_times("video_stop")
        if not starts:
            raise FlightLogError(
                f"{self.path}: no video_start event: no video was recorded"
            )
        # the camera's own account of when each recording began, where it gave one
        cam = []
        for t, e in self.events:
            if e.startswith("camera_start_ms="):
                try:
                    cam.append((t, int(e.split("=", 1)[1]) / 1000.0))
                except ValueError:
                    raise FlightLogError(
                        f"{self.path}: event {e!r}: not a time in milliseconds"
                    ) from None
        wins = []
        for k, s in enumerate(starts):
            after = [x for x in stops if x > s]
            stop = after[0] if after else float(self.time_s[-1])
            nxt = starts[k + 1] if k + 1 < len(starts) else float("inf")
            said = [c for t, c in cam if s <= t < nxt and s - 5.0 <= c <= stop]
            wins.append((float(np.median(said)) if said else s, stop))
        return wins


def read_flight_log(path: str | Path) -> FlightTrack:
    path = Path(path)
    if not path.exists():
        raise FlightLogError(f"{path}: no such file")
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise FlightLogError(f"{path}: not a CSV flight log ({e})") from None
    if not rows:
        raise FlightLogError(f"{path}: no samples")
    missing = [c for c in REQUIRED if c not in rows[0]]
    if missing:
        raise FlightLogError(f"{path}: missing columns {', '.join(missing)}")
    values = {}
    for c in NUMERIC:
        col = np.full(len(rows), np.nan)
        for i, r in enumerate(rows):
            v = (r.get(c) or "").strip()
            if v:
                try:
                    col[i] = float(v)
                except ValueError:
                    raise FlightLogError(
                        f"{path}: row {i + 2}: {c} is not a number: {v!r}"
                    ) from None
        values[c] = col
    values["utc_s"] = np.array([utc_seconds(r.get("time_utc")) for r in rows])
    t = values.pop("time_boot_ms") / 1000.0
    if not np.isfinite(t).all():
        raise FlightLogError(f"{path}: rows without time_boot_ms")
    if np.any(np.diff(t) < 0):
        k = int(np.argmax(np.diff(t) < 0)) + 3
        raise FlightLogError(f"{path}: row {k}: time goes backwards")
    if len(t) > 1:
        rate = 1.0 / max(float(np.median(np.diff(t))), 1e-6)
        if rate < MIN_RATE_HZ:
            raise FlightLogError(
                f"{path}: {rate:.1f} samples a second, under the {MIN_RATE_HZ:g} Hz needed"
            )
    events = tuple(
        (float(t[i]), e)
        for i, r in enumerate(rows)
        for e in (r["event"] or "").split(EVENT_SEP)
        if e
    )
    return FlightTrack(path, t, values, events)


def covers(track: FlightTrack, start_s: float, duration_s: float) -> bool:
    return (
        track.time_s[0] <= start_s and start_s + duration_s <= track.time_s[-1] + 1e-6
    )


_SRT_FIELD = re.compile(r"([a-z_]+)\s*:\s*(-?[0-9.]+)", re.I)
_SRT_TIME = re.compile(r"(\d\d):(\d\d):(\d\d)[,.](\d{3})\s*-->")


def read_dji_srt(path: str | Path) -> FlightTrack:
    """A DJI subtitle track (``.SRT`` beside the video: one cue per frame with
    ``[latitude: ..] [longitude: ..] [rel_alt: .. abs_alt: ..]`` and, on some models,
    ``gb_yaw``/``gb_pitch``) as a FlightTrack whose clock is the video's own: the
    recording starts at 0. Without a gimbal yaw the heading is the bearing to the
    centre of the circle the positions fit (the orbit's nose-in heading)."""
    path = Path(path)
    if not path.is_file():
        raise FlightLogError(f"{path}: no such file")
    try:
        text = path.read_text(errors="replace")
    except OSError as e:
        raise FlightLogError(f"{path}: cannot be read ({e})") from None
    rows = []
    for cue in re.split(r"\n\s*\n", text.replace("\r", "")):
        m = _SRT_TIME.search(cue)
        if not m:
            continue
        h, mi, s, ms = (int(g) for g in m.groups())
        f = {k.lower(): float(v) for k, v in _SRT_FIELD.findall(cue[m.end() :])}
        if "latitude" in f and "longitude" in f:
            rows.append((h * 3600 + mi * 60 + s + ms / 1000.0, f))
    if len(rows) < 2:
        raise FlightLogError(
            f"{path}: no DJI telemetry cues (latitude/longitude per frame)"
        )
    t = np.array([r[0] for r in rows])
    col = lambda k: np.array([r[1].get(k, np.nan) for r in rows])  # noqa: E731
    lat, lon = col("latitude"), col("longitude")
    values = {c: np.full(len(t), np.nan) for c in NUMERIC if c != "time_boot_ms"}
    values.update(
        lat=lat,
        lon=lon,
        alt_rel=col("rel_alt"),
        alt_amsl=col("abs_alt"),
        gimbal_pitch=col("gb_pitch"),
        gimbal_yaw=col("gb_yaw"),
        utc_s=np.full(len(t), np.nan),
    )
    yaw = values["gimbal_yaw"]
    if not np.isfinite(yaw).all():
        yaw = _nose_in_heading(lat, lon)
    values["yaw"] = yaw % 360.0
    events = ((float(t[0]), "video_start"), (float(t[-1]), "video_stop"))
    return FlightTrack(path, t, values, events)


def _nose_in_heading(lat: np.ndarray, lon: np.ndarray) -> np.ndarray:
    """Degrees from north towards the centre of the circle fitted to the track."""
    e = (lon - lon.mean()) * 111_320.0 * np.cos(np.radians(lat.mean()))
    n = (lat - lat.mean()) * 110_540.0
    a = np.column_stack([2 * e, 2 * n, np.ones_like(e)])
    (ce, cn, _), *_ = np.linalg.lstsq(a, e * e + n * n, rcond=None)
    return np.degrees(np.arctan2(ce - e, cn - n))


def flight_date(path: str | Path) -> dt.date | None:
    """The UTC date of a flight.csv's first timed sample; None where it has none (or
    is not our flight log)."""
    path = Path(path)
    if path.suffix.lower() != ".csv":
        return None
    try:
        with open(path, newline="") as fh:
            for row in csv.DictReader(fh):
                if (row.get("time_utc") or "").strip():
                    unix_s = utc_seconds(row["time_utc"])
                    if not np.isfinite(unix_s):
                        return None
                    return dt.datetime.fromtimestamp(unix_s, dt.timezone.utc).date()
    except (OSError, csv.Error):
        return None
    return None
