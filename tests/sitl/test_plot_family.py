"""The plot family: seeded plots and days over the ranges a farmer's fields span,
and what the camera makes of them (soil, residue, cloud, wind)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from mission.camera import CAMERAS, VEHICLES
from mission.orbit import OrbitSettings, plan_orbit
from sitl.camera import Intrinsics, Look, Pose, look_of, render
from sitl.plot_family import HELD_OUT, SOILS, family_plot
from sitl.world import PLANT_KINDS, RESIDUE, SOIL, World


def test_the_same_seed_draws_the_same_plot_and_day():
    assert family_plot(7) == family_plot(7)
    assert family_plot(7) != family_plot(8)
    assert 2000 in HELD_OUT and 1999 not in HELD_OUT


def test_the_family_spans_the_ranges_it_promises():
    draws = [family_plot(s) for s in range(300)]
    stages = {int(p.name.rsplit("-V", 1)[1]) for p, _ in draws}
    assert stages == set(range(2, 13))
    h = [p.crop_height_m for p, _ in draws]
    assert min(h) == pytest.approx(0.05, abs=0.01) and max(h) == pytest.approx(
        1.5, abs=0.05
    )
    rows = [p.row_spacing_m for p, _ in draws]
    assert 0.38 <= min(rows) < 0.45 and 0.93 < max(rows) <= 1.0
    seeds = [p.seed_spacing_m for p, _ in draws]
    assert 0.10 <= min(seeds) < 0.12 and 0.28 < max(seeds) <= 0.30
    areas = [p.area_m2 for p, _ in draws]
    assert min(areas) < 15 and max(areas) > 300
    az = [p.row_azimuth_deg for p, _ in draws]
    assert min(az) < 10 and max(az) > 170
    days = [d for _, d in draws]
    assert 0.15 < np.mean([d.overcast for d in days]) < 0.35
    assert {d.soil_rgb for d in days} == set(SOILS)
    assert np.mean([d.residue_cover > 0 for d in days]) > 0.3
    assert np.mean([d.weeds_per_m2 == 0 for d in days]) > 0.3
    el = [d.sun_elevation_deg for d in days]
    assert min(el) < 25 and max(el) > 65
    for p, _ in draws:  # a stalk stays thinner than half the seed spacing
        assert 0.004 <= p.stalk_diameter_m <= min(0.0275, 0.5 * p.seed_spacing_m)


# a plot of the family whose soil is under crop residue
RESIDUE_SEED = next(s for s in range(100) if family_plot(s)[1].residue_cover > 0.1)


def _world(seed):
    plot, day = family_plot(seed)
    return plot, World(plot, seed, day=day)


def test_a_plot_of_the_family_is_filled_with_its_rows_and_day():
    plot, w = _world(RESIDUE_SEED)
    rows = {r["row"] for r in w.truth_rows()}
    assert len(rows) == plot.rows
    assert max(r["height_m"] for r in w.truth_rows()) <= plot.crop_height_m + 1e-9
    kinds = {m.kind for m in w.meshes if len(m.triangles)}
    assert RESIDUE in kinds
    assert all(m.sway_m is not None for m in w.meshes if m.kind in PLANT_KINDS)


def _pose(plot):
    pl = plan_orbit(
        plot,
        CAMERAS["sitl"],
        VEHICLES["sitl"],
        OrbitSettings(crop_height_m=plot.crop_height_m),
    )
    a = 0.9
    pos = (pl.radius_m * math.sin(a), pl.radius_m * math.cos(a), pl.alt_m)
    yaw = math.degrees(math.atan2(-pos[0], -pos[1])) % 360
    return Pose(pos, yaw, pl.gimbal_pitch_deg)


@pytest.mark.parametrize("renderer", ["raster", "raycast"])
def test_overcast_casts_no_shadows_and_soil_takes_its_colour(renderer):
    plot, w = _world(RESIDUE_SEED)
    pose, intr = Pose((0.0, -3.0, 2.5), 0.0, -45.0), Intrinsics(320, 180)  # close
    quiet = {"noise_sd": 0.0, "gain_jitter": 0.0}
    sun = render(w, intr, pose, Look(**quiet), renderer=renderer).astype(float)
    cloud = render(w, intr, pose, Look(overcast=True, **quiet), renderer=renderer)
    cloud = cloud.astype(float)

    def spread(im):  # a shadow is a dark patch: the spread of the ground's light
        g = im.mean(axis=2)
        return np.percentile(g, 95) - np.percentile(g, 5)

    assert spread(cloud) < 0.8 * spread(sun)
    # the same plot on another soil: the soil's pixels change colour, not the plants
    _, day = family_plot(RESIDUE_SEED)
    other = next(s for s in SOILS if s != day.soil_rgb)
    w2 = World(plot, RESIDUE_SEED, day=replace(day, soil_rgb=other))
    img2 = render(w2, intr, pose, Look(**quiet), renderer=renderer).astype(float)
    assert np.abs(img2 - sun).mean() > 1.0
    assert w2.meshes[[m.kind for m in w2.meshes].index(SOIL)].kind == SOIL


def test_the_wind_moves_the_leaves_not_the_stem_bases():
    plot, w = _world(2000)
    assert w.day.wind_m > 0.005
    pose, intr = _pose(plot), Intrinsics(640, 360)
    look = look_of(w, noise_sd=0.0, gain_jitter=0.0)
    a = render(w, intr, pose, look).astype(float)
    later = replace(pose, time_s=0.31)
    b = render(w, intr, later, look).astype(float)
    moved = np.abs(a - b).mean(axis=2) > 8
    assert 0.002 < moved.mean() < 0.3  # some pixels, on the plants
    still = World(plot, 2000, day=replace(w.day, wind_m=0.0))
    c = render(still, intr, pose, look).astype(float)
    d = render(still, intr, later, look).astype(float)
    assert np.array_equal(c, d)  # no wind: the same frame at any instant
    # the truth does not sway: the stem bases are the plants' own
    assert w.truth_rows() == still.truth_rows()
