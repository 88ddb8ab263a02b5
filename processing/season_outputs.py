"""What `survey season` writes:

season.csv      a row per plant and date: season_id, date, status (found, missed,
                not_emerged, lost, outside), position, height, row
season.geojson  a Point per plant with its history
season.json     emergence, growth, losses, late emergers, uniformity, registration
season.png      stand and height over the dates; the plants by growth rate, the
                lost and late ones marked
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np

from processing.atomic import atomic_path, write_text
from processing.season import Season
from processing.season_summary import growth_rate_cm_per_day, late, lost, summary


def _lat_lon(xy: np.ndarray, origin):
    if origin is None:
        return None
    from processing.georef import enu_to_wgs84

    lla = enu_to_wgs84(np.column_stack([xy, np.zeros(len(xy))]), origin)
    return lla[:, :2]


def season_csv(season: Season, origin) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(
        [
            "season_id",
            "date",
            "status",
            "x_m",
            "y_m",
            "lat",
            "lon",
            "height_m",
            "row",
            "map_plant_id",
        ]
    )
    rows = []
    for t in season.tracks:
        mean = t.position()
        for k, d in enumerate(season.dates):
            f = t.found.get(k)
            xy = np.array(f[:2]) if f else mean
            rows.append((t.season_id, d, season.status[t.season_id, k], xy, f))
    ll = _lat_lon(np.array([r[3] for r in rows]).reshape(-1, 2), origin)
    for i, (sid, d, st, xy, f) in enumerate(rows):
        w.writerow(
            [
                sid,
                d.isoformat(),
                st,
                f"{xy[0]:.4f}",
                f"{xy[1]:.4f}",
                "" if ll is None else f"{ll[i, 0]:.9f}",
                "" if ll is None else f"{ll[i, 1]:.9f}",
                "" if f is None else f"{f[2]:.4f}",
                "" if f is None else f[3],
                "" if f is None else f[4],
            ]
        )
    return buf.getvalue()


def season_geojson(season: Season, origin) -> str:
    pos = np.array([t.position() for t in season.tracks]).reshape(-1, 2)
    ll = _lat_lon(pos, origin)
    feats = []
    for i, t in enumerate(season.tracks):
        coords = [float(ll[i, 1]), float(ll[i, 0])] if ll is not None else list(pos[i])
        found = sorted(t.found)
        feats.append(
            {
                "type": "Feature",
                "geometry": {
                    "type": "Point",
                    "coordinates": [round(c, 9) for c in coords],
                },
                "properties": {
                    "season_id": t.season_id,
                    "first_found": season.dates[found[0]].isoformat(),
                    "last_found": season.dates[found[-1]].isoformat(),
                    "late": late(season, t),
                    "lost": lost(season, t),
                    "growth_rate_cm_per_day": growth_rate_cm_per_day(t, season.dates),
                    "history": [
                        {
                            "date": d.isoformat(),
                            "status": season.status[t.season_id, k],
                            "height_m": None
                            if k not in t.found
                            else round(float(t.found[k][2]), 4),
                        }
                        for k, d in enumerate(season.dates)
                    ],
                },
            }
        )
    frame = "WGS84 lon/lat" if origin is not None else "the first map's metres"
    return json.dumps(
        {"type": "FeatureCollection", "name": f"season ({frame})", "features": feats},
        indent=1,
    )


def season_png(season: Season, path: Path) -> Path:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    s = summary(season)
    dates = [d.isoformat() for d in season.dates]
    fig = Figure(figsize=(13, 6))
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.06, 0.12, 0.36, 0.78))
    stand = [s["stand"]["count"][d] for d in dates]
    ax.plot(dates, stand, "o-", color="tab:green", label="stand (plants found)")
    ax.set_ylabel("plants found", color="tab:green")
    ax.set_ylim(0, max(stand) * 1.15 + 1)
    hx = ax.twinx()
    hm = [s["growth"]["height_mean_m"][d] or 0 for d in dates]
    hx.plot(dates, [h * 100 for h in hm], "s--", color="tab:brown", label="mean height")
    hx.set_ylabel("mean height (cm)", color="tab:brown")
    ax.set_title("stand and height over the season")
    ax.tick_params(axis="x", rotation=30)
    bx = fig.add_axes((0.52, 0.12, 0.4, 0.78))
    pos = np.array([t.position() for t in season.tracks]).reshape(-1, 2)
    rate = np.array(
        [growth_rate_cm_per_day(t, season.dates) or np.nan for t in season.tracks]
    )
    ok = np.isfinite(rate)
    sc = bx.scatter(pos[ok, 0], pos[ok, 1], c=rate[ok], cmap="viridis", s=18)
    fig.colorbar(sc, ax=bx, fraction=0.04, label="growth rate (cm/day)")
    lo = np.array([lost(season, t) for t in season.tracks], bool)
    la = np.array([late(season, t) for t in season.tracks], bool)
    bx.scatter(
        pos[lo, 0], pos[lo, 1], marker="x", c="red", s=40, label=f"lost ({lo.sum()})"
    )
    bx.scatter(
        pos[la, 0],
        pos[la, 1],
        marker="^",
        facecolors="none",
        edgecolors="orange",
        s=50,
        label=f"late ({la.sum()})",
    )
    bx.set_aspect("equal")
    bx.set_xlabel("east (m)")
    bx.set_ylabel("north (m)")
    bx.set_title(f"{len(season.tracks)} plants by growth rate")
    bx.legend(loc="upper right", fontsize=8)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=100)
    return path


def write_season(out_dir: Path, season: Season, origin) -> dict[str, Path]:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    data = summary(season)
    data["frame"] = (
        {"enu_origin_lat_lon": list(origin[:2])} if origin is not None else "first map"
    )
    return {
        "season_csv": write_text(out / "season.csv", season_csv(season, origin)),
        "season_geojson": write_text(
            out / "season.geojson", season_geojson(season, origin) + "\n"
        ),
        "season_json": write_text(
            out / "season.json", json.dumps(data, indent=2) + "\n"
        ),
        "season_png": season_png(season, out / "season.png"),
    }
