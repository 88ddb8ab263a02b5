"""Orbit planning: the plot in every frame, the limits kept, a plan as QGC and
MAVSDK read it."""

import asyncio
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from mission.camera import CAMERAS, camera, vehicle
from mission.orbit import LocalFrame, OrbitSettings, PlanError, describe, plan_orbit
from mission.plot import read_plot
from mission.qgc_plan import for_autopilot, mission_items, write_plan

EXAMPLE = Path(__file__).resolve().parents[2] / "flightplans" / "example_plot.geojson"


def _rotation(yaw_deg: float, pitch_deg: float) -> np.ndarray:
    """World (ENU) to camera (x right, y down, z forward) for a camera whose optical
    axis has this compass heading and this pitch (negative: below the horizon),
    written from the aerospace yaw/pitch angles, independently of the planner."""
    y, p = math.radians(yaw_deg), math.radians(pitch_deg)
    fwd = np.array([math.sin(y) * math.cos(p), math.cos(y) * math.cos(p), math.sin(p)])
    right = np.array([math.cos(y), -math.sin(y), 0.0])
    down = np.cross(fwd, right)
    return np.vstack([right, down, fwd])


def _project(cam, pos, yaw, pitch, pts):
    rel = (_rotation(yaw, pitch) @ (pts - pos).T).T
    u = cam.fx_px * rel[:, 0] / rel[:, 2] + cam.width_px / 2
    v = cam.fy_px * rel[:, 1] / rel[:, 2] + cam.height_px / 2
    return u, v, rel[:, 2]


@pytest.mark.parametrize("cam_name", sorted(CAMERAS))
def test_every_corner_is_in_every_frame_with_margin(cam_name):
    plot = read_plot(EXAMPLE)
    cam = camera(cam_name)
    plan = plan_orbit(plot, cam, vehicle("sitl"), OrbitSettings(margin=0.1))
    frame = LocalFrame(*plan.centre_lat_lon_deg)
    corners = [frame.to_local(lat, lon) for lon, lat in plot.boundary_lon_lat_deg[:-1]]
    pts = np.array(
        [(e, n, z) for e, n in corners for z in (0.0, plan.settings.crop_height_m)]
    )
    for lat, lon in plan.ring_lat_lon_deg:
        e, n = frame.to_local(lat, lon)
        pos = np.array([e, n, plan.alt_m])
        yaw = math.degrees(math.atan2(-e, -n)) % 360  # the nose on the centre
        u, v, z = _project(cam, pos, yaw, plan.gimbal_pitch_deg, pts)
        assert (z > 0).all()
        assert (u > 0.099 * cam.width_px).all() and (u < 0.901 * cam.width_px).all()
        assert (v > 0.099 * cam.height_px).all() and (v < 0.901 * cam.height_px).all()
        assert math.hypot(e, n) == pytest.approx(plan.radius_m, rel=1e-3)
    assert plan.standoff_m >= 3.0 + math.tan(math.radians(15)) * plan.alt_m - 1e-6
    assert plan.battery_use < 0.75 and plan.alt_m <= 120


def test_large_plot_stays_under_the_altitude_limit_or_is_refused():
    plot = read_plot(EXAMPLE)
    big = replace(
        plot,
        boundary_lon_lat_deg=tuple(
            (
                plot.centre_lat_lon_deg[1] + (lon - plot.centre_lat_lon_deg[1]) * 12,
                plot.centre_lat_lon_deg[0] + (lat - plot.centre_lat_lon_deg[0]) * 12,
            )
            for lon, lat in plot.boundary_lon_lat_deg
        ),
    )
    narrow = replace(camera("mavic3e"), focal_mm=40.0, name="tele")
    with pytest.raises(PlanError, match="over the 120 m limit"):
        plan_orbit(big, narrow, vehicle("sitl"))
    wide = plan_orbit(big, camera("sitl"), vehicle("sitl"), OrbitSettings(max_alt_m=60))
    assert wide.alt_m <= 60 and wide.elevation_deg < 45
    assert any("elevation lowered" in n for n in wide.notes)


def test_battery_budget_refuses_too_many_laps():
    plot = read_plot(EXAMPLE)
    with pytest.raises(PlanError, match="battery"):
        plan_orbit(plot, camera("sitl"), vehicle("sitl"), OrbitSettings(laps=80))
    one = plan_orbit(plot, camera("sitl"), vehicle("sitl"))
    two = plan_orbit(plot, camera("sitl"), vehicle("sitl"), OrbitSettings(laps=2))
    assert two.flight_time_s - one.flight_time_s == pytest.approx(
        2 * math.pi * one.radius_m / one.speed_ms, rel=0.01
    )
    assert dict(describe(one))["flight"].startswith("about 1 min")


def test_mission_is_the_portable_ring_with_roi_and_video():
    plan = plan_orbit(read_plot(EXAMPLE), camera("sitl"), vehicle("sitl"))
    items = mission_items(plan)
    cmds = [i.command for i in items]
    assert cmds[0] == 22 and cmds[-1] == 20
    assert cmds.index(195) < cmds.index(2500) < cmds.index(2501) < cmds.index(197)
    ring = [i for i in items if i.command == 16][1:]
    assert (ring[0].lat_deg, ring[0].lon_deg) == pytest.approx(
        (ring[-1].lat_deg, ring[-1].lon_deg)
    )  # the loop is closed
    ardu = for_autopilot(items, "ardupilot", plan.home_lat_lon_deg)
    assert len(ardu) == len(items) + 1 and ardu[0].tag == "home"
    assert for_autopilot(items, "px4", plan.home_lat_lon_deg) == items


def test_ardupilot_mission_passes_its_parameter_check():
    """ArduPilot lets NaN stand only in param 4 of a navigation command: the
    portable mission has NaN elsewhere (the gimbal's yaw and rates) and is refused
    by the simulator's ArduCopter check; the ArduPilot version passes whole, with
    the gimbal still pitched."""
    from sitl.missions import ardupilot_item_check

    plan = plan_orbit(read_plot(EXAMPLE), camera("sitl"), vehicle("sitl"))
    items = mission_items(plan)

    def verdicts(its):
        return [
            ardupilot_item_check(
                type("M", (), {"command": i.command, **dict(zip(P, i.params))})
            )
            for i in its
        ]

    P = ("param1", "param2", "param3", "param4")
    assert 7 in verdicts(items)  # MAV_MISSION_INVALID_PARAM2: the gimbal item
    ardu = for_autopilot(items, "ardupilot", plan.home_lat_lon_deg)
    assert set(verdicts(ardu)) == {0}
    gimbal = next(i for i in ardu if i.command == 1000)
    assert gimbal.params[0] == pytest.approx(plan.gimbal_pitch_deg)


def test_plan_file_loads_in_mavsdk_importer(tmp_path, sitl_vehicle):
    """QGroundControl's format, as MAVSDK's own importer reads it: the same items,
    the fence circle and the rally point; and the vehicle takes what it imported."""
    from tests.mavsdk_client import Ground

    plan = plan_orbit(read_plot(EXAMPLE), camera("sitl"), vehicle("sitl"))
    path = write_plan(tmp_path / "orbit.plan", plan)
    doc = json.loads(path.read_text())
    assert doc["fileType"] == "Plan" and doc["mission"]["version"] == 2
    items = mission_items(plan)
    v = sitl_vehicle()

    async def go():
        async with await Ground.connect(v.url) as g:
            data = await g.mission.import_qgroundcontrol_mission(str(path))
            got = data.mission_items
            assert [i.command for i in got] == [i.command for i in items]
            for a, b in zip(got, items):
                assert a.x == round(b.lat_deg * 1e7) and a.y == round(b.lon_deg * 1e7)
                assert a.z == pytest.approx(b.alt_m, abs=1e-3)
            assert [i.command for i in data.geofence_items] == [5003]
            assert data.geofence_items[0].param1 == pytest.approx(
                plan.fence_radius_m, abs=0.1
            )
            assert len(data.rally_items) == 1
            await g.mission.upload_mission(got)
            down = await g.mission.download_mission()
            assert [(i.command, i.x, i.y) for i in down] == [
                (i.command, i.x, i.y) for i in got
            ]

    asyncio.run(asyncio.wait_for(go(), 60))


STAND_COUNT = EXAMPLE.with_name("stand_count_plot.geojson")


def test_plan_says_when_the_camera_cannot_resolve_the_stalks():
    """The stalk's width in pixels at the centre's distance, from the camera and
    the orbit: the same plot at 1280 px wide is under 2 px (a note that says what
    to film at), at the width the note names it is not."""
    plot = read_plot(STAND_COUNT)
    cam = CAMERAS["sitl"]
    st = OrbitSettings(crop_height_m=plot.crop_height_m)
    plan = plan_orbit(plot, cam, vehicle("sitl"), st)
    expect = plot.stalk_diameter_m / plan.gsd_centre_m
    assert plan.stalk_px == pytest.approx(expect)
    assert plan.stalk_px < 2.0
    note = next(n for n in plan.notes if "cannot resolve the stalks" in n)
    need = int(note.split("film at ")[1].split(" px")[0])
    assert need > cam.width_px
    wide = replace(cam, width_px=need, height_px=round(need * 9 / 16))
    plan2 = plan_orbit(plot, wide, vehicle("sitl"), st)
    assert plan2.stalk_px >= 2.0 and plan2.radius_m == pytest.approx(plan.radius_m)
    assert not any("cannot resolve" in n for n in plan2.notes)
    lines = dict(describe(plan2))
    assert "px across at the centre" in lines["stalks"]


def test_the_simulator_films_at_the_size_the_plan_needs():
    from sitl.camera_component import planned_frame_size

    (w, h), why = planned_frame_size(read_plot(STAND_COUNT))
    assert (w, h) == (1920, 1080) and "px across" in why
    (w2, _), _ = planned_frame_size(read_plot(EXAMPLE))  # taller crop, farther orbit
    assert w2 > w
