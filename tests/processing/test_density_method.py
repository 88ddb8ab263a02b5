"""The ToF paper's method on a small ToF-like field: density maxima, the radius
filter, per-plant segmentation with local RANSAC and DBSCAN, heights over the soil,
the height profile against the soil mesh, the labelled cloud; and --method auto."""

from __future__ import annotations

import json

import numpy as np
from plyfile import PlyData

from benchmarks.methods_bench import profile_error_cm
from mission.cli import main
from processing import locate as locate_stage
from processing.cloud import PointCloud
from processing.cloud_io import write_cloud
from processing.evaluate import score_map
from processing.localization import density_method as dm
from processing.localization.config import LocateConfig
from processing.localization.density_method import locate, radius_filter


def _cfg(spec, **kw):
    return LocateConfig(
        row_spacing_m=spec.row_spacing_m,
        seed_spacing_m=spec.seed_spacing_m,
        stalk_diameter_m=spec.stalk_diameter_m[1] * 1.3,
        method="density",
        **kw,
    )


def test_radius_filter_keeps_the_densest_of_close_maxima():
    peaks = np.array([[0, 0, 9.0], [0.03, 0, 8.0], [0.2, 0, 7.0], [0.22, 0.01, 1.0]])
    assert list(radius_filter(peaks, 0.05)) == [0, 2]


def _partition(labels):
    """A labelling as the set of its clusters (sets of point indices) and its noise."""
    clusters = {frozenset(np.flatnonzero(labels == k)) for k in set(labels) - {-1}}
    return clusters, frozenset(np.flatnonzero(labels < 0))


def test_a_dense_call_is_clustered_on_weighted_cells_as_on_its_points(monkeypatch):
    """Two seedlings scanned close (thousands of points within the reach of each),
    a sparse run of points between them too thin to join them, a tight clump of
    six points in one cell (a cluster, as DBSCAN's five points make a core, where
    one unweighted cell would be noise) and strays: the cells, weighted by their
    points, give the clusters and the noise the points give."""
    rng = np.random.default_rng(3)
    eps = 0.03
    blobs = [rng.normal(c, 0.01, (4000, 3)) for c in ([0, 0, 0.05], [0.3, 0, 0.05])]
    run = np.column_stack([np.linspace(0.06, 0.24, 4), np.zeros(4), np.full(4, 0.05)])
    clump = rng.normal([0.15, 0.3, 0.05], 0.001, (6, 3))
    strays = rng.uniform([-0.5, 0.5, 0], [0.5, 1.0, 0.3], (20, 3))
    pts = np.vstack(blobs + [run, clump, strays])
    calls = []
    from sklearn.cluster import DBSCAN

    class Counted(DBSCAN):
        def fit(self, X, y=None, sample_weight=None):
            calls.append(len(X))
            return super().fit(X, y, sample_weight)

    monkeypatch.setattr("sklearn.cluster.DBSCAN", Counted)
    dense = dm.dbscan(pts, eps)
    assert calls and calls[0] < len(pts) / dm.DENSE_SHARE  # the cells were clustered
    monkeypatch.setattr(dm, "DENSE_SHARE", 10**9)  # the points themselves, open3d
    plain = dm.dbscan(pts, eps)
    assert len(calls) == 1
    assert _partition(dense) == _partition(plain)
    clusters, noise = _partition(plain)
    assert len(clusters) == 3 and noise >= set(range(8010, len(pts)))


def test_tof_field_stems_heights_and_profile(tof_small):
    fld, sc = tof_small
    cfg = _cfg(fld.spec, units="m")
    pm = locate(PointCloud(sc.xyz, sc.rgb), cfg)
    s = score_map(pm.plants, sc.truth, fld.spec.seed_spacing_m / 2, 1.0)
    # a quarter of the preset's points (300 k): 94 % found at 97 % measured; the
    # full preset's figures are the benchmark's (README)
    assert s.found >= 0.92 and s.precision >= 0.93
    assert s.stem_error_mean_cm <= 1.5 and s.height_mae_cm <= 2.0
    assert profile_error_cm(pm, sc.truth, cfg.stalk_diameter_m, 1.0) <= 1.0
    # every plant owns points, and they stand round its stem
    lab = pm.labels
    assert lab.shape == (len(sc.xyz),)
    ids = {p.plant_id for p in pm.plants}
    assert set(np.unique(lab[lab >= 0])) == ids
    for p in pm.plants[:: max(1, len(pm.plants) // 20)]:
        pts = sc.xyz[lab == p.plant_id]
        d = np.hypot(pts[:, 0] - p.x, pts[:, 1] - p.y)
        assert np.median(d) < fld.spec.seed_spacing_m / 2


def test_locate_writes_profile_and_segments(tof_small, tmp_path):
    fld, sc = tof_small
    cloud = tmp_path / "cloud.ply"
    write_cloud(cloud, PointCloud(sc.xyz, sc.rgb))
    out = tmp_path / "map"
    written = locate_stage.main(_cfg(fld.spec), cloud, out)
    rows = (out / "height_profile.csv").read_text().splitlines()
    assert rows[0] == "row,along_m,x,y,height_m" and len(rows) > 500
    assert written["height_profile_png"].stat().st_size > 10_000
    seg = PlyData.read(str(out / "segments.ply"))["vertex"]
    assert len(seg) == len(sc.xyz) and (np.asarray(seg["plant_id"]) >= 0).sum() > 1000
    s = json.loads((out / "summary.json").read_text())
    assert s["method"] == "density" and s["stats"]["stems_resolved"]


def test_auto_chooses_by_what_the_cloud_shows(tof_small, tmp_path, capsys):
    fld, sc = tof_small
    cfg = _cfg(fld.spec, units="m").with_(method="auto")
    assert locate_stage.choose_method(PointCloud(sc.xyz), cfg)[0] == "voting"
    # the same field seen from above: its plants' points in the lowest quarter of
    # the canopy mostly hidden (as a video's dense cloud from altitude has them)
    al_z = sc.xyz[:, 2] - np.percentile(sc.xyz[:, 2], 5)
    rng = np.random.default_rng(0)
    hidden = (al_z > 0.04) & (al_z < 0.1) & (rng.random(len(al_z)) < 0.95)
    above = PointCloud(sc.xyz[~hidden], sc.rgb[~hidden])
    method, why = locate_stage.choose_method(above, cfg)
    assert method == "density" and "not resolved" in why
    p = tmp_path / "above.ply"
    write_cloud(p, above)
    rc = main(
        [
            "locate",
            str(p),
            "--row-spacing",
            str(fld.spec.row_spacing_m),
            "--seed-spacing",
            str(fld.spec.seed_spacing_m),
            "--units",
            "m",
            "--method",
            "auto",
            "--no-picture",
            "-o",
            str(tmp_path / "m"),
        ]
    )
    assert rc == 0
    assert "auto: density" in capsys.readouterr().out


def test_without_stems_a_maximum_must_stand_within_a_plant_lean_of_its_row():
    """The canopy fallback takes a maximum for a plant's top only within the lean
    of a top from its row (6 degrees at canopy height, plus 1 cm); a leaf of a
    neighbour lying across the row 10 cm out is not a plant."""
    from types import SimpleNamespace

    from processing.localization.density_method import _canopy_maxima

    rng = np.random.default_rng(0)

    def blob(x, y, n=400):
        return np.column_stack(
            [rng.normal(x, 0.01, n), rng.normal(y, 0.01, n), rng.uniform(0.4, 0.7, n)]
        )

    # row at y = 0: tops at 4 cm (leaning) and 0 cm; a leaf mass at 10 cm
    p = np.vstack([blob(0.0, 0.04), blob(0.4, 0.0), blob(0.8, 0.10)])
    sl = SimpleNamespace(canopy_m=0.7, plant_mask=np.ones(len(p), bool))
    measured, votes, members = _canopy_maxima(p, np.array([0.0]), 0.12, 0.09, sl)
    xs = sorted(round(m.x_m, 1) for m in measured)
    assert xs == [0.0, 0.4]
    assert all(0.6 < m.height_m < 0.75 for m in measured)


def _doubled(pm, seed_spacing_m: float):
    """``pm`` with a second plant beside every plant, a fifth of the spacing along
    its row: what a method that counts each plant twice gives."""
    from dataclasses import replace

    along = pm.frame.rotation[0] * 0.2 * seed_spacing_m * pm.frame.units_per_m
    twins = tuple(
        replace(p, plant_id=p.plant_id + 10_000, x=p.x + along[0], y=p.y + along[1])
        for p in pm.plants
    )
    return replace(pm, plants=pm.plants + twins)


def test_auto_keeps_the_map_nearer_the_planter(tof_small, monkeypatch):
    """Where the stalks look unresolved, auto maps the cloud both ways and keeps the
    map that stands nearer to what was sown; a method that fails leaves the other."""
    from processing.errors import LocateError
    from processing.localization.voting_method import locate as vote

    fld, sc = tof_small
    cfg = _cfg(fld.spec, units="m").with_(method="auto")
    cloud = PointCloud(sc.xyz)
    good = vote(cloud, cfg.with_(method="voting"))
    bad = _doubled(good, cfg.seed_spacing_m)

    def fail(*_a, **_k):
        raise LocateError("no crop rows found")

    monkeypatch.setattr(locate_stage, "choose_method", lambda c, k: ("density", "x"))
    for voting, density, kept, expect in [
        (good, bad, "voting", good),
        (bad, good, "density", good),
        (fail, bad, "density", bad),  # the only map, however poor
        (good, fail, "voting", good),
    ]:
        methods = {
            "voting": voting if callable(voting) else (lambda *a, m=voting, **k: m),
            "density": density if callable(density) else (lambda *a, m=density, **k: m),
        }
        monkeypatch.setattr(locate_stage, "METHODS", methods)
        pm, method, why = locate_stage.locate_auto(cloud, cfg)
        assert method == kept and "both tried" in why
        assert pm is expect
    monkeypatch.setattr(locate_stage, "METHODS", {"voting": fail, "density": fail})
    try:
        locate_stage.locate_auto(cloud, cfg)
    except LocateError as exc:
        assert "no crop rows" in str(exc)
    else:
        raise AssertionError("both methods failed, and auto gave a map")


def _stalk_cloud(rng, pieces, axis=(0.0, 0.0), leaf=None):
    """Soil (z = 0) over 30 cm square, a stalk 1 cm across on ``axis`` seen in
    ``pieces`` (z ranges), and an optional leaf blob (centre, z)."""
    soil = np.column_stack(
        [rng.uniform(-0.15, 0.15, (3000, 2)), rng.normal(0, 0.002, 3000)]
    )
    parts = [soil]
    for lo, hi in pieces:
        n = int(400 * (hi - lo))
        a = rng.uniform(0, 2 * np.pi, n)
        parts.append(
            np.column_stack(
                [
                    axis[0] + 0.005 * np.cos(a),
                    axis[1] + 0.005 * np.sin(a),
                    rng.uniform(lo, hi, n),
                ]
            )
        )
    if leaf is not None:
        (lx, ly), lz = leaf
        parts.append(
            np.column_stack(
                [
                    rng.normal(lx, 0.01, 150),
                    rng.normal(ly, 0.01, 150),
                    rng.normal(lz, 0.01, 150),
                ]
            )
        )
    return np.vstack(parts)


def test_a_stalk_seen_in_pieces_is_segmented_on_its_axis():
    """The stalk's lowest 25 cm and, after a 35 cm hole, the rest up to 1.2 m: the
    cluster nearest the axis is the upper piece, which does not reach the soil, so
    the paper's rule refuses the plant; the clusters on the axis together do. A
    leaf blob floating off the stalk is refused either way."""
    from scipy.spatial import cKDTree

    from processing.localization.density_method import AXIS_M, _segment

    rng = np.random.default_rng(3)
    pts = _stalk_cloud(rng, [(0.01, 0.25), (0.6, 1.2)])
    tree = cKDTree(pts[:, :2])
    args = (pts, pts[:, 2], tree, 0.0, 0.0, 0.06, 0.01, rng, 0.05)
    assert _segment(*args) is None
    seg = _segment(*args, AXIS_M)
    assert seg is not None
    _, sx, sy, top, _ = seg
    assert np.hypot(sx, sy) < 0.01 and abs(top - 1.2) < 0.05
    # a leaf at 50 cm, 4 cm off a stalk that stands whole: not on the leaf's axis
    pts = _stalk_cloud(rng, [(0.01, 0.3)], axis=(0.04, 0.0), leaf=((0.0, 0.0), 0.5))
    tree = cKDTree(pts[:, :2])
    args = (pts, pts[:, 2], tree, 0.0, 0.0, 0.06, 0.01, rng, 0.02)
    assert _segment(*args) is None and _segment(*args, AXIS_M) is None


def test_a_tall_tof_field_is_read_in_its_stalks_zone():
    """Development ToF field 44 of the family: maize 1.7-2.4 m, leaves across
    rows 0.78 m apart, stalks seen in part, 0.5 M points. The whole plants'
    density peaks on leaves and the paper's segmentation refuses stalks seen in
    pieces: 60 % found at 94 %, height MAE 15 cm, before the histogram was read
    in the stalks' zone, a stalk in pieces was weighed by the row prior and a
    leaning top was followed up its stalk (measured 95 % at 100 %, 4.0 cm)."""
    from tests.processing.test_localization_stages import _family_cloud

    spec, sc = _family_cloud(44, "tof", 500_000)
    cfg = _cfg(spec, units="m")
    pm = locate(PointCloud(sc.xyz, sc.rgb), cfg)
    s = score_map(pm.plants, sc.truth, spec.seed_spacing_m / 2, 1.0)
    assert s.found >= 0.9 and s.precision >= 0.95
    assert s.height_mae_cm <= 6.0


def test_no_plant_point_in_the_stalks_zone_is_no_plant_on_the_rows(
    tof_small, monkeypatch
):
    """Plants whose every point stands above the stalks' zone (a canopy seen
    from above with its stalks lost, or a frame read upside down) leave the
    zone's density empty. That is no plant on the rows, a LocateError, which
    sends an "auto" soil on to a reading without soil: never numpy's error on
    an empty array (a development TLS field, its soil cut, gave that)."""
    import dataclasses

    import pytest

    from processing.errors import LocateError
    from processing.localization import field_frame as ff
    from processing.localization.density_method import STALK_ZONE_M

    separate = ff.separate_soil

    def lifted(*a, **k):  # every plant point a metre over the zone
        s = separate(*a, **k)
        xyz = s.plants_xyz + [0.0, 0.0, STALK_ZONE_M + 1.0]
        return dataclasses.replace(s, plants_xyz=xyz)

    monkeypatch.setattr(ff, "separate_soil", lifted)
    fld, sc = tof_small
    with pytest.raises(LocateError, match="no plant stands on them"):
        locate(PointCloud(sc.xyz, sc.rgb), _cfg(fld.spec, units="m", soil="present"))
