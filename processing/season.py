"""`survey season`: one plot's maps of several dates, each plant followed across them.

1. **Register** each map to the plants already followed (rigidly, in the plane: the
   GPS puts each flight's map somewhere else by a metre or two, and turns it a little).
   The turn comes from the rows' directions; the shift from a vote of every pair of
   plants within ``SEARCH_M``: the true shift is the one most plants agree on (a shift
   by a row or a seed spacing loses the plot's edge rows and the seeding's irregular
   spacing). It is refined by least squares on the pairs it matches.
2. **Match** one-to-one (the Hungarian assignment) within a gate of half a seed
   spacing: the assignment keeps a double's two plants apart. A plant of the new map matched to none starts a
   new season id.
3. **Read each plant's story**: found on a date, or missing; missing before it is first
   found is "not yet emerged" (a late emerger when an earlier map saw that place),
   missing after it was last found is "lost", and missing between two finds is "missed"
   (the map's miss, not the plant's). Where a survey folder has its cloud, a plant
   missing from a map is looked for in that map's cloud: vegetation standing at its
   place makes it "missed" (the map missed it), not lost nor late.

Pure functions over arrays and dataclasses. What the season says (growth rates, the
summary) is processing.season_summary; reading the maps is processing.season_io,
writing the outputs processing.season_outputs.
"""

from __future__ import annotations

import datetime as dt
import enum
import math
from dataclasses import dataclass, field

import numpy as np

from processing.errors import ProcessingError
from processing.season_register import Registration, pairs, register, row_angle

GATE_SEED_SPACINGS = 0.5  # a match is nearer than this many seed spacings: half
# way to the next seed; the one-to-one assignment, not the gate, keeps a double's
# two plants apart (a seedling's stem is placed to a few cm, and moves as it grows)
PRESENT_ABOVE_M = 0.02  # vegetation in a cloud: points this far over the local soil
# ... up to half the plants' median height, within these bounds: the stalk below
# the lowest leaves (maize's lowest leaves spread from 10-20 cm up once it is past
# V6, a seedling's within its few centimetres)
PRESENT_BAND_MIN_M = 0.04
PRESENT_BAND_MAX_M = 0.15
PRESENT_RADIUS_SEED_SPACINGS = 0.25  # ... within this of the plant's place
PRESENT_CORE_SEED_SPACINGS = 0.1  # ... or within this: a tall plant's whorl (its
# leaves' sheaths about the stalk, a few cm across) rather than its leaves
PRESENT_COLUMN_BIN_M = 0.02  # ... or the heights its points fill, in bins this
# tall: a stalk seen from the side fills every bin up its band, a leaf crossing a
# disc over a gap one or two (its thickness and the cloud's noise, a cm or two)
PRESENT_COLUMN_TOP_M = 0.3  # ... the stalk's lowest 30 cm: its first internodes,
# bare once a maize plant is past V8 (its lowest leaves die and drop) and under
# the arch of its own and its neighbours' leaves
SHRINK = 0.5  # a maize plant grows: a find under half a plant's height on an
# earlier date (less a map's height error) is something else where it stood (a
# weed, a neighbour's leaf, a double's stunted twin) ...
HEIGHT_ERR_M = 0.03  # ... a map's heights are good to a few cm
EDGE_SEED_SPACINGS = 1.5  # a map covers this far beyond its outer plants: a plant
# lost at a row's end stood a seed spacing beyond the last one, give or take its
# seeding deviation (its cloud, where there is one, says whether it stands)
DRIFT_PCT = 90  # a plant is looked for within this percentile of how far the
# season's plants moved between the two dates (their tops move as they grow and
# lean, and each map places them to a cm or two)
PRESENT_SEPARATION = 2.0  # a cloud tells a plant from an empty place when the
# evidence at four in five of its map's plants is twice that at four in five gaps
PRESENT_MIN_POINTS = 3  # ... at least this many (a floor under the threshold each
# map gives itself: a cloud's noise leaves a point or two anywhere)


class Seen(enum.Enum):
    """What a map's cloud shows at a place."""

    STANDING = "standing"  # as full as four in five of the map's plants, or nearly
    EMPTY = "empty"  # no fuller than four in five of its gaps
    THIN = "thin"  # between: a thinly seen plant the map missed, or a gap's leaves
    UNKNOWN = "unknown"  # no cloud, or one that does not tell plants from gaps


class SeasonError(ProcessingError):
    """Maps that cannot make a season (the CLI exits 2)."""


@dataclass(frozen=True)
class DatedMap:
    """One flight's plant map in the season's frame (ENU metres about ``origin``)."""

    date: dt.date
    source: str
    xy_m: np.ndarray  # (n, 2) stem positions, east and north
    height_m: np.ndarray
    row: np.ndarray
    seed_spacing_m: float
    plant_id: np.ndarray  # the map's own plant ids (its plants.csv)
    # is a plant standing at this place (in this map's own frame, as xy_m)? From the
    # map's cloud; None where there is no cloud to look in
    look: object | None = None


@dataclass
class Track:
    """One plant through the season."""

    season_id: int
    # date index -> (x, y, height, row, the map's plant_id)
    found: dict = field(default_factory=dict)

    def position(self) -> np.ndarray:
        return np.mean([v[:2] for v in self.found.values()], axis=0)


# --- following the plants ------------------------------------------------------


@dataclass(frozen=True)
class Season:
    dates: tuple[dt.date, ...]
    sources: tuple[str, ...]
    tracks: tuple[Track, ...]
    status: dict  # (season_id, date index) -> found|missed|not_emerged|lost
    registrations: tuple[Registration, ...]
    seed_spacing_m: float


def follow(maps: list[DatedMap]) -> Season:
    """Every plant of the maps (in date order) with a season id."""
    maps = sorted(maps, key=lambda m: m.date)
    if len({m.date for m in maps}) != len(maps):
        raise SeasonError("two maps have the same date: a season needs one a date")
    spacing = float(np.median([m.seed_spacing_m for m in maps]))
    gate = GATE_SEED_SPACINGS * spacing
    tracks: list[Track] = []
    regs = []
    placed = []  # each map's xy in the season frame
    motions = []  # each map's (R, t): season = R @ own + t
    ref_angle = row_angle(maps[0].xy_m, maps[0].row)
    for k, m in enumerate(maps):
        # the plants followed so far: where they stand, and each one's height when
        # last found (tracks[i].found[max] is its last find)
        known = np.array([tr.position() for tr in tracks]).reshape(-1, 2)
        known_h = np.array([tr.found[max(tr.found)][2] for tr in tracks], float)
        if k == 0:
            R, t = np.eye(2), np.zeros(2)
            regs.append(Registration(0.0, (0.0, 0.0), len(m.xy_m), len(m.xy_m)))
        else:
            # a plant's height rank among the plants carries over to this date
            R, t, reg = register(
                known,
                ref_angle,
                m.xy_m,
                row_angle(m.xy_m, m.row),
                gate,
                known_h,
                np.asarray(m.height_m, float),
            )
            regs.append(reg)
        xy = m.xy_m @ R.T + t
        placed.append(xy)
        motions.append((R, t))
        ia, ib = pairs(known, xy, gate)
        # a plant does not shrink: a much shorter find is not it
        keep = np.asarray(m.height_m, float)[ib] >= SHRINK * known_h[ia] - HEIGHT_ERR_M
        ia, ib = ia[keep], ib[keep]
        taken = set(ib.tolist())
        for a, b in zip(ia, ib):
            tracks[a].found[k] = (
                *xy[b],
                m.height_m[b],
                int(m.row[b]),
                int(m.plant_id[b]),
            )
        for b in range(len(xy)):
            if b not in taken:
                tr = Track(len(tracks))
                tr.found[k] = (*xy[b], m.height_m[b], int(m.row[b]), int(m.plant_id[b]))
                tracks.append(tr)
    status = _stories(maps, placed, motions, tracks, spacing)
    return Season(
        tuple(m.date for m in maps),
        tuple(m.source for m in maps),
        tuple(tracks),
        status,
        tuple(regs),
        spacing,
    )


def _stories(maps, placed, motions, tracks, spacing) -> dict:
    """found / missed / not_emerged / lost / missing / outside for every plant and
    date. Missing after its last find is "lost" when a cloud shows the place empty
    on a date after it, or when two maps or more miss it where no cloud shows it
    standing (two misses of one plant are as rare as a map's miss rate squared); a
    single miss whose cloud cannot tell, or shows the place thin, is "missing". A
    place once read empty stays so: a later cloud reading it full, where no map
    finds a plant, is the neighbours' leaves."""
    hull = [_extent(xy, m.row, spacing) for xy, m in zip(placed, maps)]
    n = len(maps)
    drift = _drifts(tracks, n)
    status = {}
    for tr in tracks:
        first, last = min(tr.found), max(tr.found)
        pos = tr.position()
        looks = {}
        for k in range(n):
            if k in tr.found:
                status[tr.season_id, k] = "found"
            elif first < k < last:
                status[tr.season_id, k] = "missed"
            elif not hull[k](pos):
                status[tr.season_id, k] = "outside"  # that flight's map ends short
            else:  # looked for where it was found nearest in time
                j = last if k > last else first
                place = np.asarray(tr.found[j][:2])
                looks[k] = _vegetation(maps[k], motions[k], place, drift[j, k])
        # the last date it stood there: found, or seen standing in a cloud before
        # any cloud showed the place empty. A plant cut or broken off does not
        # grow back; a place that reads empty and then full without a find is
        # the neighbours' leaves closing over the gap
        last_seen = last
        for k in sorted(k for k in looks if k > last):
            if looks[k] is Seen.EMPTY:
                break
            if looks[k] is Seen.STANDING:
                last_seen = k
        after = [looks[k] for k in looks if k > last_seen]
        # gone: a cloud shows the place empty, or two maps miss it where neither
        # cloud shows it standing (a thin place says no more for the plant than a
        # cloud that cannot tell). One thin place alone is a map's miss as likely
        # as a loss (a map misses the plants whose cloud is thin)
        gone = Seen.EMPTY in after or len(after) >= 2
        # and the same before its first find: not yet there where a cloud shows
        # the place empty or thin (a seedling breaking the soil), or two maps or
        # more miss it; one map's miss that its cloud cannot tell from a plant not
        # yet up is "missing"
        before = [
            looks[k] for k in looks if k < first and looks[k] is not Seen.STANDING
        ]
        late = len(before) >= 2 or Seen.EMPTY in before or Seen.THIN in before
        for k, v in looks.items():
            if k < first:
                s = (
                    "missed"  # standing there: the map missed it
                    if v is Seen.STANDING
                    else ("not_emerged" if late else "missing")
                )
            elif k <= last_seen:
                s = "missed"
            else:
                s = "lost" if gone else "missing"
            status[tr.season_id, k] = s
    return status


def _extent(xy: np.ndarray, row: np.ndarray, spacing: float):
    """Is a point within the map's plants (their rectangle along the rows, grown by
    EDGE_SEED_SPACINGS)?"""
    if len(xy) < 3:
        return lambda p: False
    c = xy.mean(axis=0)
    a = row_angle(xy, row)
    axes = np.array([[math.cos(a), math.sin(a)], [-math.sin(a), math.cos(a)]])
    uv = (xy - c) @ axes.T
    grow = EDGE_SEED_SPACINGS * spacing
    lo, hi = uv.min(axis=0) - grow, uv.max(axis=0) + grow
    return lambda p: bool(np.all((lo <= (p - c) @ axes.T) & ((p - c) @ axes.T <= hi)))


def _drifts(tracks, n: int) -> np.ndarray:
    """D[a, b]: how far the plants found on dates a and b moved between them (m,
    DRIFT_PCT over those plants; the widest of the season where fewer than five
    were found on both)."""
    D = np.full((n, n), np.nan)
    for a in range(n):
        for b in range(a + 1, n):
            d = [
                np.hypot(
                    tr.found[a][0] - tr.found[b][0], tr.found[a][1] - tr.found[b][1]
                )
                for tr in tracks
                if a in tr.found and b in tr.found
            ]
            if len(d) >= 5:
                D[a, b] = D[b, a] = np.percentile(d, DRIFT_PCT)
    D[~np.isfinite(D)] = np.nanmax(D) if np.isfinite(D).any() else 0.0
    np.fill_diagonal(D, 0.0)
    return D


def _vegetation(m: DatedMap, motion, pos: np.ndarray, search_m: float) -> Seen:
    """What the map's cloud shows within ``search_m`` of ``pos`` (season frame)."""
    if m.look is None:
        return Seen.UNKNOWN
    R, t = motion
    return m.look(R.T @ (pos - t), search_m)
