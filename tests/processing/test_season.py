"""`survey season` on simulated seasons of clouds: the same seeded plot on four dates
from V2 to V10 (sitl.season), each flight's map placed by a GPS off by up to 2 m,
every plant followed across the dates and scored against the truth of each date
(whose plant ids are the same plant on every date); the registration on its own;
the simulator's growth; bad input refused with one line."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from mission.cli import main
from processing.season import Seen
from processing.season_eval import score
from processing.season_register import register
from sitl.field import PRESETS, make_field
from sitl.field_cloud import sample_cloud
from sitl.field_io import DEFAULT_HOME, write_field
from sitl.season import Season, grow, season_spec, stories

DAYS = (14, 25, 35, 50)  # V2 (5 cm) to V10 (about 1 m)


def _season_field(seed: int):
    spec = PRESETS["cloud1"].with_(
        seed=seed, n_points=250_000, units_per_m=1.0, tilt_deg=0.0, offset=(0, 0, 0)
    )  # metric and level: georeferenced, as a survey's cloud is
    return make_field(season_spec(spec))


def _fly_season(
    root: Path, seed: int, season: Season | None = None
) -> tuple[list[str], list[tuple[Path, Path]]]:
    """Each date's cloud (the GPS off by up to 2 m) and its map; the map arguments
    with their dates, and (plants.csv, truth.csv) per date."""
    fld = _season_field(seed)
    rng = np.random.default_rng(seed)
    args, dated = [], []
    for d in DAYS:
        off = rng.normal(size=2)
        off *= rng.uniform(0.3, 2.0) / np.linalg.norm(off)
        home = (
            DEFAULT_HOME[0] + off[1] / 111_320.0,
            DEFAULT_HOME[1]
            + off[0] / (111_320.0 * math.cos(math.radians(DEFAULT_HOME[0]))),
            DEFAULT_HOME[2],
        )
        g = grow(fld, d, season or Season())
        out = root / f"dap{d}"
        write_field(out, g, sample_cloud(g), home=home)
        rc = main(
            [
                "locate",
                str(out / "cloud.ply"),
                "--plot",
                str(out / "plot.geojson"),
                "--no-picture",
                "-o",
                str(out / "map"),
            ]
        )
        assert rc == 0
        date = (np.datetime64("2026-05-01") + np.timedelta64(d, "D")).astype(str)
        args.append(f"{out / 'map'}@{date}")
        dated.append((out / "map" / "plants.csv", out / "truth.csv"))
    return args, dated


@pytest.fixture(scope="module", params=[11, 12])
def season(request, tmp_path_factory):
    root = tmp_path_factory.mktemp(f"season{request.param}")
    args, dated = _fly_season(root, request.param)
    rc = main(["season", *args, "-o", str(root / "season")])
    assert rc == 0
    spacing = PRESETS["cloud1"].seed_spacing_m
    return root / "season", score(root / "season", dated, spacing)


def test_plants_on_two_dates_keep_their_season_id(season, capsys):
    _, sc = season
    print(json.dumps(sc))
    assert sc["pairs"] > 150
    assert sc["self_matched"] >= 0.97


def test_late_emergers_are_found_and_losses_not_invented(season):
    _, sc = season
    late, lost = sc["late"], sc["lost"]
    assert late["true"] >= 1
    assert late["recall"] >= 0.9 and late["precision"] >= 0.9
    # a plant the last map misses is reported lost only when its cloud shows the
    # place empty (or two maps miss it); else "missing": no loss is made up
    assert lost["precision"] is None or lost["precision"] >= 0.9


def test_losses_under_a_closed_canopy_are_reported(tmp_path):
    """A fifth of the plants lost over the season (two seasons), many of them
    between the last two dates, where the V10 cloud's leaves hide the stalks: the
    last cloud is asked where each plant stood, within how far the season's plants
    moved between the dates, for its stalk (a column of points the leaves over a gap
    are not); a place thinner than the map's plants but fuller than its gaps is
    "missing", not lost. Before, every loss of the last interval was "missing"
    (recall 50-75 %). Scored per planting site, as a map counts plants: one twin of
    a double lost while the other stands is no loss a map can show. Measured
    (2026-12-20): 16 of 17 lost sites found, none false (94 % recall, 100 %
    precision), per plant the same; 15 of 17 before two thin misses made a loss
    (2026-12-17, night: per plant 15 of 19, the 2 more such twins). Per plant it
    was 15 of 18 before, 16 of 18 before the maps' leaf rule was narrowed to 3/4 of
    a seed spacing and the height track came to cross longer gaps; with every thin place
    taken for empty 17 and none false, and by the points' count alone 17 and 2
    false."""
    from dataclasses import replace

    true = reported = hit = 0
    for seed in (11, 12):
        root = tmp_path / str(seed)
        args, dated = _fly_season(root, seed, replace(Season(), loss_rate=0.2))
        assert main(["season", *args, "-o", str(root / "season")]) == 0
        sc = score(root / "season", dated, PRESETS["cloud1"].seed_spacing_m)
        lost = sc["lost_sites"]
        true, reported = true + lost["true"], reported + lost["reported"]
        hit += round(lost["recall"] * lost["true"])
    assert true >= 12
    assert hit / true >= 0.8 and hit / reported >= 0.95


def test_a_stalk_under_leaves_is_told_from_a_gap(tmp_path):
    """A V10-like cloud: every place, plant or gap, is under patches of leaf at
    every height down to the soil, so a disc at a gap holds as many points as one
    on a stalk; but a stalk fills every few cm of height up its base and a leaf one
    or two. Each plant's place is seen standing and each gap's seen empty."""
    import datetime as dt

    from processing.cloud import PointCloud
    from processing.cloud_io import write_cloud
    from processing.season import Seen
    from processing.season_io import _looker, _Raw

    rng = np.random.default_rng(5)
    spacing, rows = 0.18, 4
    places = np.array(
        [(i * spacing, j * 0.76) for j in range(rows) for i in range(14)], float
    )
    gone = (np.arange(len(places)) % 5) == 2  # a fifth lost, none side by side
    plants, gaps = places[~gone], places[gone]
    lo, hi = places.min(axis=0) - 0.3, places.max(axis=0) + 0.3
    soil = np.column_stack(
        [rng.uniform(lo, hi, (40_000, 2)), rng.normal(0, 0.004, 40_000)]
    )
    stalks = np.vstack(
        [
            np.column_stack(
                [p + rng.normal(0, 0.004, (80, 2)), rng.uniform(0.02, 1.0, 80)]
            )
            for p in plants
        ]
    )
    # leaf patches (5 cm across, each at one height) over the whole plot
    centres = rng.uniform(lo, hi, (6000, 2))
    heights = rng.uniform(0.04, 1.1, 6000)
    leaves = np.vstack(
        [
            np.column_stack(
                [
                    c + rng.uniform(-0.025, 0.025, (160, 2)),
                    h + rng.normal(0, 0.003, 160),
                ]
            )
            for c, h in zip(centres, heights)
        ]
    )
    cloud = write_cloud(
        tmp_path / "cloud.ply", PointCloud(np.vstack([soil, stalks, leaves]))
    )
    raw = _Raw(
        dt.date(2026, 6, 20),
        "v10",
        None,
        plants,
        np.full(len(plants), 1.0),
        np.round(plants[:, 1] / 0.76).astype(int),
        np.arange(len(plants)),
        1.0,
        spacing,
        cloud,
    )
    look = _looker(raw, plants)
    search = 0.02  # the plants moved a couple of cm between the dates
    assert all(
        look(p + rng.normal(0, 0.01, 2), search) is Seen.STANDING for p in plants
    )
    seen = [look(p + rng.normal(0, 0.01, 2), search) for p in gaps]
    # no gap stands; four in five of them read as the gaps' own level or below
    # (the rest are thin: fuller than most gaps, thinner than the plants)
    assert Seen.STANDING not in seen
    assert seen.count(Seen.EMPTY) >= 0.8 * len(gaps)


def test_a_map_covers_its_rows_ends_on_a_square_plot():
    """A square plot's plants have no long axis: the map's extent is taken along
    its rows, so a plant lost at a corner row's end (a seed spacing beyond the last
    one) is within it, and a place three spacings beyond is not."""
    from processing.season import _extent

    spacing, a = 0.18, math.radians(30)
    along, across = (
        np.array([math.cos(a), math.sin(a)]),
        np.array([-math.sin(a), math.cos(a)]),
    )
    n_rows, n_seeds = 4, 17  # 2.9 m by 2.3 m
    xy = np.array(
        [
            i * spacing * along + j * 0.76 * across
            for j in range(n_rows)
            for i in range(n_seeds)
        ]
    )
    row = np.repeat(np.arange(n_rows), n_seeds)
    inside = _extent(xy, row, spacing)
    end = xy[n_seeds - 1]  # the last plant of the first row, at a corner
    assert inside(end + 1.1 * spacing * along)
    assert inside(xy[0] - 1.1 * spacing * along)
    assert not inside(end + 3 * spacing * along)
    assert not inside(end - 0.76 * across)  # where a row before the first would be


def test_a_double_losing_one_twin_is_no_lost_site(tmp_path):
    """A double seeding is one site, as a map counts it: the map found one twin on
    the first date and the other on the second, and one twin was lost; per plant
    that is a loss the season did not report, per site there is none. A single
    plant lost is a lost site either way."""

    def table(path, header, rows):
        path.write_text(
            ",".join(header)
            + "\n"
            + "".join(",".join(map(str, r)) + "\n" for r in rows)
        )
        return path

    th = ("plant_id", "x", "y", "height_m", "double_of")
    t1 = table(
        tmp_path / "t1.csv",
        th,
        [(1, 0, 0, 0.1, -1), (2, 0.03, 0, 0.1, 1), (3, 0.5, 0, 0.1, -1)],
    )
    t2 = table(tmp_path / "t2.csv", th, [(1, 0, 0, 0.3, -1)])
    mh = ("plant_id", "x", "y", "height_m")
    m1 = table(tmp_path / "m1.csv", mh, [(11, 0.03, 0, 0.1), (13, 0.5, 0, 0.1)])
    m2 = table(tmp_path / "m2.csv", mh, [(21, 0, 0, 0.3)])
    (tmp_path / "season").mkdir()
    sh = ("season_id", "date", "status", "map_plant_id", "height_m")
    table(
        tmp_path / "season" / "season.csv",
        sh,
        [
            (0, "2026-05-15", "found", 11, 0.1),
            (0, "2026-05-30", "found", 21, 0.3),
            (1, "2026-05-15", "found", 13, 0.1),
            (1, "2026-05-30", "lost", "", ""),
        ],
    )
    sc = score(tmp_path / "season", [(m1, t1), (m2, t2)], 0.18)
    assert sc["lost"]["true"] == 2 and sc["lost"]["recall"] == 0.5
    assert sc["lost_sites"]["true"] == 1 and sc["lost_sites"]["recall"] == 1.0
    assert sc["lost_sites"]["precision"] == 1.0


def test_a_plant_does_not_shrink_into_a_weed():
    """Three rows of plants over five dates; after the third, one plant is gone and
    the maps find a weed 6 cm off its place, 8-9 cm tall where the plant was
    40 cm: the weed is no find of that plant, which two maps then miss (lost);
    every other plant keeps its track."""
    import datetime as dt

    from processing.season import DatedMap, follow

    rng = np.random.default_rng(2)
    xy = np.array([(i * 0.18, j * 0.76) for j in range(3) for i in range(12)], float)
    row = np.repeat(np.arange(3), 12)
    vigour = rng.normal(1.0, 0.15, len(xy))  # a plant's own, date to date
    maps = []
    for k, h in enumerate((0.05, 0.15, 0.4, 0.9, 1.4)):
        p = xy + rng.normal(0, 0.01, xy.shape)
        hh = h * vigour + rng.normal(0, 0.01, len(xy))
        if k >= 3:  # plant 5 is gone; a weed stands 6 cm off its place
            p[5] = xy[5] + (0.06, 0.0)
            hh[5] = 0.08 + 0.01 * (k - 3)
        maps.append(
            DatedMap(
                dt.date(2026, 5, 15) + dt.timedelta(days=10 * k),
                f"d{k}",
                p,
                hh,
                row,
                0.18,
                np.arange(len(xy)),
            )
        )
    season = follow(maps)
    plant5 = [t for t in season.tracks if t.found.get(0, (0, 0, 0, 0, -1))[4] == 5]
    assert len(plant5) == 1 and sorted(plant5[0].found) == [0, 1, 2]
    assert season.status[plant5[0].season_id, 3] == "lost"
    others = [t for t in season.tracks if len(t.found) == 5]
    assert len(others) == len(xy) - 1


def _shows(v):
    """A cloud that shows ``v`` wherever it is looked at."""
    return lambda q, search_m: v


def _gone_after(k_gone: int, seen: dict):
    """Four dates of three rows; plant 5 is on no map from date ``k_gone``; each
    map's cloud shows ``seen[k]`` wherever it is looked at."""
    import datetime as dt

    from processing.season import DatedMap, follow

    rng = np.random.default_rng(3)
    xy = np.array([(i * 0.18, j * 0.76) for j in range(3) for i in range(12)], float)
    xy[:, 0] += rng.normal(0, 0.03, len(xy))  # the planter's scatter along the row
    row = np.repeat(np.arange(3), 12)
    vigour = rng.normal(1.0, 0.15, len(xy))  # a plant's own, date to date
    maps = []
    for k, h in enumerate((0.05, 0.15, 0.4, 0.9)):
        keep = np.arange(len(xy)) != 5 if k >= k_gone else np.ones(len(xy), bool)
        p = xy + rng.normal(0, 0.01, xy.shape)
        maps.append(
            DatedMap(
                dt.date(2026, 5, 15) + dt.timedelta(days=10 * k),
                f"d{k}",
                p[keep],
                (h * vigour + rng.normal(0, 0.01, len(xy)))[keep],
                row[keep],
                0.18,
                np.arange(len(xy))[keep],
                look=_shows(seen.get(k, Seen.UNKNOWN)),
            )
        )
    season = follow(maps)
    (tr,) = [t for t in season.tracks if t.found.get(0, (0,) * 5)[4] == 5]
    return [season.status[tr.season_id, k] for k in range(4)]


def test_two_misses_no_cloud_shows_standing_are_a_loss():
    """A plant two maps miss where neither cloud shows it standing (thin, or
    unknown) is lost; one such miss alone is missing (the map's miss as likely as
    a loss); empty once is lost; standing is the map's miss."""
    T, U, E, S = Seen.THIN, Seen.UNKNOWN, Seen.EMPTY, Seen.STANDING
    assert _gone_after(2, {2: T, 3: T})[2:] == ["lost", "lost"]
    assert _gone_after(2, {2: T, 3: U})[2:] == ["lost", "lost"]
    assert _gone_after(2, {2: U, 3: U})[2:] == ["lost", "lost"]
    assert _gone_after(3, {3: T}) == ["found", "found", "found", "missing"]
    assert _gone_after(3, {3: E})[3] == "lost"
    assert _gone_after(2, {2: T, 3: S})[2:] == ["missed", "missed"]
    assert _gone_after(2, {2: S, 3: T})[2:] == ["missed", "missing"]
    assert _gone_after(3, {3: S})[3] == "missed"


def test_a_place_that_read_empty_is_no_plant_when_leaves_close_over_it():
    """A plant cut off does not grow back: once a cloud shows its place empty, a
    later cloud reading it full (the neighbours' leaves closing over the gap, no
    map finding a plant there) keeps it lost. Before an empty look, a full one is
    still the map's miss."""
    E, S, T = Seen.EMPTY, Seen.STANDING, Seen.THIN
    assert _gone_after(2, {2: E, 3: S})[2:] == ["lost", "lost"]
    assert _gone_after(1, {1: E, 2: E, 3: S})[1:] == ["lost", "lost", "lost"]
    assert _gone_after(1, {1: S, 2: E, 3: S})[1:] == ["missed", "lost", "lost"]
    assert _gone_after(1, {1: T, 2: S, 3: T})[1:] == ["missed", "missed", "missing"]


def test_growth_rate_is_measured(season):
    out, sc = season
    assert sc["growth_rate_plants"] > 50
    # the simulator's curve is logistic: a straight line through four heights
    # misses it by a little
    assert sc["growth_rate_mae_cm_per_day"] < 0.5
    s = json.loads((out / "season.json").read_text())
    assert len(s["dates"]) == 4
    h = list(s["growth"]["height_mean_m"].values())
    assert h == sorted(h) and h[0] < 0.1 < 0.5 < h[-1]
    assert 1.0 < s["growth"]["rate_cm_per_day_mean"] < 5.0
    for reg in s["registration"][1:]:  # each flight placed back onto the first
        assert reg["matched"] >= 0.85 * reg["plants"]
        assert 0.2 < math.hypot(*reg["shift_m"]) < 4.2


def test_the_season_files(season):
    out, _ = season
    import csv

    rows = list(csv.DictReader(open(out / "season.csv")))
    assert {r["status"] for r in rows} <= {
        "found",
        "missed",
        "not_emerged",
        "lost",
        "missing",
        "outside",
    }
    ids = {r["season_id"] for r in rows}
    assert len(rows) == 4 * len(ids)  # a row per plant and date
    assert all(r["lat"] and r["lon"] for r in rows)
    gj = json.loads((out / "season.geojson").read_text())
    assert len(gj["features"]) == len(ids)
    h = gj["features"][0]["properties"]["history"]
    assert [x["date"] for x in h] == sorted(x["date"] for x in h)
    assert (out / "season.png").stat().st_size > 20_000


def test_pairs_are_the_hungarian_optimum():
    """Pairs solved cluster by cluster: as many pairs, and as short in all, as one
    assignment over every plant (the most pairs, then the least distance)."""
    from scipy.optimize import linear_sum_assignment
    from scipy.spatial.distance import cdist

    from processing.season_register import pairs

    rng = np.random.default_rng(8)
    for _ in range(200):
        n, m = rng.integers(1, 60, 2)
        k = min(m // 2, n)
        a = rng.uniform(0, 1.5, (n, 2))
        b = np.vstack(
            [a[:k] + rng.normal(0, 0.03, (k, 2)), rng.uniform(0, 1.5, (m - k, 2))]
        )
        gate = rng.uniform(0.03, 0.4)
        d = cdist(a, b)
        cost = np.where(d < gate, d, 1e6)
        r, c = linear_sum_assignment(cost)
        ok = cost[r, c] < 1e6
        ia, ib = pairs(a, b, gate)
        assert len(set(ia)) == len(ia) and len(set(ib)) == len(ib)
        assert (d[ia, ib] < gate).all()
        assert len(ia) == ok.sum()
        assert d[ia, ib].sum() == pytest.approx(d[r[ok], c[ok]].sum(), abs=1e-9)


def test_register_recovers_a_turn_and_a_shift():
    rng = np.random.default_rng(3)
    rows = np.repeat(np.arange(5) * 0.76, 30)
    along = np.tile(np.arange(30) * 0.18, 5) + rng.normal(0, 0.03, 150)
    ref = np.column_stack([along, rows + rng.normal(0, 0.01, 150)])
    keep = rng.random(150) > 0.05  # a map misses some ...
    theta, t = math.radians(1.5), np.array([1.8, -0.9])
    R = np.array(
        [[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]]
    )
    moved = (ref[keep] - t) @ R  # R.T @ (p - t)
    moved = np.vstack([moved, rng.uniform(-1, 5, (6, 2))])  # ... and adds some
    moved += rng.normal(0, 0.01, moved.shape)
    from processing.season_register import row_angle

    R2, t2, reg = register(
        ref,
        row_angle(ref, np.repeat(np.arange(5), 30)),
        moved,
        row_angle(moved, np.r_[np.repeat(np.arange(5), 30)[keep], np.full(6, 9)]),
        0.09,
    )
    back = moved[: keep.sum()] @ R2.T + t2
    assert np.median(np.linalg.norm(back - ref[keep], axis=1)) < 0.02
    assert abs(reg.rotation_deg - 1.5) < 0.2
    assert reg.matched >= 0.95 * keep.sum()


def _two_sparse_maps(rng, recall=0.6, stem_m=0.02):
    """Two dates' maps of one regularly planted plot (seeds 18 cm apart, 1 cm SD)
    that each find ``recall`` of the plants, to ``stem_m``, with each plant's
    height its own vigour times the date's (a video's maps: about 60 % found)."""
    x = np.cumsum(rng.normal(0.18, 0.01, (5, 40)), axis=1)
    truth = np.column_stack([x.ravel(), np.repeat(np.arange(5) * 0.76, 40)])
    rows = np.repeat(np.arange(5), 40)
    vigour = rng.normal(1.0, 0.12, len(truth))
    out = []
    for h0 in (0.55, 0.8):  # V7, then V8
        keep = rng.random(len(truth)) < recall
        xy = truth[keep] + rng.normal(0, stem_m, (keep.sum(), 2))
        h = h0 * vigour[keep] + rng.normal(0, 0.05, keep.sum())
        out.append((xy, rows[keep], h))
    return out


def test_heights_that_tell_nothing_do_not_turn_a_registration():
    """Three short rows (a lattice that a half turn and a seed's shift nearly map
    onto itself), heights whose ranks change from date to date: the heights may
    not pick a motion the pairs did not; as often off as with no heights at all
    (the old rule, two standard errors of one correlation and no allowance for
    the many motions tried, took 8 of these 30 draws a seed or a turn off, against
    3 with no heights)."""
    from processing.season_register import row_angle

    rng = np.random.default_rng(0)
    off = {"heights": 0, "none": 0}
    for _ in range(30):
        xy = np.array([(i * 0.18, j * 0.76) for j in range(3) for i in range(12)])
        xy[:, 0] += rng.normal(0, 0.02, len(xy))
        keep = rng.random(len(xy)) > 0.05
        xy, row = xy[keep], np.repeat(np.arange(3), 12)[keep]
        h1 = 0.15 + rng.normal(0, 0.01, len(xy))
        h2 = 0.4 + rng.normal(0, 0.01, len(xy))
        b = xy + rng.normal(0, 0.01, xy.shape) + rng.uniform(-1.5, 1.5, 2)
        for k, hh in (("heights", (h1, h2)), ("none", ())):
            R, t, _ = register(xy, row_angle(xy, row), b, row_angle(b, row), 0.09, *hh)
            off[k] += np.hypot(*(b @ R.T + t - xy).T).max() > 0.05
    assert off["heights"] <= off["none"] + 1 and off["none"] <= 3


def test_register_sparse_maps_not_a_seed_off():
    """Where each map finds 60 % of the plants, the rows' lattice repeats every seed
    spacing and the pairs alone match about as many plants one seed off as at the
    true shift (the code before took a seed or more off in 43 of 60 such draws);
    the plants' heights, each plant's own vigour on both dates, tell them apart."""
    from processing.season_register import row_angle

    off = 0
    for trial in range(20):
        rng = np.random.default_rng(100 + trial)
        (a, ra, ha), (b, rb, hb) = _two_sparse_maps(rng)
        theta = rng.uniform(-0.03, 0.03)
        shift = rng.normal(0, 1.0, 2)
        shift *= min(1.0, 2.0 / np.linalg.norm(shift))  # a GPS off by up to 2 m
        R = np.array(
            [[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]]
        )
        moved = b @ R.T + shift
        R2, t2, _ = register(
            a, row_angle(a, ra), moved, row_angle(moved, rb), 0.09, ha, hb
        )
        back = moved @ R2.T + t2
        off += np.median(np.linalg.norm(back - b, axis=1)) > 0.05
    assert off <= 1


def test_the_simulated_season_keeps_ids_and_grows():
    fld = _season_field(4)
    st = stories(fld)
    s = Season()
    ids = [{p.plant_id: p.height_m for p in grow(fld, d).plants} for d in DAYS]
    common = set(ids[0]) & set(ids[-1])
    assert len(common) > 0.8 * len(fld.plants)
    assert all(ids[0][i] < ids[-1][i] for i in common)  # the same plants, grown
    late = [i for i, x in st.items() if x.late(s)]
    lost = [i for i, x in st.items() if math.isfinite(x.lost_day)]
    assert late and lost
    for i in late:
        assert i not in ids[0] or st[i].emergence_day <= DAYS[0]
    for i in lost:
        later = [k for k, d in enumerate(DAYS) if d >= st[i].lost_day]
        assert all(i not in ids[k] for k in later)


def test_sitl_field_on_a_day_after_planting(tmp_path, capsys):
    from sitl.__main__ import main as sitl_main

    for d in (14, 40):
        rc = sitl_main(
            [
                "field",
                "--seed",
                "2",
                "--points",
                "50000",
                "--days-after-planting",
                str(d),
                "-o",
                str(tmp_path / str(d)),
            ]
        )
        assert rc == 0
    import csv

    t14 = {
        r["plant_id"]: float(r["height_m"])
        for r in csv.DictReader(open(tmp_path / "14" / "truth.csv"))
    }
    t40 = {
        r["plant_id"]: float(r["height_m"])
        for r in csv.DictReader(open(tmp_path / "40" / "truth.csv"))
    }
    both = set(t14) & set(t40)
    assert len(both) > 50 and all(t14[i] < 0.12 < t40[i] for i in both)
    capsys.readouterr()
    assert (
        sitl_main(["field", "--days-after-planting", "2", "-o", str(tmp_path / "x")])
        == 2
    )
    assert "no plant has emerged" in capsys.readouterr().err


@pytest.mark.parametrize(
    "args, message",
    [
        (["only-one"], "at least two dates"),
        (["nowhere", "nowhere2"], "no such file"),
    ],
)
def test_bad_maps_exit_2(tmp_path, capsys, args, message):
    rc = main(["season", *[str(tmp_path / a) for a in args], "-o", str(tmp_path / "s")])
    err = capsys.readouterr().err
    assert rc == 2 and message in err and len(err.strip().splitlines()) == 1


def test_a_map_without_a_date_or_two_of_one_date(tmp_path, capsys, field_dir):
    m = tmp_path / "m"
    assert (
        main(
            [
                "locate",
                str(field_dir / "cloud.ply"),
                "--plot",
                str(field_dir / "plot.geojson"),
                "--no-picture",
                "-o",
                str(m),
            ]
        )
        == 0
    )
    capsys.readouterr()
    assert main(["season", str(m), f"{m}@2026-06-01", "-o", str(tmp_path / "s")]) == 2
    assert "no flight date" in capsys.readouterr().err
    assert (
        main(
            ["season", f"{m}@2026-06-01", f"{m}@2026-06-01", "-o", str(tmp_path / "s")]
        )
        == 2
    )
    assert "same date" in capsys.readouterr().err
    assert (
        main(["season", f"{m}@June", f"{m}@2026-06-01", "-o", str(tmp_path / "s")]) == 2
    )
    assert "is not a date" in capsys.readouterr().err
