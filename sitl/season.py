"""The plot through a season: the same seeded field on any day after planting.

Each plant of a laid-out field (sitl.field) gets its own story, drawn from the
field's seed: the day it emerges (most within a couple of days of one another, a
few late: a cold or crusted seedbed, a seed planted deep), a growth curve to its
mature height, and for a few the day it is lost (cutworm, hail, a wheel). `grow`
gives the field as it stands on one day: the plants that have emerged and are not
lost, at their height that day, with the weeds grown too. Plant ids are the laid-out
field's, so the truth of every date names the same plant the same way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from sitl.field import Field


@dataclass(frozen=True)
class Season:
    """How a maize stand comes up and grows. Days after planting (DAP)."""

    # maize needs about 100-120 growing degree days (°C) to emerge: 5-7 days in a
    # warm seedbed, with a day or so between the first and the last
    emergence_days: float = 6.0
    emergence_sd_days: float = 1.0
    late_rate: float = 0.06  # plants that come up late ...
    late_by_days: tuple[float, float] = (8.0, 20.0)  # ... by this much
    loss_rate: float = 0.05  # plants lost during the season ...
    loss_window_days: tuple[float, float] = (12.0, 70.0)  # ... between these days
    # height after emergence: a logistic curve to the plant's mature height, at
    # half of it 45 days after emergence, 10 days its scale: about 5 cm at V2
    # (two weeks after planting) and 1.5 m of 2.2 m by V12 (two months)
    half_height_days: float = 45.0
    scale_days: float = 10.0
    vigour_sd: float = 0.08  # plant to plant spread of the growth rate
    weed_emergence_days: float = 10.0  # weeds come up after the crop ...
    weed_growth_days: float = 30.0  # ... and reach their size over this long
    min_height_m: float = 0.01  # a plant shorter than this is still below ground


@dataclass(frozen=True)
class Story:
    """One plant's season."""

    plant_id: int
    emergence_day: float
    lost_day: float  # math.inf: never lost
    mature_height_m: float
    vigour: float  # growth rate relative to the field's

    def late(self, season: Season) -> bool:
        return self.emergence_day >= season.emergence_days + season.late_by_days[0] / 2

    def height_at(self, dap: float, season: Season) -> float:
        """Height over the soil on day ``dap`` (0 before emergence and once lost)."""
        if dap < self.emergence_day or dap >= self.lost_day:
            return 0.0
        t = (dap - self.emergence_day - season.half_height_days / self.vigour) / (
            season.scale_days / self.vigour
        )
        return self.mature_height_m / (1.0 + math.exp(-t))

    def present(self, dap: float, season: Season) -> bool:
        return self.height_at(dap, season) >= season.min_height_m


MATURE_HEIGHT_M = (2.0, 2.6)  # a grain hybrid's height at tasselling


def season_spec(spec):
    """A field spec whose plants grow to maize's mature height (a preset's heights
    are one date's)."""
    return spec.with_(height_m=MATURE_HEIGHT_M)


def stories(fld: Field, season: Season = Season()) -> dict[int, Story]:
    """Every plant's story, drawn from the field's seed (the same field, the same
    stories)."""
    rng = np.random.default_rng(fld.spec.seed + 7919)
    out = {}
    for p in fld.plants:
        e = rng.normal(season.emergence_days, season.emergence_sd_days)
        if rng.random() < season.late_rate:
            e += rng.uniform(*season.late_by_days)
        lost = (
            rng.uniform(*season.loss_window_days)
            if rng.random() < season.loss_rate
            else math.inf
        )
        lost = max(lost, e + 1.0) if math.isfinite(lost) else lost
        vigour = float(np.clip(rng.normal(1.0, season.vigour_sd), 0.7, 1.3))
        out[p.plant_id] = Story(
            p.plant_id, float(max(e, 3.0)), float(lost), p.height_m, vigour
        )
    return out


def grow(fld: Field, dap: float, season: Season = Season()) -> Field:
    """The field on day ``dap`` after planting: the plants standing, at their
    heights that day; the weeds as grown by then."""
    st = stories(fld, season)
    plants = []
    for p in fld.plants:
        s = st[p.plant_id]
        if s.present(dap, season):
            plants.append(replace(p, height_m=s.height_at(dap, season)))
    weed_f = np.clip(
        (dap - season.weed_emergence_days) / season.weed_growth_days, 0.0, 1.0
    )
    weeds = (
        tuple(replace(w, height_m=float(w.height_m * weed_f)) for w in fld.weeds)
        if weed_f > 0.1
        else ()
    )
    heights = [p.height_m for p in plants] or [season.min_height_m]
    spec = replace(fld.spec, height_m=(float(min(heights)), float(max(heights))))
    return replace(fld, spec=spec, plants=tuple(plants), weeds=weeds)
