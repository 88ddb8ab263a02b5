"""The farm's outputs of a batch: a row and a polygon per survey.

farm.csv      one row per survey: plot, date, status, stand, density against the
              planted population, gaps, doubles, height, spacing CV, warnings, error
farm.geojson  the same as properties of each plot's polygon (WGS84)
farm.png      the plots coloured by plants/ha with their names, and the stand
              against the planted population

Each file is written only when its content changes, so running a finished batch
again leaves every file as it was.
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from processing.atomic import atomic_path

COLUMNS = (
    "plot",
    "date",
    "status",
    "kind",
    "survey_dir",
    "stand_count",
    "plants_per_ha",
    "planted_per_ha",
    "stand_pct_of_planted",
    "gaps",
    "doubles",
    "height_mean_m",
    "height_sd_m",
    "spacing_cv",
    "warnings",
    "error",
    "source",
)


@dataclass(frozen=True)
class FarmRow:
    plot: str
    date: str
    status: str
    kind: str
    survey_dir: str
    stand_count: int | None
    plants_per_ha: float | None
    planted_per_ha: float | None
    stand_pct_of_planted: float | None
    gaps: int | None
    doubles: int | None
    height_mean_m: float | None
    height_sd_m: float | None
    spacing_cv: float | None
    warnings: str
    error: str
    source: str


def planted_per_ha(row_spacing_m: float, seed_spacing_m: float) -> float:
    """The planter's population: one seed per seed spacing along rows a row
    spacing apart."""
    return 1e4 / (row_spacing_m * seed_spacing_m)


def farm_row(outcome, farm_dir: Path) -> FarmRow:
    """The row of one survey; a finished one's figures from its summary.json."""
    job = outcome.job
    folder = job.folder if job is not None else ""
    planted = (
        round(planted_per_ha(job.plot.row_spacing_m, job.plot.seed_spacing_m))
        if job is not None
        else None
    )
    empty = dict.fromkeys(
        (
            "stand_count",
            "plants_per_ha",
            "stand_pct_of_planted",
            "gaps",
            "doubles",
            "height_mean_m",
            "height_sd_m",
            "spacing_cv",
        )
    )
    figures, warnings = empty, ""
    if outcome.status == "done":
        s = json.loads((Path(farm_dir) / folder / "summary.json").read_text())
        density = s.get("stand_density_plants_per_ha")
        h = s.get("height_m") or {}
        figures = {
            "stand_count": s["plants"],
            "plants_per_ha": density,
            "stand_pct_of_planted": round(100.0 * density / planted, 1)
            if density and planted
            else None,
            "gaps": s.get("gaps"),
            "doubles": len(s.get("probable_doubles", [])),
            "height_mean_m": h.get("mean"),
            "height_sd_m": h.get("std"),
            "spacing_cv": (s.get("spacing_m") or {}).get("cv"),
        }
        warnings = "; ".join((s.get("self_check") or {}).get("warnings", []))
    return FarmRow(
        plot=outcome.name,
        date=outcome.date,
        status=outcome.status,
        kind=job.kind if job is not None else "",
        survey_dir=folder,
        planted_per_ha=planted,
        warnings=warnings,
        error=outcome.error,
        source=outcome.source,
        **figures,
    )


def farm_csv(rows: list[FarmRow]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    for r in rows:
        d = asdict(r)
        w.writerow(["" if d[c] is None else d[c] for c in COLUMNS])
    return buf.getvalue()


def farm_geojson(rows: list[FarmRow], rings: list) -> str:
    """A Polygon per survey (its plot's boundary, lon/lat); a survey whose plot
    could not be read has a null geometry."""
    features = []
    for r, ring in zip(rows, rings):
        geom = (
            {"type": "Polygon", "coordinates": [[list(p) for p in ring]]}
            if ring
            else None
        )
        features.append({"type": "Feature", "geometry": geom, "properties": asdict(r)})
    return json.dumps({"type": "FeatureCollection", "features": features}, indent=1)


def write_if_changed(path: Path, data: bytes) -> bool:
    """Write ``data`` atomically unless the file already holds exactly it."""
    path = Path(path)
    if path.is_file() and path.read_bytes() == data:
        return False
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return True


def farm_png(rows: list[FarmRow], rings: list) -> bytes:
    """The farm map (plots coloured by plants/ha, named) beside the stand of each
    survey against its planted population, as PNG bytes."""
    from matplotlib import cm, colormaps, colors
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Polygon

    fig = Figure(figsize=(13, 6))
    FigureCanvasAgg(fig)
    ax, bx = fig.add_axes((0.04, 0.1, 0.44, 0.8)), fig.add_axes((0.6, 0.36, 0.38, 0.55))
    dens = [r.plants_per_ha for r in rows if r.plants_per_ha]
    lo, hi = (min(dens), max(dens)) if dens else (0.0, 1.0)
    norm = colors.Normalize(lo * 0.95, hi * 1.05 if hi > lo else lo * 1.05 + 1)
    cmap = colormaps["YlGn"]
    pts = np.array([p for ring in rings if ring for p in ring]).reshape(-1, 2)
    lat0 = float(np.mean(pts[:, 1])) if len(pts) else 0.0
    east = np.cos(np.radians(lat0))  # metres east per metre north, per degree
    for r, ring in zip(rows, rings):
        if not ring:
            continue
        xy = np.array(ring, float)
        face = cmap(norm(r.plants_per_ha)) if r.plants_per_ha else "lightgrey"
        ax.add_patch(
            Polygon(
                xy * [east, 1.0], closed=True, facecolor=face, edgecolor="black", lw=0.8
            )
        )
        c = xy[:-1].mean(axis=0) * [east, 1.0]
        label = f"{r.plot}\n{r.date}" + ("" if r.status == "done" else "\nfailed")
        ax.text(*c, label, ha="center", va="center", fontsize=7)
    if len(pts):
        p = pts * [east, 1.0]
        pad = 0.1 * max(np.ptp(p[:, 0]), np.ptp(p[:, 1]), 1e-5)
        ax.set_xlim(p[:, 0].min() - pad, p[:, 0].max() + pad)
        ax.set_ylim(p[:, 1].min() - pad, p[:, 1].max() + pad)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title("plots by stand (plants/ha)")
    sm = cm.ScalarMappable(norm=norm, cmap=cmap)
    fig.colorbar(sm, ax=ax, fraction=0.04, label="plants/ha")
    labels = [f"{r.plot} {r.date}" for r in rows]
    x = np.arange(len(rows))
    bx.bar(
        x - 0.2,
        [r.planted_per_ha or 0 for r in rows],
        0.4,
        color="lightgrey",
        label="planted",
    )
    bx.bar(
        x + 0.2,
        [r.plants_per_ha or 0 for r in rows],
        0.4,
        color="tab:green",
        label="stand",
    )
    for i, r in enumerate(rows):
        if r.status != "done":
            bx.text(i + 0.2, 0, "failed", rotation=90, ha="center", va="bottom")
    bx.set_xticks(x)
    bx.set_xticklabels(labels, rotation=60, ha="right", fontsize=7)
    bx.set_ylabel("plants/ha")
    bx.set_title("stand against the planted population")
    bx.legend(loc="lower right")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, metadata={"Software": None})
    return buf.getvalue()


def write_farm(farm_dir: Path, outcomes: list) -> dict[str, Path]:
    """farm.csv, farm.geojson and farm.png for these outcomes (in their order)."""
    farm_dir = Path(farm_dir)
    rows = [farm_row(o, farm_dir) for o in outcomes]
    rings = [o.job.ring_lon_lat_deg if o.job is not None else None for o in outcomes]
    out = {}
    for name, data in (
        ("farm.csv", farm_csv(rows).encode()),
        ("farm.geojson", (farm_geojson(rows, rings) + "\n").encode()),
        ("farm.png", farm_png(rows, rings)),
    ):
        write_if_changed(farm_dir / name, data)
        out[name] = farm_dir / name
    return out
