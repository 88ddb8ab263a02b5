"""A family of plots to fly and film, not one: every seed draws a plot and its day.

The plot (`mission.plot.Plot`, as a farmer's GeoJSON gives it): growth stage V2 to
V12 (5 cm to 1.5 m; the stalk thickens from 5 mm to 2.5 cm with it), rows 0.38 to
1.0 m apart at any azimuth, seeds 0.10 to 0.30 m apart, 3x3 m to 20x20 m. The day
(`FieldDay`): misses and doubles, weeds, the soil's colour and its crop residue, the sun
high or low from any azimuth or an overcast sky, and the wind that moves the leaves a
little between frames. ``family_plot(seed)`` is the one entry point; the same seed
gives the same plot and day.

Seeds 0-1999 are for development; 2000-2099 is the held-out range the video-to-map
accuracy is reported on (benchmarks/e2e_bench.py) and that no rule is tuned on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mission.orbit import LocalFrame
from mission.plot import Plot
from sitl.field_io import DEFAULT_HOME

HELD_OUT = range(2000, 2100)

# Soils as they look dry in daylight, linear RGB: a red-brown loam (the default
# world's), a dark prairie mollisol, a pale silt, a red ferralsol, a grey clay.
SOILS = (
    (0.40, 0.30, 0.21),
    (0.20, 0.16, 0.12),
    (0.52, 0.45, 0.36),
    (0.48, 0.25, 0.14),
    (0.34, 0.33, 0.30),
)


@dataclass(frozen=True)
class FieldDay:
    """What a field is like on the day it is flown, beyond the plot's crop values."""

    miss_rate: float = 0.06  # seed positions with no plant
    double_rate: float = 0.04  # seed positions with a second plant
    weeds_per_m2: float = 0.6
    soil_rgb: tuple[float, float, float] = SOILS[0]
    residue_cover: float = 0.0  # of the soil, under last season's stalks and leaves
    sun_azimuth_deg: float = 200.0
    sun_elevation_deg: float = 55.0
    overcast: bool = False  # diffuse sky light, no cast shadows
    wind_m: float = 0.0  # sway of a 1 m leaf tip, metres (gusts between frames)


def _v_stage(rng) -> tuple[int, float, float]:
    """A leaf stage V2-V12, the crop's height then and its stalk's diameter. The
    height rises slowly through the first leaves and then fast (5 cm at V2, about
    0.4 m at V6, 1.5 m at V12); the stalk thickens by about 2.5 mm a leaf, from 5 mm
    at V2 to 2.5 cm by V10 (agronomic growth-stage guides)."""
    v = int(rng.integers(2, 13))
    height = 0.05 + (1.5 - 0.05) * ((v - 2) / 10) ** 1.5
    stalk = float(np.clip(0.0025 * v, 0.005, 0.025) * rng.uniform(0.85, 1.1))
    return v, float(height), stalk


def family_plot(seed: int) -> tuple[Plot, FieldDay]:
    """The plot and the day of ``seed``."""
    rng = np.random.default_rng([seed, 4242])
    stage_v, height, stalk = _v_stage(rng)
    row = float(rng.uniform(0.38, 1.0))
    seed_sp = float(rng.uniform(0.10, 0.30))
    length = float(rng.uniform(3.0, 20.0))
    width = float(np.clip(rng.uniform(3.0, 20.0), 2.2 * row, None))
    rows = max(2, int(round(width / row)))
    width = rows * row
    stalk = min(stalk, 0.5 * seed_sp)
    az = float(rng.uniform(0.0, 180.0))
    # the plot 40 m plus its own size north of the launch point
    home_lat, home_lon, _ = DEFAULT_HOME
    frame = LocalFrame(home_lat, home_lon)
    centre = frame.to_geo(0.0, 40.0 + math.hypot(length, width))
    c = LocalFrame(*centre)
    a = math.radians(az)
    u = np.array([math.sin(a), math.cos(a)])  # along the rows
    v = np.array([math.cos(a), -math.sin(a)])  # across them
    ring = []
    for s, t in ((-1, -1), (1, -1), (1, 1), (-1, 1), (-1, -1)):
        e, n = s * length / 2 * u + t * width / 2 * v
        lat, lon = c.to_geo(float(e), float(n))
        ring.append((round(lon, 9), round(lat, 9)))
    plot = Plot(
        name=f"family-{seed}-V{stage_v}",
        crop="maize",
        boundary_lon_lat_deg=tuple(ring),
        row_spacing_m=round(row, 3),
        seed_spacing_m=round(seed_sp, 3),
        stalk_diameter_m=round(stalk, 4),
        row_azimuth_deg=round(az, 2),
        rows=rows,
        crop_height_m=round(height, 3),
    )
    overcast = bool(rng.random() < 0.25)
    day = FieldDay(
        miss_rate=float(rng.uniform(0.0, 0.15)),
        double_rate=float(rng.uniform(0.0, 0.08)),
        weeds_per_m2=float(rng.choice([0.0, rng.uniform(0.2, 4.0)])),
        soil_rgb=SOILS[int(rng.integers(0, len(SOILS)))],
        residue_cover=float(rng.choice([0.0, rng.uniform(0.05, 0.4)])),
        sun_azimuth_deg=float(rng.uniform(0.0, 360.0)),
        sun_elevation_deg=float(rng.uniform(20.0, 70.0)),
        overcast=overcast,
        wind_m=float(rng.uniform(0.0, 0.04)),
    )
    return plot, day
