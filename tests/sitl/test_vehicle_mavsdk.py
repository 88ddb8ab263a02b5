"""The simulated vehicle flown through a real UDP link by MAVSDK 4 (the native
binding), as a ground station that was not written for it would fly it."""

from __future__ import annotations

import asyncio
import math

import pytest
from mavsdk.asyncio.plugins.action import ActionError
from mavsdk.asyncio.plugins.mission_raw import MissionRawError
from mavsdk.plugins.action import OrbitYawBehavior

from sitl.field_io import DEFAULT_HOME
from tests.mavsdk_client import (
    Ground,
    angle_diff,
    bearing,
    item,
    ne_of,
    offset,
)

LAT0, LON0, ALT0 = DEFAULT_HOME
CMD_WAYPOINT, CMD_RTL, CMD_ROI, CMD_SPEED = 16, 20, 195, 178


def fly(coro):
    return asyncio.run(asyncio.wait_for(coro, 90))


def dist_home(s) -> float:
    n, e = ne_of(s.lat, s.lon, LAT0, LON0)
    return math.hypot(n, e)


async def airborne(g: Ground, alt_m: float = 10.0):
    await g.ready()
    await g.param.set_param_float("MIS_TAKEOFF_ALT", alt_m)
    await g.action.arm()
    await g.action.takeoff()
    await g.until(
        lambda: (
            g.rec.samples
            and g.rec.samples[-1].rel_alt_m > alt_m - 0.3
            and g.rec.mode == "HOLD"
        ),
        20,
        "takeoff",
    )


def test_connects_as_a_healthy_armable_px4(sitl_vehicle):
    """MAVSDK finds a PX4 autopilot whose every health flag comes true."""
    v = sitl_vehicle()

    async def go():
        async with await Ground.connect(v.url) as g:
            h = await g.ready()
            assert all(
                getattr(h, f)
                for f in (
                    "is_gyrometer_calibration_ok",
                    "is_accelerometer_calibration_ok",
                    "is_magnetometer_calibration_ok",
                    "is_local_position_ok",
                    "is_global_position_ok",
                    "is_home_position_ok",
                    "is_armable",
                )
            )
            assert (await g.system.autopilot_type()).name == "PX4"
            home = await g.home()
            assert (home.latitude_deg, home.longitude_deg) == pytest.approx(
                (LAT0, LON0), abs=3e-5
            )
            bat = await g.telemetry.battery()
            assert bat.remaining_percent > 99 and 16.0 < bat.voltage_v < 17.0
            assert (await g.telemetry.flight_mode()).name == "HOLD"
            assert (await g.telemetry.landed_state()).name == "ON_GROUND"

    fly(go())


def test_listens_for_a_client_that_connects_out(sitl_vehicle):
    """--mavlink udpin: the vehicle listens; MAVSDK connects with udpout://."""
    from tests.conftest import free_udp_port

    port = free_udp_port()
    sitl_vehicle("--mavlink", f"udpin:127.0.0.1:{port}")

    async def go():
        async with await Ground.connect(f"udpout://127.0.0.1:{port}") as g:
            assert (await g.ready()).is_armable

    fly(go())


def test_parameters_read_and_set(sitl_vehicle):
    """PX4's names read back with their types, and a set value sticks."""
    v = sitl_vehicle()

    async def go():
        async with await Ground.connect(v.url) as g:
            assert await g.param.get_param_float("RTL_RETURN_ALT") == 60.0
            assert await g.param.get_param_int("COM_DL_LOSS_T") == 10
            await g.param.set_param_float("MPC_XY_VEL_MAX", 8.5)
            await g.param.set_param_int("COM_DL_LOSS_T", 7)
            assert await g.param.get_param_float("MPC_XY_VEL_MAX") == 8.5
            assert await g.param.get_param_int("COM_DL_LOSS_T") == 7
            names = {p.name for p in (await g.param.get_all_params()).float_params}
            assert {"MIS_TAKEOFF_ALT", "NAV_ACC_RAD"} <= names

    fly(go())


def _ring(center, radius_m, n, alt_m):
    items = [item(0, CMD_ROI, *center, 0.0)]
    items[0].frame = 5  # ROI at the plot's ground altitude, AMSL
    items[0].z = float(ALT0)
    for k in range(n):
        a = 2 * math.pi * k / n
        lat, lon = offset(*center, radius_m * math.cos(a), radius_m * math.sin(a))
        items.append(item(len(items), CMD_WAYPOINT, lat, lon, alt_m))
    items.append(item(len(items), CMD_RTL))
    return items


def test_mission_upload_download_round_trip(sitl_vehicle):
    """mission_raw: what goes up comes down identical; fence and rally load too."""
    v = sitl_vehicle()

    async def go():
        async with await Ground.connect(v.url) as g:
            up = _ring(offset(LAT0, LON0, 30, 20), 20.0, 8, 25.0)
            await g.mission.upload_mission(up)
            down = await g.mission.download_mission()
            fields = ("seq", "frame", "command", "param1", "param2", "x", "y", "z")
            assert [tuple(getattr(i, f) for f in fields) for i in down] == [
                tuple(getattr(i, f) for f in fields) for i in up
            ]
            fence = [
                item(
                    k,
                    5003,
                    *offset(LAT0, LON0, 80 * (k // 2) - 40, 80 * (k % 2) - 40),
                    0.0,
                )
                for k in range(4)
            ]
            for f in fence:
                f.param1, f.mission_type, f.frame = 4.0, 1, 5
            await g.mission.upload_geofence(fence)
            assert len(await g.mission.download_geofence()) == 4
            assert len(await g.mission.download_mission()) == len(up)
            await g.mission.clear_mission()
            assert await g.mission.download_mission() == []

    fly(go())


def test_arm_refused_until_ready_then_accepted(sitl_vehicle):
    """Before the GPS fix arming is denied; once healthy it arms."""
    v = sitl_vehicle("--gps-warmup", "40")

    async def go():
        async with await Ground.connect(v.url) as g:
            g.record()
            await asyncio.sleep(0.5)  # the status-text subscription is live: 5 s of 40
            with pytest.raises(ActionError) as e:
                await g.action.arm()
            assert e.value.result.name == "COMMAND_DENIED"
            h = await g.telemetry.health()
            assert not h.is_armable
            await g.ready(30)
            await g.action.arm()
            await g.until(lambda: g.rec.armed, 5, "armed")
            await g.action.disarm()
            await g.until(lambda: g.rec.armed is False, 5, "disarmed")
            assert any("Arming denied" in t for t in g.rec.texts)

    fly(go())


def test_takeoff_holds_then_return_lands_at_home(sitl_vehicle):
    """Takeoff climbs to MIS_TAKEOFF_ALT and holds; Return lands within 1 m of
    home and the vehicle disarms itself."""
    v = sitl_vehicle()

    async def go():
        async with await Ground.connect(v.url) as g:
            g.record()
            await airborne(g, 12.0)
            await asyncio.sleep(1.0)  # 10 s of vehicle time in Hold
            hold = [s for s in g.rec.samples[-10:]]
            assert all(abs(s.rel_alt_m - 12.0) < 0.5 for s in hold)
            assert all(s.mode == "HOLD" for s in hold)
            lat, lon = offset(LAT0, LON0, 25.0, -15.0)
            await g.action.goto_location(lat, lon, ALT0 + 15.0, math.nan)
            await g.until(lambda: dist_home(g.rec.samples[-1]) > 28.0, 20, "goto")
            await g.action.return_to_launch()
            await g.until(g.landed, 40, "landed and disarmed")
            assert "RETURN_TO_LAUNCH" in g.rec.modes
            assert max(s.rel_alt_m for s in g.rec.samples) > 14.5
            home = await g.home()
            last = g.rec.samples[-1]
            n, e = ne_of(last.lat, last.lon, home.latitude_deg, home.longitude_deg)
            assert math.hypot(n, e) < 1.0

    fly(go())


def test_ring_with_roi_keeps_the_nose_on_the_plot(sitl_vehicle):
    """A ring of waypoints with DO_SET_ROI_LOCATION: the heading stays within 10
    degrees of the bearing to the ROI all the way round; then home and disarmed."""
    v = sitl_vehicle("--wind", "4,250,1.5", "--seed", "3")
    center = offset(LAT0, LON0, 35.0, 25.0)

    async def go():
        async with await Ground.connect(v.url) as g:
            rec = g.record()
            mission = _ring(center, 22.0, 16, 20.0)
            await g.mission.upload_mission(mission)
            await g.ready()
            await g.action.arm()
            await g.mission.start_mission()
            progress = []

            async def watch():
                async for p in g.mission.subscribe_mission_progress():
                    progress.append((p.current, len(rec.samples)))

            task = asyncio.create_task(watch())
            await g.until(g.landed, 80, "the ring flown and landed")
            task.cancel()
            first = next(i for c, i in progress if c >= 2)  # on the ring
            last = next(i for c, i in progress if c >= len(mission) - 1)
            ring = rec.samples[first:last]
            assert len(ring) > 100
            errs = [
                angle_diff(s.heading_deg, bearing(s.lat, s.lon, *center)) for s in ring
            ]
            assert max(errs) < 10.0
            radii = [math.hypot(*ne_of(s.lat, s.lon, *center)) for s in ring]
            assert 18.0 < min(radii) and max(radii) < 24.0
            assert await g.mission.is_mission_finished()
            assert dist_home(rec.samples[-1]) < 1.5

    fly(go())


def test_do_orbit_flies_a_circle_facing_the_centre(sitl_vehicle):
    """DO_ORBIT: a full circle at the asked radius, nose to the centre."""
    v = sitl_vehicle()
    center = offset(LAT0, LON0, 30.0, 0.0)

    async def go():
        async with await Ground.connect(v.url) as g:
            rec = g.record()
            await airborne(g, 15.0)
            await g.action.do_orbit(
                15.0,
                4.0,
                OrbitYawBehavior.HOLD_FRONT_TO_CIRCLE_CENTER,
                *center,
                ALT0 + 15.0,
            )
            await g.until(
                lambda: (
                    abs(
                        math.hypot(
                            *ne_of(rec.samples[-1].lat, rec.samples[-1].lon, *center)
                        )
                        - 15.0
                    )
                    < 0.5
                ),
                20,
                "on circle",
            )
            start = len(rec.samples)
            await asyncio.sleep(3.2)  # 32 s of vehicle time: one lap is 23.6 s
            lap = rec.samples[start:]
            ang = [math.atan2(*reversed(ne_of(s.lat, s.lon, *center))) for s in lap]
            swept = sum(
                ((b - a + math.pi) % (2 * math.pi)) - math.pi
                for a, b in zip(ang, ang[1:])
            )
            assert abs(swept) > 2 * math.pi
            radii = [math.hypot(*ne_of(s.lat, s.lon, *center)) for s in lap]
            assert max(abs(r - 15.0) for r in radii) < 1.5
            errs = [
                angle_diff(s.heading_deg, bearing(s.lat, s.lon, *center)) for s in lap
            ]
            assert max(errs) < 10.0

    fly(go())


# --- faults and the vehicle's own failsafes -----------------------------------------


async def _away(g: Ground, north_m=40.0, alt_m=20.0):
    await airborne(g, alt_m)
    lat, lon = offset(LAT0, LON0, north_m, 0.0)
    await g.action.goto_location(lat, lon, ALT0 + alt_m, math.nan)
    await g.until(lambda: dist_home(g.rec.samples[-1]) > north_m - 2, 30, "away")


def test_gps_loss_lands_where_it_is(sitl_vehicle):
    """GPS lost in flight: the vehicle lands in place and disarms."""
    v = sitl_vehicle("--fault", "gps-loss@arm+30")

    async def go():
        async with await Ground.connect(v.url) as g:
            g.record()
            await _away(g)
            await g.until(g.landed, 60, "GPS-loss landing")
            assert "LAND" in g.rec.modes and "RETURN_TO_LAUNCH" not in g.rec.modes
            assert not (await g.telemetry.health()).is_global_position_ok
            assert any("no global position" in t for t in g.rec.texts)
            assert dist_home(g.rec.samples[-1]) > 30

    fly(go())


def test_link_loss_returns_home(sitl_vehicle):
    """The data link drops for 60 s: after COM_DL_LOSS_T the vehicle returns and
    lands at home on its own."""
    v = sitl_vehicle("--fault", "link-loss@arm+30:60")

    async def go():
        async with await Ground.connect(v.url) as g:
            g.record()
            await _away(g)
            await g.until(g.landed, 60, "link-loss return")
            assert "RETURN_TO_LAUNCH" in g.rec.modes
            assert dist_home(g.rec.samples[-1]) < 1.5
            assert "no connection to GCS" in v.log()

    fly(go())


def test_battery_low_returns_and_critical_lands(sitl_vehicle):
    """Low battery: return home; critical battery: land where it is."""
    low = sitl_vehicle("--fault", "battery-low@arm+30")
    crit = sitl_vehicle("--fault", "battery-critical@arm+30")

    async def go(v, expect_mode, near_home):
        async with await Ground.connect(v.url) as g:
            g.record()
            await _away(g)
            await g.until(g.landed, 60, f"battery failsafe {expect_mode}")
            assert expect_mode in g.rec.modes
            assert (dist_home(g.rec.samples[-1]) < 1.5) == near_home
            assert (await g.telemetry.battery()).remaining_percent < 15

    async def both():
        await asyncio.gather(go(low, "RETURN_TO_LAUNCH", True), go(crit, "LAND", False))

    fly(both())


def test_rejected_command_and_failed_upload(sitl_vehicle):
    """reject:TAKEOFF denies takeoff; mission-upload-fail fails every upload."""
    v = sitl_vehicle("--fault", "reject:TAKEOFF", "--fault", "mission-upload-fail")

    async def go():
        async with await Ground.connect(v.url) as g:
            await g.ready()
            with pytest.raises(MissionRawError):
                await g.mission.upload_mission(
                    _ring(offset(LAT0, LON0, 30, 0), 10, 4, 10)
                )
            await g.action.arm()
            with pytest.raises(ActionError) as e:
                await g.action.takeoff()
            assert e.value.result.name == "COMMAND_DENIED"
            await g.action.disarm()

    fly(go())


def test_gusts_shake_but_hold(sitl_vehicle):
    """Gusts of 8 m/s: the attitude works against them and the vehicle holds."""
    v = sitl_vehicle("--fault", "gust@20:30:8", "--seed", "5")

    async def go():
        async with await Ground.connect(v.url) as g:
            rec = g.record()
            await airborne(g, 10.0)
            tilts = []
            for _ in range(20):
                a = await g.telemetry.attitude_euler()
                tilts.append(math.hypot(a.roll_deg, a.pitch_deg))
                await asyncio.sleep(0.1)
            assert max(tilts) > 3.0
            alts = [s.rel_alt_m for s in rec.samples[-20:]]
            assert max(abs(a - 10.0) for a in alts) < 0.5

    fly(go())


def test_ardupilot_personality_as_mavsdk_sees_it(sitl_vehicle):
    """--autopilot ardupilot: MAVSDK sees ArduPilot; nothing streams until asked;
    ArduCopter's parameters; GUIDED shows as Offboard; no DO_ORBIT."""
    v = sitl_vehicle("--autopilot", "ardupilot")

    async def go():
        async with await Ground.connect(v.url) as g:
            assert (await g.system.autopilot_type()).name == "ARDUPILOT"
            rec = g.record()
            await asyncio.sleep(1.0)
            assert rec.samples == []  # silent until asked
            await g.telemetry.set_rate_position(10.0)
            await g.telemetry.set_rate_health(1.0)
            await g.telemetry.set_rate_home(1.0)
            await g.until(lambda: len(rec.samples) > 5, 5, "positions once asked")
            assert await g.param.get_param_int("RTL_ALT") == 1500
            await g.ready()
            await g.action.set_takeoff_altitude(8.0)
            await g.action.arm()
            await g.action.takeoff()
            await g.until(lambda: rec.samples[-1].rel_alt_m > 7.5, 20, "takeoff")
            assert rec.mode == "OFFBOARD"  # ArduCopter's GUIDED, as MAVSDK names it
            with pytest.raises(ActionError):
                await g.action.do_orbit(
                    10.0,
                    2.0,
                    OrbitYawBehavior.HOLD_FRONT_TO_CIRCLE_CENTER,
                    LAT0,
                    LON0,
                    ALT0 + 8.0,
                )
            await g.action.return_to_launch()
            await g.until(g.landed, 40, "landed")
            assert dist_home(rec.samples[-1]) < 1.5

    fly(go())
