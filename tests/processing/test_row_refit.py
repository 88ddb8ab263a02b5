"""The rows refitted on the sure stems: a comb a few degrees or per cent off is put
right, a right one is left alone."""

from dataclasses import replace

import numpy as np
import pytest

from processing.cloud import PointCloud
from processing.evaluate import score_map
from processing.localization import field_frame as ff
from processing.localization import row_refit
from processing.localization.config import LocateConfig
from processing.localization.voting_method import locate


def _stems(rng, slope=0.0, step=0.76, n_rows=4, per_row=25, sd=0.012, leaves=0.1):
    """Stems on ``n_rows`` rows ``step`` apart, tilted by ``slope`` in the frame,
    with a share of leaf peaks strewn across the rows."""
    x = rng.uniform(0.0, 4.0, (n_rows, per_row))
    row = np.repeat(np.arange(n_rows), per_row)
    y = (np.arange(n_rows)[:, None] * step + slope * x).ravel() + rng.normal(
        0, sd, x.size
    )
    leaf = rng.random(x.size) < leaves
    y[leaf] += rng.uniform(-0.15, 0.15, leaf.sum())
    return np.column_stack([x.ravel(), y]), row


@pytest.mark.parametrize("seed", range(3))
def test_rows_a_few_degrees_and_per_cent_off_are_refitted(seed):
    rng = np.random.default_rng(seed)
    xy, row = _stems(rng, slope=np.tan(np.radians(3.0)), step=0.80)
    f = row_refit.fit(xy, row, np.ones(len(xy), bool))
    assert abs(np.degrees(np.arctan(f.slope)) - 3.0) < 0.3
    assert abs(f.step_m - 0.80) < 0.015
    assert row_refit.material(f, 0.76, 0.05, scale_free=True) == (True, True)
    # the units were given: the rows' step is the rows', not the scale's
    assert row_refit.material(f, 0.76, 0.05, scale_free=False) == (True, False)


@pytest.mark.parametrize("seed", range(5))
def test_rows_where_the_comb_put_them_are_left_alone(seed):
    xy, row = _stems(np.random.default_rng(seed))
    f = row_refit.fit(xy, row, np.ones(len(xy), bool))
    assert row_refit.material(f, 0.76, 0.05, scale_free=True) == (False, False)


def test_one_row_of_sure_stems_fixes_no_angle():
    xy, row = _stems(np.random.default_rng(0), n_rows=2)
    sure = row == 0
    sure[np.flatnonzero(row == 1)[:3]] = True  # three fix no line
    assert row_refit.fit(xy, row, sure) is None


def test_a_comb_turned_and_scaled_wrong_is_put_right_by_the_stems(
    cloud1_small, monkeypatch
):
    """The field's frame turned 2.5 degrees and scaled 6 % off, as a sparse tall
    canopy's comb can read it: the rows' ends stand 8 cm off their lines and the
    seed spacing reads 6 % wrong. The map, made again in the refitted frame, finds
    the plants as in the right one, their heights in metres and the rows' bearing
    as the right frame reads them."""
    fld, sc = cloud1_small
    spec = fld.spec
    cfg = LocateConfig(
        row_spacing_m=spec.row_spacing_m,
        seed_spacing_m=spec.seed_spacing_m,
        stalk_diameter_m=spec.stalk_diameter_m[1] * 1.3,
    )
    find = ff.find_frame

    def off(xyz, cfg_, rng, timer):
        plane, rs, rot, upm = find(xyz, cfg_, rng, timer)
        n, old_nr = rot[2], rot[1]
        e1, e2 = ff.plane_basis(n)
        angle = rs.angle_rad + np.radians(2.5)
        nr = np.cos(angle) * e1 + np.sin(angle) * e2
        # each row's line through the plot's middle, turned about that point
        c = xyz.mean(axis=0)
        on_rows = c + (rs.offsets - c @ old_nr)[:, None] * old_nr
        bad = replace(
            rs,
            angle_rad=angle,
            offsets=np.sort(on_rows @ nr),
            spacing=rs.spacing * 1.06,
        )
        return plane, bad, np.vstack([np.cross(nr, n), nr, n]), upm * 1.06

    monkeypatch.setattr(ff, "find_frame", off)
    cloud = PointCloud(sc.xyz, sc.rgb)
    gate = spec.seed_spacing_m / 2 * spec.units_per_m

    def score(pm):
        return score_map(pm.plants, sc.truth, gate, spec.units_per_m)

    pm = locate(cloud, cfg)
    notes = pm.stats["rows_refitted"]
    assert notes and abs(sum(n["turned_deg"] for n in notes) + 2.5) < 0.5
    assert abs(pm.frame.units_per_m / spec.units_per_m - 1) < 0.01
    s = score(pm)
    assert s.found >= 0.95 and s.precision >= 0.9
    # without the refit the plants are still found (the row check widens to the
    # turn), but every height is read 6 % long and the rows' bearing is off
    unfitted_pm = locate(cloud, cfg.with_(refit_rows=False))
    unfitted = score(unfitted_pm)
    assert s.height_mae_cm <= 1.5 < 2.5 <= unfitted.height_mae_cm
    monkeypatch.setattr(ff, "find_frame", find)
    right = locate(cloud, cfg.with_(refit_rows=False))
    # within what moves the rows' ends by half the row check (no refit is made for less)
    assert abs(pm.row_angle_input_deg - right.row_angle_input_deg) < 0.5
    assert abs(unfitted_pm.row_angle_input_deg - right.row_angle_input_deg) > 2.0


def test_a_row_the_comb_drew_off_its_place_goes_back_onto_the_rows_step():
    """Three rows 1.18 m apart; the comb put the third 0.5 m off (weeds beyond it)
    and too few sure plants stand on it to fit its own line: it goes where the
    fitted rows' step puts it. A row the comb placed well moves with its rows."""
    xy, row = _stems(np.random.default_rng(1), step=1.18, n_rows=3)
    sure = row < 2
    f = row_refit.fit(xy, row, sure)
    comb = np.array([0.0, 1.18, 2.86])
    ys, moved = row_refit.rows_at(f, comb, 2.0, 1.18, 0.05)
    assert abs(ys[2] - 2.36) < 0.03 and moved[2]
    ys, moved = row_refit.rows_at(f, np.array([0.0, 1.18, 2.37]), 2.0, 1.18, 0.05)
    assert abs(ys[2] - 2.37) < 0.03 and not moved[2]


def test_rows_that_hold_a_sliver_of_the_cloud_are_no_rows():
    """A comb that read a scan's lines, 2.4 cm apart, as the rows puts a 7 m plot at
    hundreds of metres: refused as rows without plants (which a cloud without soil
    gives when read as one with soil, so that reading is tried next), never a vote
    grid of tens of gigabytes."""
    y = np.random.default_rng(0).uniform(0.0, 420.0, 50_000)
    with pytest.raises(ff.LocateError, match=ff.NONE_ON_ROWS):
        ff._rows_hold_the_cloud(y, np.array([200.0, 201.42]), 1.42)
    assert ff.soil_missing(ff.LocateError(ff.NONE_ON_ROWS + ": the 2 rows found"))
    # a plot of six rows with headlands twice its width on either side is a plot
    ff._rows_hold_the_cloud(
        np.random.default_rng(1).uniform(-8.0, 16.0, 50_000),
        np.arange(6) * 1.42,
        1.42,
    )
