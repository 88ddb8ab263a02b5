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


def number_text(v, decimals: int) -> str:
    """A number cell: fixed decimals, empty where there is no value."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return ""
    return f"{v:.{decimals}f}"
