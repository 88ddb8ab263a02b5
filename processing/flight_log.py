"""The flight log in (DESIGN.md, "Flight log"): `flight.csv` as `survey plot`
writes it, read into arrays in vehicle time, checked, and interpolated: the pose of
the vehicle and gimbal at any instant, and the windows in which video was recorded.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mission.flightlog import COLUMNS
from processing.errors import FlightLogError

# the format is the one `survey plot` writes (mission.flightlog): its number columns
NUMERIC = tuple(c for c in COLUMNS if c not in ("time_utc", "flight_mode", "event"))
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

    def video_windows(self) -> list[tuple[float, float]]:
        """(start, stop) vehicle times of each recording, in order."""
        starts, stops = self.event_times("video_start"), self.event_times("video_stop")
        if not starts:
            raise FlightLogError(
                f"{self.path}: no video_start event: no video was recorded"
            )
        wins = []
        for s in starts:
            after = [x for x in stops if x > s]
            wins.append((s, after[0] if after else float(self.time_s[-1])))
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
        for e in (r["event"] or "").split("|")
        if e
    )
    return FlightTrack(path, t, values, events)


def covers(track: FlightTrack, start_s: float, duration_s: float) -> bool:
    return (
        track.time_s[0] <= start_s and start_s + duration_s <= track.time_s[-1] + 1e-6
    )
