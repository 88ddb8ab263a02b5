"""The flight log's format (DESIGN.md, "Flight log"), in one place: the columns of
`flight.csv`, which of them hold numbers, how a time and a number are written, and
how a time is read back. `mission.flightlog` writes with it, `processing.flight_log`
reads with it, and the simulated camera (`sitl.orbit_video`) writes a log with it.
"""

from __future__ import annotations

import math
from datetime import datetime, timezone

COLUMNS = (
    "time_utc",  # ISO 8601 UTC, milliseconds, "Z"
    "time_boot_ms",  # the vehicle's own clock
    "lat",  # degrees WGS84
    "lon",
    "alt_amsl",  # metres
    "alt_rel",  # metres above home
    "roll",  # degrees
    "pitch",
    "yaw",
    "gimbal_pitch",
    "gimbal_yaw",
    "vn",  # m/s north, east, down
    "ve",
    "vd",
    "battery_pct",
    "flight_mode",
    "event",  # events on the row where they happened, joined with '|'
)
TEXT_COLUMNS = ("time_utc", "flight_mode", "event")
NUMERIC = tuple(c for c in COLUMNS if c not in TEXT_COLUMNS)
EVENT_SEP = "|"


def utc_text(unix_s: float) -> str:
    """``time_utc`` as the log writes it: ISO 8601, milliseconds, ``Z``."""
    utc = datetime.fromtimestamp(unix_s, tz=timezone.utc)
    return utc.isoformat(timespec="milliseconds").replace("+00:00", "Z")


def utc_seconds(text: str | None) -> float:
    """``time_utc`` back to seconds since the epoch; NaN where absent or unreadable
    (a time without a zone is taken as UTC)."""
    if not text:
        return float("nan")
    try:
        d = datetime.fromisoformat(text.strip().replace("Z", "+00:00"))
    except ValueError:
        return float("nan")
    if d.tzinfo is None:
        d = d.replace(tzinfo=timezone.utc)
    return d.timestamp()


# decimals of each number column as written: 1 mm in latitude and longitude, 1 mm in
# altitude, 0.01° in angles, 1 cm/s in speed, 0.1 % of the battery
DECIMALS = {
    "lat": 8,
    "lon": 8,
    "alt_amsl": 3,
    "alt_rel": 3,
    "roll": 2,
    "pitch": 2,
    "yaw": 2,
    "gimbal_pitch": 2,
    "gimbal_yaw": 2,
    "vn": 2,
    "ve": 2,
    "vd": 2,
    "battery_pct": 1,
}


def row_cells(unix_s: float, time_boot_ms: int, values: dict) -> list[str]:
    """One row of flight.csv in COLUMNS order: the UTC time from ``unix_s``, the
    vehicle's clock, then ``values`` by column name (numbers with their DECIMALS,
    text as given); a column missing from ``values`` is left empty."""
    cells = [utc_text(unix_s), str(int(time_boot_ms))]
    for c in COLUMNS[2:]:
        v = values.get(c)
        cells.append(number_text(v, DECIMALS[c]) if c in DECIMALS else (v or ""))
    return cells


def number_text(v, decimals: int) -> str:
    """A number cell: fixed decimals, empty where there is no value."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return ""
    return f"{v:.{decimals}f}"
