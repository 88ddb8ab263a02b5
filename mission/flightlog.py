"""The flight log processing needs (DESIGN.md, "Flight log"): `flight.csv`, a row
per position sample as the vehicle sent it (its own time stamp), events on the row
where they happened, flushed at least once a second so that a crash or an abort
loses at most the last second.
"""

from __future__ import annotations

import csv
import math
import os
import time
from pathlib import Path

from processing.flight_log_format import COLUMNS, EVENT_SEP, utc_text
from processing.flight_log_format import number_text as _fmt

FLUSH_S = 1.0


class FlightLog:
    def __init__(self, path: Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f = open(self.path, "w", newline="")
        self._w = csv.writer(self._f)
        self._w.writerow(COLUMNS)
        self._pending: list[str] = []
        self._last_flush = time.monotonic()
        self.rows = 0
        self.events: list[tuple[int, str]] = []
        self.gimbal = (math.nan, math.nan)  # pitch, yaw: commanded or reported
        self._opened = time.monotonic()

    def event(self, name: str) -> None:
        """Goes on the next row written (several join with '|')."""
        self._pending.append(name)

    def sample(self, t) -> None:
        """One row from the adapter's Telemetry. Until the vehicle's SYSTEM_TIME has
        come (a few seconds at most) rows wait; then the host clock stands in."""
        if t.utc_offset_ms is None and time.monotonic() - self._opened < 3.0:
            return
        if t.utc_offset_ms is not None:
            unix_ms = t.utc_offset_ms + t.time_boot_ms
        else:
            unix_ms = time.time() * 1000.0
        ev = EVENT_SEP.join(self._pending)
        if ev:
            self.events.append((t.time_boot_ms, ev))
        self._pending = []
        self._w.writerow(
            (
                utc_text(unix_ms / 1000.0),
                t.time_boot_ms,
                _fmt(t.lat, 8),
                _fmt(t.lon, 8),
                _fmt(t.alt_amsl, 3),
                _fmt(t.alt_rel, 3),
                _fmt(t.roll, 2),
                _fmt(t.pitch, 2),
                _fmt(t.yaw, 2),
                _fmt(self.gimbal[0], 2),
                _fmt(self.gimbal[1], 2),
                _fmt(t.vn, 2),
                _fmt(t.ve, 2),
                _fmt(t.vd, 2),
                _fmt(t.battery_pct, 1),
                t.mode,
                ev,
            )
        )
        self.rows += 1
        now = time.monotonic()
        if now - self._last_flush >= FLUSH_S:
            self.flush()

    def flush(self) -> None:
        self._f.flush()
        os.fsync(self._f.fileno())
        self._last_flush = time.monotonic()

    def close(self, last=None) -> None:
        """Flush and close; events still pending go on a last row of ``last``."""
        if self._pending and last is not None and not self._f.closed:
            self.sample(last)
        if not self._f.closed:
            self.flush()
            self._f.close()


def read_log(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))
