"""The whole voting method on small generated fields, and the locate stage's files."""

import json

import numpy as np
import pytest

from processing import locate as locate_stage
from processing.cloud import PointCloud
from processing.errors import LocateError
from processing.evaluate import score_map
from processing.localization.config import PRESETS, LocateConfig
from processing.localization.voting_method import locate


def _score(fld, sc, pm):
    s = fld.spec
    return score_map(
        pm.plants, sc.truth, s.seed_spacing_m / 2 * s.units_per_m, s.units_per_m
    )


def _cfg(spec, **kw):
    return LocateConfig(
        row_spacing_m=spec.row_spacing_m,
        seed_spacing_m=spec.seed_spacing_m,
        stalk_diameter_m=spec.stalk_diameter_m[1] * 1.3,
        **kw,
    )


def test_dimensionless_cloud1_finds_scale_rows_and_plants(cloud1_small):
    fld, sc = cloud1_small
    pm = locate(PointCloud(sc.xyz, sc.rgb), _cfg(fld.spec))
    assert abs(pm.frame.units_per_m / fld.spec.units_per_m - 1) < 0.01
    assert len(pm.rows) == 5
    s = _score(fld, sc, pm)
    assert s.found >= 0.95 and s.precision >= 0.85
    assert s.stem_error_mean_cm <= 2.0 and s.height_mae_cm <= 3.0


def test_metric_tof_cloud_with_given_units(tof_small):
    fld, sc = tof_small
    pm = locate(PointCloud(sc.xyz, sc.rgb), _cfg(fld.spec, units="m"))
    s = _score(fld, sc, pm)
    assert s.found >= 0.95 and s.precision >= 0.9 and s.stem_error_mean_cm <= 1.5


def test_ours_beats_the_paper_rules_on_position(cloud1_small):
    """Fitted stem bases over cell centres, local soil over one plane."""
    fld, sc = cloud1_small
    ours = _score(fld, sc, locate(PointCloud(sc.xyz), _cfg(fld.spec)))
    paper = _score(
        fld,
        sc,
        locate(
            PointCloud(sc.xyz),
            PRESETS["paper"].with_(
                **vars(_cfg(fld.spec))
                | {
                    "local_ground": False,
                    "occupancy_votes": False,
                    "refine_positions": False,
                    "adaptive_row_tolerance": False,
                    "validate_stems": False,
                }
            ),
        ),
    )
    assert ours.stem_error_mean_cm < paper.stem_error_mean_cm
    assert ours.f1 >= paper.f1 - 0.02


def test_rotation_and_translation_do_not_change_the_result(cloud1_small):
    fld, sc = cloud1_small
    a = locate(PointCloud(sc.xyz), _cfg(fld.spec))
    r = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]])
    moved = sc.xyz @ r.T + [100.0, -50.0, 3.0]
    b = locate(PointCloud(moved), _cfg(fld.spec))
    pa = np.array([[p.x, p.y, p.z] for p in a.plants]) @ r.T + [100.0, -50.0, 3.0]
    pb = np.array([[p.x, p.y, p.z] for p in b.plants])
    assert abs(len(pa) - len(pb)) <= 2
    d = np.min(np.linalg.norm(pa[:, None, :2] - pb[None, :, :2], axis=2), axis=1)
    assert np.median(d) / fld.spec.units_per_m < 0.005


def test_bare_soil_is_a_clear_error():
    rng = np.random.default_rng(0)
    xyz = np.column_stack(
        [
            rng.uniform(0, 4, 50_000),
            rng.uniform(0, 4, 50_000),
            rng.normal(0, 0.004, 50_000),
        ]
    )
    with pytest.raises(LocateError, match="bare ground|no crop rows"):
        locate(PointCloud(xyz), LocateConfig())


def test_random_cloud_has_no_rows():
    rng = np.random.default_rng(0)
    soil_pts = np.column_stack(
        [
            rng.uniform(0, 4, 40_000),
            rng.uniform(0, 4, 40_000),
            rng.normal(0, 0.004, 40_000),
        ]
    )
    blobs = np.column_stack(
        [
            rng.uniform(0, 4, 20_000),
            rng.uniform(0, 4, 20_000),
            rng.uniform(0.05, 0.6, 20_000),
        ]
    )
    with pytest.raises(LocateError, match="no crop rows|no plant"):
        locate(PointCloud(np.vstack([soil_pts, blobs])), LocateConfig())


def test_too_few_points():
    with pytest.raises(LocateError, match="only 10 points"):
        locate(PointCloud(np.zeros((10, 3))), LocateConfig())


def test_stage_writes_the_plant_map(tmp_path, tof_small):
    """plants.csv in the cloud's frame with lat/lon, GeoJSON, summary, picture."""
    from sitl.field_io import write_field

    fld, sc = tof_small
    write_field(tmp_path / "f", fld, sc)
    out = locate_stage.main(
        _cfg(fld.spec), tmp_path / "f" / "cloud.ply", tmp_path / "map"
    )
    assert set(out) == {"plants_csv", "plants_geojson", "summary", "report"}
    header = out["plants_csv"].read_text().splitlines()[0]
    assert header == "plant_id,row,x,y,z,height_m,score,lat,lon"
    gj = json.loads(out["plants_geojson"].read_text())
    lon, lat = gj["features"][0]["geometry"]["coordinates"]
    assert abs(lat - 38.9412) < 0.001 and abs(lon + 92.319) < 0.001
    s = json.loads(out["summary"].read_text())
    assert s["rows"]["count"] == 5 and abs(s["units_per_m"] - 1) < 0.01
    assert 0 <= s["rows"]["azimuth_deg"] < 180
    assert (
        abs(s["rows"]["azimuth_deg"] - (90 - np.degrees(fld.spec.rotation_rad))) < 1.0
    )
    assert s["stand_density_plants_per_ha"] > 50_000
    assert out["report"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list((tmp_path / "map").glob(".*"))  # no temporary files left


@pytest.mark.parametrize(
    "name,rot",
    [
        ("y down, as COLMAP", [[1, 0, 0], [0, 0, 1], [0, -1, 0]]),
        ("upside down", [[1, 0, 0], [0, -1, 0], [0, 0, -1]]),
    ],
)
def test_any_up_axis(cloud1_small, name, rot):
    """An SfM cloud's up can be any axis: the soil and the plants tell which."""
    fld, sc = cloud1_small
    r = np.array(rot, dtype=float)
    truth = []
    for t in sc.truth:
        x, y, z = r @ np.array([t["x"], t["y"], t["z"]])
        truth.append({**t, "x": x, "y": y, "z": z})
    pm = locate(PointCloud(sc.xyz @ r.T), _cfg(fld.spec))
    s = fld.spec
    score = score_map(
        pm.plants, truth, s.seed_spacing_m / 2 * s.units_per_m, s.units_per_m
    )
    assert score.found >= 0.95 and score.precision >= 0.9, name
    assert abs(pm.frame.units_per_m / s.units_per_m - 1) < 0.01


def test_las_in_utm_gives_lat_lon(tmp_path, tof_small):
    """A LAS cloud in a projected CRS (UTM 15N): plants come out in WGS84."""
    import pyproj

    from processing.cloud import GeoReference
    from processing.cloud_io import write_cloud
    from processing.georef import enu_to_wgs84
    from sitl.field_io import DEFAULT_HOME

    fld, sc = tof_small
    to_utm = pyproj.Transformer.from_crs(4326, 32615, always_xy=True)
    ll = enu_to_wgs84(sc.xyz, DEFAULT_HOME)
    e, n = to_utm.transform(ll[:, 1], ll[:, 0])
    utm = np.column_stack([e, n, ll[:, 2]])
    geo = GeoReference(crs_wkt=pyproj.CRS.from_epsg(32615).to_wkt())
    write_cloud(tmp_path / "c.laz", PointCloud(utm, sc.rgb, geo))
    out = locate_stage.main(
        _cfg(fld.spec, units="m"), tmp_path / "c.laz", tmp_path / "m"
    )
    feats = json.loads(out["plants_geojson"].read_text())["features"]
    got = np.array([f["geometry"]["coordinates"][::-1] for f in feats])  # lat, lon
    truth = enu_to_wgs84(
        np.array([[t["x"], t["y"], t["z"]] for t in sc.truth]), DEFAULT_HOME
    )
    m_per_deg = 111_320.0
    d = np.hypot(
        (got[:, None, 0] - truth[None, :, 0]) * m_per_deg,
        (got[:, None, 1] - truth[None, :, 1])
        * m_per_deg
        * np.cos(np.radians(DEFAULT_HOME[0])),
    ).min(axis=1)
    assert len(feats) >= 0.9 * len(sc.truth)
    assert np.median(d) < 0.01  # metres
    # its units not given, a cloud in a metric CRS is read in metres, not at the
    # scale its rows measure (they stray from the planter's nominal spacing)
    out = locate_stage.main(_cfg(fld.spec), tmp_path / "c.laz", tmp_path / "auto")
    s = json.loads(out["summary"].read_text())
    assert s["units_per_m"] == 1.0 and s["units"] == "given as m"
    assert s["rows"]["spacing_m"] != fld.spec.row_spacing_m


def test_a_cloud_without_soil_gives_a_map(tmp_path):
    """The soil cut away (every point below 1.5 cm over it removed, as a cropped or
    TLS cloud): the map comes from the stalks' lowest points, the summary says so,
    and it finds the plants."""
    import json

    from processing import locate as locate_stage
    from processing.cloud import PointCloud
    from processing.evaluate import score_map
    from processing.localization.config import PRESETS as METHOD
    from processing.localization.voting_method import locate as vlocate
    from sitl.field import PRESETS, make_field
    from sitl.field_cloud import sample_cloud
    from sitl.field_io import write_field

    spec = PRESETS["tof"].with_(seed=3, n_points=400_000, soil_cut_m=0.015)
    fld = make_field(spec)
    sc = sample_cloud(fld)
    cfg = METHOD["maize"].with_(
        row_spacing_m=spec.row_spacing_m,
        seed_spacing_m=spec.seed_spacing_m,
        stalk_diameter_m=spec.stalk_diameter_m[1] * 1.3,
    )
    # in metres, as the stage reads the PLY below (its ENU origin georeferences it)
    pm = vlocate(PointCloud(sc.xyz, sc.rgb), cfg.with_(units="m"))
    assert pm.stats["height_base"] == "stalk bases"
    score = score_map(pm.plants, sc.truth, spec.seed_spacing_m / 2)
    # measured: 86 % found at 99 % precision (the same field with its soil: see
    # the presets); the floor leaves room for the sampler
    assert score.found >= 0.8 and score.precision >= 0.95, score
    paths = write_field(tmp_path / "f", fld, sc)
    written = locate_stage.main(cfg, paths["cloud"], tmp_path / "map", picture=False)
    s = json.loads(written["summary"].read_text())
    assert s["height_base"] == "stalk bases" and s["plants"] == len(pm.plants)
