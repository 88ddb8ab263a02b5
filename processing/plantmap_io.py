"""Plant map files: plants.csv, plants.geojson, summary.json; and tables read back."""

from __future__ import annotations

import csv
import io
import json
from dataclasses import asdict
from pathlib import Path

import numpy as np

from processing.atomic import write_text
from processing.errors import EvaluationError
from processing.plants import PlantMap

PLANT_COLUMNS = ["plant_id", "row", "x", "y", "z", "height_m", "score"]


def plants_csv(pm: PlantMap) -> str:
    geo = any(p.lat is not None for p in pm.plants)
    cols = PLANT_COLUMNS + (["lat", "lon"] if geo else [])
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for p in pm.plants:
        row = [
            p.plant_id,
            p.row,
            f"{p.x:.6f}",
            f"{p.y:.6f}",
            f"{p.z:.6f}",
            f"{p.height_m:.4f}",
            f"{p.score:.3f}",
        ]
        if geo:
            row += [f"{p.lat:.9f}", f"{p.lon:.9f}"]
        w.writerow(row)
    return buf.getvalue()


def plants_geojson(pm: PlantMap) -> str:
    feats = [
        {
            "type": "Feature",
            "geometry": {
                "type": "Point",
                "coordinates": [round(p.lon, 9), round(p.lat, 9)],
            },
            "properties": {
                "plant_id": p.plant_id,
                "row": p.row,
                "height_m": round(p.height_m, 4),
                "score": round(p.score, 3),
                "probable_double": p.probable_double,
            },
        }
        for p in pm.plants
    ]
    return json.dumps({"type": "FeatureCollection", "features": feats}, indent=1)


def summary(pm: PlantMap, config: dict, source: str) -> dict:
    upm = pm.frame.units_per_m
    n_rows = len(pm.rows)
    lengths = [r.length_m for r in pm.rows if r.plants]
    mean_len = float(np.mean(lengths)) if lengths else 0.0
    area_ha = n_rows * config["row_spacing_m"] * mean_len / 1e4
    return {
        "source": source,
        "method": config.get("method", "voting"),
        "parameters": config,
        "units_per_m": round(upm, 6),
        "units": pm.units_note,
        "rows": {
            "count": n_rows,
            "azimuth_deg": None
            if pm.row_azimuth_deg is None
            else round(pm.row_azimuth_deg, 3),
            "angle_in_cloud_deg": round(pm.row_angle_input_deg, 3),
            "spacing_cloud_units": round(pm.measured_row_spacing, 6),
            "spacing_m": round(pm.measured_row_spacing / upm, 5),
            "per_row": [asdict(r) for r in pm.rows],
        },
        "plants": len(pm.plants),
        "plants_per_row": [r.plants for r in pm.rows],
        "stand_density_plants_per_ha": round(len(pm.plants) / area_ha)
        if area_ha > 0
        else None,
        "gaps": sum(r.gaps for r in pm.rows),
        "probable_doubles": [p.plant_id for p in pm.plants if p.probable_double],
        "height_m": pm.stats.get("height_m", {}),
        "spacing_m": spacing_stats(pm),
        "height_base": pm.stats.get("height_base", "soil"),
        # the map held against the planter (processing/selfcheck.py)
        "self_check": pm.stats.get("self_check", {}),
        "stats": {
            k: v
            for k, v in pm.stats.items()
            if k not in ("height_m", "timings_s", "self_check")
        },
        "timings_s": pm.stats.get("timings_s", {}),
    }


def spacing_stats(pm: PlantMap) -> dict:
    """The spacing of neighbours along each row (metres): mean, SD and their ratio,
    the coefficient of variation an agronomist reads as the stand's uniformity
    (a planter's spacing CV; emergence gaps and doubles raise it)."""
    gaps = []
    for r in pm.rows:
        xyz = np.array([[p.x, p.y, p.z] for p in pm.plants if p.row == r.row])
        if len(xyz) >= 2:
            gaps.append(np.diff(np.sort(pm.frame.to_aligned(xyz)[:, 0])))
    d = np.concatenate(gaps) if gaps else np.empty(0)
    if len(d) < 2:
        return {"mean": None, "sd": None, "cv": None, "neighbours": int(len(d))}
    mean, sd = float(np.mean(d)), float(np.std(d, ddof=1))
    return {
        "mean": round(mean, 4),
        "sd": round(sd, 4),
        "cv": round(sd / mean, 4) if mean > 0 else None,
        "neighbours": int(len(d)),
    }


def write_summary(path: Path, data: dict) -> Path:
    return write_text(path, json.dumps(data, indent=2, default=_json_default) + "\n")


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o).__name__)


def read_table(path: Path, required: list[str]) -> dict[str, np.ndarray]:
    """A CSV of plants or truth as columns; EvaluationError naming the problem."""
    path = Path(path)
    if not path.is_file():
        raise EvaluationError(f"{path}: no such file")
    try:
        with open(path, newline="") as fh:
            rows = list(csv.DictReader(fh))
    except (UnicodeDecodeError, csv.Error) as exc:
        raise EvaluationError(f"{path}: not a CSV table ({exc})") from exc
    if not rows:
        header = path.read_text(errors="replace").splitlines()[:1]
        if header and all(c in header[0] for c in required):
            return {c: np.empty(0) for c in required}
        raise EvaluationError(f"{path}: the table is empty")
    missing = [c for c in required if c not in rows[0]]
    if missing:
        raise EvaluationError(f"{path}: missing column(s) {', '.join(missing)}")
    out = {}
    for c in rows[0]:
        try:
            out[c] = np.array([float(r[c]) for r in rows])
        except (TypeError, ValueError):
            if c in required:
                bad = next(i for i, r in enumerate(rows) if not _is_float(r[c]))
                raise EvaluationError(
                    f"{path}: line {bad + 2}: column {c} is not a number: {rows[bad][c]!r}"
                ) from None
    return out


def read_geojson_points(path: Path) -> dict[str, np.ndarray]:
    """Points of a GeoJSON FeatureCollection as lat, lon and numeric properties."""
    try:
        data = json.loads(Path(path).read_text())
        feats = data["features"]
        lon = np.array([f["geometry"]["coordinates"][0] for f in feats], float)
        lat = np.array([f["geometry"]["coordinates"][1] for f in feats], float)
    except (OSError, ValueError, KeyError, TypeError, IndexError) as exc:
        raise EvaluationError(
            f"{path}: not a GeoJSON FeatureCollection of Points ({exc})"
        ) from exc
    out = {"lat": lat, "lon": lon}
    for key in ("plant_id", "row", "height_m", "double_of"):
        if feats and key in feats[0].get("properties", {}):
            out[key] = np.array(
                [f["properties"].get(key, np.nan) for f in feats], float
            )
    return out


def _is_float(s) -> bool:
    try:
        float(s)
        return True
    except (TypeError, ValueError):
        return False


def write_segments(path: Path, cloud, labels: np.ndarray) -> Path:
    """The cloud as a PLY with a ``plant_id`` per point (-1: soil or unassigned),
    in the cloud's own frame: per-plant segments for CloudCompare or open3d."""
    from plyfile import PlyData, PlyElement

    from processing.atomic import atomic_path

    ftype = "f8" if np.abs(cloud.xyz).max(initial=0) > 1e4 else "f4"
    dtype = [("x", ftype), ("y", ftype), ("z", ftype), ("plant_id", "i4")]
    if cloud.rgb is not None:
        dtype += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
    v = np.empty(len(cloud.xyz), dtype=dtype)
    v["x"], v["y"], v["z"] = cloud.xyz.T
    v["plant_id"] = labels
    if cloud.rgb is not None:
        v["red"], v["green"], v["blue"] = cloud.rgb.T
    with atomic_path(path) as tmp:
        PlyData([PlyElement.describe(v, "vertex")]).write(str(tmp))
    return Path(path)


def height_profile_csv(pm) -> str:
    """row, along_m (along the row, from the plot's first plant end), x, y (the
    input frame), height_m (tallest plant over the soil mesh; empty: no plant)."""
    p = pm.profile
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["row", "along_m", "x", "y", "height_m"])
    row_y = np.array([r.offset_m for r in pm.rows])
    ys = (
        row_y[np.clip(p.row, 0, len(row_y) - 1)] if len(row_y) else np.zeros(len(p.row))
    )
    xy = pm.frame.to_input(np.column_stack([p.x_m, ys, np.zeros(len(p.x_m))]))
    for r, a, (x, y, _), h in zip(p.row, p.x_m, xy, p.height_m):
        w.writerow(
            [
                int(r),
                f"{a:.3f}",
                f"{x:.4f}",
                f"{y:.4f}",
                "" if not np.isfinite(h) else f"{h:.4f}",
            ]
        )
    return buf.getvalue()
