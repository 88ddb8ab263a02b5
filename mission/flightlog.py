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

from processing.flight_log_format import COLUMNS, EVENT_SEP, row_cells

FLUSH_S = 1.0
# the log's columns that the adapter's Telemetry holds under the same name
NUMBER_FIELDS = (
    "lat",
    "lon",
    "alt_amsl",
    "alt_rel",
    "roll",
    "pitch",
    "yaw",
    "vn",
    "ve",
    "vd",
    "battery_pct",
)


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
        values = {c: getattr(t, c) for c in NUMBER_FIELDS}
        values.update(
            gimbal_pitch=self.gimbal[0],
            gimbal_yaw=self.gimbal[1],
            flight_mode=t.mode,
            event=ev,
        )
        self._w.writerow(row_cells(unix_ms / 1000.0, t.time_boot_ms, values))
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
