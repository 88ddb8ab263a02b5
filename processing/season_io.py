"""Reading the maps of a season (what it writes: `processing.season_outputs`).

A map is a survey folder (its plants.csv and summary.json; the cloud beside them,
if there, to look again where a plant is missing) or a plants.geojson, each with
its flight date: ``MAP@YYYY-MM-DD``, else a folder named by its date (what
`survey batch` writes: FARM_DIR/<plot>/<date>/), else the survey's flight log.
"""

from __future__ import annotations

import csv
import datetime as dt
import itertools
import json
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from processing.season import (
    PRESENT_ABOVE_M,
    PRESENT_BAND_MAX_M,
    PRESENT_BAND_MIN_M,
    PRESENT_COLUMN_BIN_M,
    PRESENT_COLUMN_TOP_M,
    PRESENT_CORE_SEED_SPACINGS,
    PRESENT_MIN_POINTS,
    PRESENT_RADIUS_SEED_SPACINGS,
    PRESENT_SEPARATION,
    DatedMap,
    SeasonError,
    Seen,
)

GAP_SEED_SPACINGS = 1.6  # neighbours this far apart in a row have a plant missing
# between them (a seed spacing varies by a fifth or so; two spacings is one missing)
MIN_GAPS = 8  # ... and this many such gaps tell what an empty place looks like

DATE_RE = re.compile(r"^\d{4}-\d{2}-\d{2}$")


@dataclass(frozen=True)
class _Raw:
    date: dt.date
    source: str
    lat_lon: np.ndarray | None  # (n, 2) or None
    xy_own: np.ndarray  # (n, 2) the map's x, y in its cloud's units
    height_m: np.ndarray
    row: np.ndarray
    plant_id: np.ndarray
    units_per_m: float
    seed_spacing_m: float | None
    cloud: Path | None


def parse_arg(arg: str) -> tuple[Path, dt.date | None]:
    path, _, date = arg.rpartition("@") if "@" in arg else (arg, "", "")
    if not path:
        path, date = arg, ""
    d = None
    if date:
        try:
            d = dt.date.fromisoformat(date)
        except ValueError:
            raise SeasonError(f"{arg}: {date!r} is not a date (YYYY-MM-DD)") from None
    return Path(path), d


def _date_of(path: Path, given: dt.date | None) -> dt.date:
    if given is not None:
        return given
    folder = path if path.is_dir() else path.parent
    if DATE_RE.match(folder.name):
        return dt.date.fromisoformat(folder.name)
    from processing.flight_log import flight_date

    d = flight_date(folder / "flight.csv")
    if d is not None:
        return d
    raise SeasonError(
        f"{path}: no flight date (give it as {path}@YYYY-MM-DD, or keep the "
        "survey in a folder named by its date)"
    )


def _read_raw(arg: str, seed_spacing_m: float | None) -> _Raw:
    path, given = parse_arg(arg)
    if not path.exists():
        raise SeasonError(f"{path}: no such file or folder")
    folder = path if path.is_dir() else path.parent
    summary_path = folder / "summary.json"
    meta = {}
    if summary_path.is_file():
        try:
            meta = json.loads(summary_path.read_text())
        except json.JSONDecodeError:
            raise SeasonError(f"{summary_path}: not JSON") from None
    upm = float(meta.get("units_per_m") or 1.0)
    spacing = seed_spacing_m or (meta.get("parameters") or {}).get("seed_spacing_m")
    cloud = None
    for c in (folder / "cloud.ply", Path(meta.get("source", "")) if meta else None):
        if c is not None and str(c) and c.is_file():
            cloud = c
            break
    if path.is_dir() or path.suffix.lower() == ".csv":
        table = path / "plants.csv" if path.is_dir() else path
        if not table.is_file():
            raise SeasonError(f"{path}: no plants.csv: not a survey folder")
        with open(table, newline="") as fh:
            rows = list(csv.DictReader(fh))
        need = ("row", "x", "y", "height_m")
        if rows and any(c not in rows[0] for c in need):
            raise SeasonError(f"{table}: not a plants.csv (needs {', '.join(need)})")
        xy = np.array([[float(r["x"]), float(r["y"])] for r in rows]).reshape(-1, 2)
        h = np.array([float(r["height_m"]) for r in rows])
        row = np.array([int(r["row"]) for r in rows])
        pid = np.array([int(r.get("plant_id") or i) for i, r in enumerate(rows)])
        ll = None
        if rows and (rows[0].get("lat") or "").strip():
            ll = np.array([[float(r["lat"]), float(r["lon"])] for r in rows])
        source = str(table)
    elif path.suffix.lower() in (".geojson", ".json"):
        try:
            gj = json.loads(path.read_text())
            feats = [f for f in gj["features"] if f["geometry"]["type"] == "Point"]
        except (json.JSONDecodeError, KeyError, TypeError):
            raise SeasonError(f"{path}: not a GeoJSON of plant Points") from None
        ll = np.array(
            [f["geometry"]["coordinates"][1::-1] for f in feats], float
        ).reshape(-1, 2)
        xy = np.full((len(feats), 2), np.nan)
        h = np.array([float(f["properties"].get("height_m", np.nan)) for f in feats])
        row = np.array([int(f["properties"].get("row", 0)) for f in feats])
        pid = np.array(
            [int(f["properties"].get("plant_id", i)) for i, f in enumerate(feats)]
        )
        source, cloud = str(path), None
    else:
        raise SeasonError(f"{path}: a survey folder, plants.csv or plants.geojson")
    if len(h) < 3:
        raise SeasonError(f"{source}: {len(h)} plants: not a map to follow plants in")
    if spacing is None:
        raise SeasonError(
            f"{path}: no seed spacing (no summary.json beside it): give --seed-spacing M"
        )
    return _Raw(
        _date_of(path, given), source, ll, xy, h, row, pid, upm, float(spacing), cloud
    )


def read_maps(args: list[str], seed_spacing_m: float | None = None):
    """The maps in the season's frame: ENU metres about the first map's plants
    (lat/lon), or each map's own metres where none is georeferenced. Returns the
    maps and the frame's origin (lat, lon) or None."""
    from processing.georef import wgs84_to_enu

    raws = [_read_raw(a, seed_spacing_m) for a in args]
    geo = [r.lat_lon is not None for r in raws]
    if any(geo) and not all(geo):
        bad = [r.source for r in raws if r.lat_lon is None]
        raise SeasonError(
            f"{bad[0]}: not georeferenced while the other maps are: the maps of a "
            "season must share a frame"
        )
    origin = None
    if all(geo):
        ll0 = raws[0].lat_lon.mean(axis=0)
        origin = (float(ll0[0]), float(ll0[1]), 0.0)
    maps = []
    for r in raws:
        if origin is not None:
            lla = np.column_stack([r.lat_lon, np.zeros(len(r.lat_lon))])
            xy = wgs84_to_enu(lla, origin)[:, :2]
        else:
            xy = r.xy_own / r.units_per_m
        look = (
            _looker(r, xy)
            if r.cloud is not None and np.isfinite(r.xy_own).all()
            else None
        )
        maps.append(
            DatedMap(
                r.date,
                r.source,
                xy,
                r.height_m,
                r.row,
                r.seed_spacing_m,
                r.plant_id,
                look,
            )
        )
    return maps, origin


def _looker(r: _Raw, xy_m: np.ndarray):
    """Is a plant standing at a place of this map (its xy_m frame)? A Seen:
    STANDING, EMPTY, THIN (between the two), or UNKNOWN where the map's cloud
    cannot tell. ``look(p, search_m)``: the plant may
    stand anywhere within ``search_m`` of ``p`` (its top moves as it grows and
    leans; the season measures how far). The cloud is read on the first question.

    The evidence is read within a disc about any place within the search: the
    most points over the local soil in a band of heights (the stalk's: from
    PRESENT_ABOVE_M to half the median plant height, within the band bounds; the
    stalk's base, to PRESENT_COLUMN_TOP_M; the plant's lower half; or the whole
    plant), or the most bins of height those points fill (a stalk is a column that
    fills every bin up its band; a leaf arching over a gap fills one or two). The
    disc is PRESENT_RADIUS_SEED_SPACINGS across or PRESENT_CORE_SEED_SPACINGS (a
    tall plant's whorl, where its leaves spring from the stalk, or its stalk).
    Which kind, band and disc, and the threshold, are read from the map itself for
    that search: the evidence at its own plants against the evidence at its empty
    places: the middles of its gaps, a seed spacing from their neighbours like a
    lost plant's place, or where it has few gaps the places halfway between
    neighbours in a row (nearer a plant: harder); the one that parts them best is
    used, with the threshold midway (geometrically), and a place no fuller than
    four in five of the gaps is empty; where none parts them by
    PRESENT_SEPARATION (or the cloud does not see the soil about the place)
    the cloud cannot tell. The map's plants also give the step from xy_m to the
    cloud's x, y (a least-squares affine fit)."""
    a = np.column_stack([xy_m, np.ones(len(xy_m))])
    coef, *_ = np.linalg.lstsq(a, r.xy_own, rcond=None)
    units = r.units_per_m
    radii = [
        f * r.seed_spacing_m * units
        for f in (PRESENT_RADIUS_SEED_SPACINGS, PRESENT_CORE_SEED_SPACINGS)
    ]
    med = float(np.median(r.height_m))
    stalk_top = min(max(0.5 * med, PRESENT_BAND_MIN_M), PRESENT_BAND_MAX_M)
    lower_half = max(0.5 * med, PRESENT_BAND_MIN_M)  # a tall plant's stalk under
    # its leaves: a column, where the leaves' points are bunched at a few heights
    tops = {
        stalk_top,
        min(lower_half, PRESENT_COLUMN_TOP_M),
        lower_half,
        1.2 * float(np.max(r.height_m)),
    }
    bands = [(PRESENT_ABOVE_M * units, top * units) for top in sorted(tops)]
    column_bin = PRESENT_COLUMN_BIN_M * units
    state: dict = {"rules": {}}

    def gather(q: np.ndarray, reach: float) -> list:
        """Per place: the cloud's points within ``reach`` (x, y) and their heights
        over the local soil; None where the soil about it is not seen."""
        tree, z, xy = state["tree"], state["z"], state["xy"]
        soils = tree.query_ball_point(q, r.seed_spacing_m * units)
        nears = tree.query_ball_point(q, reach)
        out = []
        for soil, near in zip(soils, nears):
            if len(soil) < 10 or not near:
                out.append(None)
                continue
            near = np.asarray(near)
            out.append((xy[near], z[near] - np.percentile(z[soil], 10)))
        return out

    def evidence(q: np.ndarray, got: list, band, radius: float, search: float, kind):
        """The most evidence within ``radius`` of any place within ``search`` of
        each of ``q`` (``got``: gather(q, reach), reach >= radius + search): its
        points in ``band`` (kind "points"), or the PRESENT_COLUMN_BIN_M bins of
        height in ``band`` that they fill (kind "column": a stalk)."""
        # the disc's centres: the place, and rings of them out to the search
        ring = [np.zeros((1, 2))]
        for k in range(1, int(np.ceil(search / (0.5 * radius))) + 1):
            rr = min(k * 0.5 * radius, search)
            n = max(6, int(np.ceil(2 * np.pi * rr / (0.5 * radius))))
            t = np.linspace(0, 2 * np.pi, n, endpoint=False)
            ring.append(rr * np.column_stack([np.cos(t), np.sin(t)]))
        centres = np.vstack(ring)
        out = np.zeros(len(q), int)
        for i, g in enumerate(got):
            if g is None:
                continue
            inband = (g[1] > band[0]) & (g[1] < band[1])
            pts = g[0][inband]
            if not len(pts):
                continue
            d2 = ((pts[None, :, :] - (q[i] + centres)[:, None, :]) ** 2).sum(axis=2)
            inside = d2 < radius**2
            if kind == "points":
                out[i] = int(inside.sum(axis=1).max())
            else:
                b = np.floor((g[1][inband] - band[0]) / column_bin).astype(int)
                onehot = np.zeros((len(b), int(b.max()) + 1), bool)
                onehot[np.arange(len(b)), b] = True
                out[i] = int(((inside.astype(np.int32) @ onehot) > 0).sum(axis=1).max())
        return out

    def setup() -> None:
        from scipy.spatial import cKDTree

        from processing.cloud_io import read_cloud

        cloud = read_cloud(r.cloud)
        state["z"] = cloud.xyz[:, 2]
        state["xy"] = cloud.xyz[:, :2]
        state["tree"] = cKDTree(cloud.xyz[:, :2])
        mids = []
        for row in np.unique(r.row):
            p = r.xy_own[r.row == row]
            if len(p) < 2:
                continue
            d = p - p.mean(axis=0)
            _, _, vt = np.linalg.svd(d, full_matrices=False)
            p = p[np.argsort(d @ vt[0])]
            gap = np.linalg.norm(np.diff(p, axis=0), axis=1)
            mid = (p[1:] + p[:-1]) / 2
            keep = gap > 0.7 * r.seed_spacing_m * units  # not a double's gap
            # a missing plant's place: a seed spacing from its neighbours
            wide = gap > GAP_SEED_SPACINGS * r.seed_spacing_m * units
            mids.append((mid[keep], mid[wide]))
        halves = np.vstack([m for m, _ in mids]) if mids else np.zeros((0, 2))
        gaps = np.vstack([g for _, g in mids]) if mids else np.zeros((0, 2))
        # the map's own gaps are the places most like a lost plant's; where it has
        # few, the places halfway between neighbours (nearer a plant: harder)
        state["empty"] = gaps if len(gaps) >= MIN_GAPS else halves

    def rule(search: float):
        """(separation, band, radius, threshold, search, kind) for this search, or
        None."""
        key = round(search / (0.25 * radii[1]))  # searches within a quarter disc
        if key in state["rules"]:
            return state["rules"][key]
        search = key * 0.25 * radii[1]
        best = None
        empty = state["empty"]
        # the points about each place are gathered once, for the widest disc
        got_pos = gather(r.xy_own, max(radii) + search)
        got_neg = gather(empty, max(radii) + search)
        kinds = itertools.product(("points", "column"), bands, radii)
        for kind, band, radius in kinds:
            pos = evidence(r.xy_own, got_pos, band, radius, search, kind)
            neg = evidence(empty, got_neg, band, radius, search, kind)
            if len(pos) < 5 or len(neg) < 5:
                continue
            hi = max(float(np.percentile(pos, 20)), 1.0)
            lo = max(float(np.percentile(neg, 80)), 1.0)
            if best is None or hi / lo > best[0]:
                t = max(PRESENT_MIN_POINTS, np.sqrt(hi * lo))
                best = (hi / lo, band, radius, t, search, kind, lo)
        state["rules"][key] = (
            best if best is not None and best[0] >= PRESENT_SEPARATION else None
        )
        return state["rules"][key]

    def look(p: np.ndarray, search_m: float = 0.0) -> Seen:
        if "tree" not in state:
            setup()
        chosen = rule(max(search_m, 0.0) * units)
        if chosen is None:
            return Seen.UNKNOWN
        _, band, radius, threshold, search, kind, gaps_level = chosen
        q = (np.append(p, 1.0) @ coef)[None, :]
        got = gather(q, radius + search)
        if got[0] is None:
            return Seen.UNKNOWN  # the cloud does not see the soil there
        e = evidence(q, got, band, radius, search, kind)[0]
        if e >= threshold:
            return Seen.STANDING
        return Seen.EMPTY if e <= gaps_level else Seen.THIN

    return look
