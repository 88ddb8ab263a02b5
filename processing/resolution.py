"""Whether a survey's video can show the stalks the map is made of: the stalk's
width in pixels, from the camera's focal length in pixels and its distance to the
plot while filming. Pure: a flight track, the plot and the lens in, a number out.
"""

from __future__ import annotations

import numpy as np

from processing.errors import FlightLogError
from processing.flight_log import FlightTrack
from processing.georef import wgs84_to_enu
from processing.survey_params import PlotInfo

# Pixels a stalk must span to be found. Below two samples across, the stalk
# aliases into its background (Nyquist): SIFT and stereo lose it, and the stem
# finder's cylinders are not there to vote for. Measured at the plot centre's
# distance: every plant is seen from about half the orbit at least that close.
STALK_PX_MIN = 2.0


def stalk_pixels(
    track: FlightTrack, plot: PlotInfo, fx_px: float, origin
) -> float | None:
    """How many pixels the plot's stalk spans while filming: its diameter over the
    ground resolution at the camera's median distance from the plot centre (at
    half the crop's height, where the orbit aims). ``origin`` is the map's
    (stages.enu_origin). None without a usable track."""
    try:
        t0, t1 = track.video_windows()[0]
    except FlightLogError:  # a log without recording events: all of it
        t0, t1 = -np.inf, np.inf
    sel = (track.time_s >= t0) & (track.time_s <= t1)
    v = {k: track.values[k][sel] for k in ("lat", "lon", "alt_rel")}
    ok = np.isfinite(v["lat"]) & np.isfinite(v["lon"]) & np.isfinite(v["alt_rel"])
    if ok.sum() < 2:
        return None
    lla = np.column_stack([v["lat"][ok], v["lon"][ok], np.full(ok.sum(), origin[2])])
    en = wgs84_to_enu(lla, origin)[:, :2]
    up = v["alt_rel"][ok] - plot.crop_height_m / 2
    dist = float(np.median(np.sqrt((en**2).sum(axis=1) + up**2)))
    return plot.stalk_diameter_m * fx_px / max(dist, 0.1)


def resolution_warnings(stalk_px: float | None) -> list[str]:
    """The self-check's warning for a map made from unresolved video."""
    if stalk_px is None or stalk_px >= STALK_PX_MIN:
        return []
    return [
        f"the video does not resolve the stalks ({stalk_px:.1f} px across, "
        f"{STALK_PX_MIN:g} needed): stem positions and the stand count are unreliable"
    ]
