"""The map's self-check against the planter: quiet on a good map, a warning in
plain words on a doubled or an off-row one; it never edits the map."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from processing.cloud import PointCloud
from processing.localization.config import PRESETS
from processing.localization.voting_method import locate
from processing.selfcheck import check


@pytest.fixture(scope="module")
def good_map(cloud1_small):
    fld, sc = cloud1_small
    s = fld.spec
    cfg = PRESETS["maize"].with_(
        row_spacing_m=s.row_spacing_m,
        seed_spacing_m=s.seed_spacing_m,
        stalk_diameter_m=s.stalk_diameter_m[1] * 1.3,
    )
    return locate(PointCloud(sc.xyz, sc.rgb), cfg), s


def _moved(pm, plants_aligned):
    """Plants at new aligned positions (x along the row, y across), in the map's
    input frame."""
    xyz = pm.frame.to_input(np.asarray(plants_aligned))
    return [
        replace(p, plant_id=k, x=float(a), y=float(b), z=float(c))
        for k, (p, (a, b, c)) in enumerate(zip(list(pm.plants) * 2, xyz))
    ]


def test_quiet_on_a_good_map(good_map):
    pm, s = good_map
    c = check(pm, s.seed_spacing_m, s.row_spacing_m)
    assert c["warnings"] == [], c
    assert c["close_neighbour_share"] < 0.15 and 0.5 < c["stand_per_seed"] < 1.2


def test_warns_on_a_doubled_map(good_map):
    """Every plant found twice, 0.3 of the seed spacing apart along its row."""
    pm, s = good_map
    al = pm.frame.to_aligned(np.array([[p.x, p.y, p.z] for p in pm.plants]))
    twin = al + [0.3 * s.seed_spacing_m, 0.0, 0.0]
    doubled = replace(pm, plants=tuple(_moved(pm, np.vstack([al, twin]))))
    before = [(p.x, p.y) for p in doubled.plants]
    c = check(doubled, s.seed_spacing_m, s.row_spacing_m)
    assert any("counted twice" in w for w in c["warnings"]), c
    assert any("neighbours stand closer than 0.4" in w for w in c["warnings"])
    assert [(p.x, p.y) for p in doubled.plants] == before  # warns, never edits


def test_warns_on_an_off_row_map(good_map):
    """A third of the plants moved 0.35 row spacings into the inter-row."""
    pm, s = good_map
    al = pm.frame.to_aligned(np.array([[p.x, p.y, p.z] for p in pm.plants]))
    al[::3, 1] += 0.35 * s.row_spacing_m
    off = replace(pm, plants=tuple(_moved(pm, al)[: len(al)]))
    c = check(off, s.seed_spacing_m, s.row_spacing_m)
    assert any("from their row line" in w for w in c["warnings"]), c
    assert c["off_row_share"] > 0.3


def test_warns_on_plants_scattered_about_their_row(good_map):
    """A third of the plants 9 cm across their row (leaves taken for stems, within
    the row tolerance and far from the inter-row), and quiet where every plant
    stands 2 cm off its line, as a planter's scatter leaves them."""
    pm, s = good_map
    al = pm.frame.to_aligned(np.array([[p.x, p.y, p.z] for p in pm.plants]))
    leafy = al.copy()
    leafy[::3, 1] += np.where(np.arange(len(al))[::3] % 2, 0.09, -0.09)
    c = check(replace(pm, plants=tuple(_moved(pm, leafy)[: len(al)])), *_planter(s))
    assert any("from their own row's line" in w for w in c["warnings"]), c
    assert c["scattered_share"] > 0.3 and c["off_row_share"] == 0.0
    sown = al.copy()
    sown[:, 1] += np.where(np.arange(len(al)) % 2, 0.02, -0.02)
    c = check(replace(pm, plants=tuple(_moved(pm, sown)[: len(al)])), *_planter(s))
    assert c["warnings"] == [] and c["scattered_share"] < 0.05, c


def test_warns_where_many_stems_were_placed_by_their_row_line(good_map):
    """The map says (stats "stems_across_rows", lateral.onto_rows) that a third of
    its stems were measured off their row's line with no stalk seen from the soil
    up and placed toward it: the self-check says so; the good map's own reading
    places under a fifth and stays quiet."""
    pm, s = good_map
    own = pm.stats["stems_across_rows"]
    assert own["stems"] == len(pm.plants)
    assert check(pm, *_planter(s))["placed_share"] <= 0.2
    n = len(pm.plants)
    said = dict(own, placed=n // 3 + 1, core_sd_cm=1.1, wide_sd_cm=4.6)
    c = check(replace(pm, stats={**pm.stats, "stems_across_rows": said}), *_planter(s))
    assert any("placed toward the line" in w for w in c["warnings"]), c
    assert any(
        "by 4.6 cm, where the others stand within 1.1 cm" in w for w in c["warnings"]
    )


def _planter(s):
    return s.seed_spacing_m, s.row_spacing_m


def test_rows_that_run_another_way_than_planted_are_warned_of():
    from processing.selfcheck import row_angle_warning

    # half a degree over 5 m rows: the ends 2 cm off, well inside half a seed spacing
    assert row_angle_warning(20.5, 20.0, 4.8, 0.18) is None
    # 4.9 degrees over 3.4 m rows: the ends 14 cm off, past half of 19 cm
    w = row_angle_warning(13.2, 18.09, 3.39, 0.193)
    assert w and "13.2 deg" in w and "18.1 deg" in w and "14 cm off" in w
    # bearings of rows wrap at 180: 179 and 1 are 2 degrees apart
    assert row_angle_warning(179.0, 1.0, 3.0, 0.18) is None
    assert row_angle_warning(179.0, 1.0, 10.0, 0.18) is not None


def test_survey_locate_checks_the_rows_against_the_plot_s_azimuth(tmp_path):
    """The same cloud, its plot file's row_azimuth_deg true and then 10 deg off."""
    import json
    import subprocess
    import sys

    def survey(*args):
        return subprocess.run(
            [sys.executable, "-m", "mission", *map(str, args)],
            capture_output=True,
            text=True,
            timeout=300,
        )

    f = tmp_path / "f"
    assert (
        survey(
            "sitl", "field", "--preset", "tof", "--points", "200000", "-o", f
        ).returncode
        == 0
    )
    plot = json.loads((f / "plot.geojson").read_text())
    for name, turn in (("true", 0.0), ("off", 10.0)):
        p = json.loads(json.dumps(plot))
        p["properties"]["row_azimuth_deg"] = (
            p["properties"]["row_azimuth_deg"] + turn
        ) % 180
        (tmp_path / f"{name}.geojson").write_text(json.dumps(p))
        r = survey(
            "locate",
            f / "cloud.ply",
            "--plot",
            tmp_path / f"{name}.geojson",
            "--no-picture",
            "-o",
            tmp_path / name,
        )
        assert r.returncode == 0, r.stderr
        warns = json.loads((tmp_path / name / "summary.json").read_text())[
            "self_check"
        ]["warnings"]
        assert any("the rows run at" in w for w in warns) == (turn > 0), warns
