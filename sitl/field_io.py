"""Writing a simulated field to disk: cloud, truth.csv, plot.geojson."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np

from processing.atomic import write_text
from processing.cloud import GeoReference, PointCloud
from processing.cloud_io import write_cloud
from processing.georef import enu_to_wgs84
from sitl.field import Field
from sitl.field_cloud import SampledCloud

DEFAULT_HOME = (
    38.9412,
    -92.3190,
    240.0,
)  # lat, lon, alt (m): a research farm in Missouri
TRUTH_COLUMNS = ["plant_id", "row", "x", "y", "z", "height_m", "double_of"]


def truth_csv(rows: list[dict]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, TRUTH_COLUMNS, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow(
            {
                k: (f"{r[k]:.6f}" if isinstance(r[k], float) else r[k])
                for k in TRUTH_COLUMNS
            }
        )
    return buf.getvalue()


def plot_feature(fld: Field, home=DEFAULT_HOME) -> dict:
    """The plot as a farmer would draw it: its boundary in WGS84 and the crop values."""
    s = fld.spec
    x0, x1, y0, y1 = fld.extent_m
    corners = np.array(
        [[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0], [x0, y0, 0]]
    )
    c, sn = np.cos(s.rotation_rad), np.sin(s.rotation_rad)
    enu = corners @ np.array([[c, sn, 0], [-sn, c, 0], [0, 0, 1]])
    ll = enu_to_wgs84(enu, home)
    return {
        "type": "Feature",
        "properties": {
            "name": f"simulated {s.name} (seed {s.seed})",
            "crop": "maize",
            "row_spacing_m": s.row_spacing_m,
            "seed_spacing_m": s.seed_spacing_m,
            "stalk_diameter_m": round(s.stalk_diameter_m[1] * 1.3, 4),
            "row_azimuth_deg": round(float(np.degrees(np.arctan2(c, sn)) % 180), 3),
            "rows": s.n_rows,
        },
        "geometry": {
            "type": "Polygon",
            "coordinates": [[[round(a[1], 9), round(a[0], 9)] for a in ll]],
        },
    }


def write_field(
    out_dir: Path, fld: Field, sc: SampledCloud, fmt: str = "ply", home=DEFAULT_HOME
) -> dict[str, Path]:
    """cloud.<fmt>, truth.csv and plot.geojson. A metric, untilted cloud is ENU
    metres about ``home`` and says so (georeferenced)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    s = fld.spec
    geo = None
    if s.units_per_m == 1.0 and s.tilt_deg == 0.0 and s.offset == (0.0, 0.0, 0.0):
        geo = GeoReference(origin_lat_lon_alt=home)
    cloud = PointCloud(sc.xyz, sc.rgb, geo)
    paths = {
        "truth": write_text(out_dir / "truth.csv", truth_csv(sc.truth)),
        "plot": write_text(
            out_dir / "plot.geojson", json.dumps(plot_feature(fld, home), indent=1)
        ),
    }
    path = out_dir / f"cloud.{fmt}"
    if fmt in ("ply", "las", "laz", "npy"):
        write_cloud(path, cloud)
    elif fmt in ("xyz", "csv", "txt"):
        sep = "," if fmt == "csv" else " "
        data = np.column_stack([sc.xyz, sc.rgb])
        header = (
            sep.join(["x", "y", "z", "red", "green", "blue"]) if fmt == "csv" else ""
        )
        np.savetxt(
            path,
            data,
            fmt=["%.5f"] * 3 + ["%d"] * 3,
            delimiter=sep,
            header=header,
            comments="",
        )
    elif fmt == "pcd":
        import open3d as o3d

        pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(sc.xyz))
        pcd.colors = o3d.utility.Vector3dVector(sc.rgb / 255.0)
        o3d.io.write_point_cloud(str(path), pcd)
    else:
        raise ValueError(f"unknown cloud format {fmt!r}")
    paths["cloud"] = path
    return paths
