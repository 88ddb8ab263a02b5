"""Before the vehicle arms: the preflight checks (health, GPS fix, home, battery
with its reserve, the plan inside the limits), the plan re-made from where the
vehicle stands, the survey's files beside the log, and the vehicle made ready
(return altitude, mission, fence and rally, the GCS failsafe looked at).

Each a function of the adapter's ``Vehicle``; ``say`` tells the pilot, ``log`` is
the flight log. `mission.survey` calls them in order.
"""

from __future__ import annotations

import asyncio
import json
import math
import time
from collections.abc import Callable
from dataclasses import asdict, replace
from pathlib import Path

from mission.adapter import Vehicle, VehicleRefused
from mission.camera import CameraModel, VehicleModel
from mission.flightlog import FlightLog
from mission.orbit import OrbitPlan, OrbitSettings, PlanError, distance_m, plan_orbit
from mission.plot import Plot, plot_geojson
from mission.qgc_plan import write_plan
from processing.atomic import write_text

MAX_LAUNCH_DISTANCE_M = 1000.0  # beyond this the vehicle is not at this plot


class Aborted(Exception):
    """The survey stopped with the vehicle safe on the ground (exit 3)."""


async def preflight(
    v: Vehicle,
    plot: Plot,
    cam: CameraModel,
    veh: VehicleModel,
    settings: OrbitSettings,
    ready_timeout_s: float,
    stopped: Callable[[], bool],
    say=print,
) -> OrbitPlan:
    """Wait until the vehicle is ready (``stopped()`` aborts), then plan the orbit
    from its home and check the plan against the battery and the limits."""
    t, t0 = v.t, time.monotonic()
    checks = {
        "position": lambda: math.isfinite(t.lat),
        "GPS 3-D fix": lambda: t.gps_fix >= 3,
        "global position": lambda: t.global_ok,
        "home position": lambda: t.home is not None,
        "battery": lambda: math.isfinite(t.battery_pct),
        "pre-arm checks": lambda: t.armable,
    }
    while True:
        failing = [k for k, ok in checks.items() if not ok()]
        if not failing:
            break
        if stopped():
            raise Aborted("stopped during preflight")
        if time.monotonic() - t0 > ready_timeout_s:
            raise VehicleRefused(
                f"preflight: not ready after {ready_timeout_s:g} s: "
                + ", ".join(failing)
            )
        await asyncio.sleep(0.1)
    home = t.home[:2]
    d = distance_m(home, plot.centre_lat_lon_deg)
    if d > MAX_LAUNCH_DISTANCE_M:
        raise PlanError(
            f"preflight: the vehicle is {d:.0f} m from the plot "
            f"(at most {MAX_LAUNCH_DISTANCE_M:.0f} m)"
        )
    plan = plan_orbit(plot, cam, veh, replace(settings, home_lat_lon_deg=tuple(home)))
    left = t.battery_pct / 100.0 - plan.battery_use
    if left < plan.settings.reserve:
        raise PlanError(
            f"preflight: battery {t.battery_pct:.0f} % leaves {100 * left:.0f} % after "
            f"the flight, under the {100 * plan.settings.reserve:.0f} % reserve"
        )
    if plan.alt_m > plan.settings.max_alt_m:
        raise PlanError("preflight: the plan flies above the altitude limit")
    say(
        f"preflight passed: orbit r={plan.radius_m:.1f} m at {plan.alt_m:.1f} m, "
        f"{plan.flight_time_s / 60:.1f} min, {100 * plan.battery_use:.0f} % battery"
    )
    return plan


def write_survey_files(
    out: Path, plan: OrbitPlan, plot: Plot, cam: CameraModel
) -> None:
    """The flown plan, the plot and the camera that films it, beside the log (for
    processing the video later)."""
    write_plan(out / "flight.plan", plan)
    write_text(out / "plot.geojson", json.dumps(plot_geojson(plot), indent=2) + "\n")
    write_text(out / "camera.json", json.dumps(asdict(cam), indent=2) + "\n")


async def prepare(
    v: Vehicle, plan: OrbitPlan, items, log: FlightLog, say=print
) -> None:
    """Return altitude, then the mission, fence and rally up to the vehicle."""
    # return at the orbit's altitude, not the autopilot's default (PX4: 60 m)
    if v.autopilot == "ardupilot":
        ok = await v.set_param("RTL_ALT", plan.alt_m * 100.0)  # cm
        await gcs_failsafe_check(v, log, say)
    else:
        ok = await v.set_param("RTL_RETURN_ALT", plan.alt_m)
        await v.set_param("MIS_TAKEOFF_ALT", plan.alt_m)
    say(
        f"return altitude set to {plan.alt_m:.1f} m"
        if ok
        else "the vehicle keeps its own return altitude (parameter not set)"
    )
    said = await v.upload(
        items,
        plan.fence_radius_m,
        plan.centre_lat_lon_deg,
        (*plan.home_lat_lon_deg, plan.alt_m),
    )
    took = [k for k in ("geofence", "rally") if said.get(k) == "accepted"]
    say(f"uploaded {len(items)} mission items" + "".join(f", {k}" for k in took))
    for k in ("geofence", "rally"):
        if k in said and said[k] != "accepted":
            say(f"{said[k]}; flying without it")
            log.event(f"no_{k}")


async def gcs_failsafe_check(v: Vehicle, log: FlightLog, say=print) -> None:
    """ArduCopter's GCS failsafe watches only the heartbeats of MAV_GCS_SYSID
    (SYSID_MYGCS before 4.7): say so when it is on but watches another ground
    station, since then a lost link to us is never noticed by the vehicle."""
    if not await v.get_param("FS_GCS_ENABLE"):
        say("the vehicle's GCS failsafe is off (FS_GCS_ENABLE 0)")
        return
    gcs = await v.get_param("MAV_GCS_SYSID")
    if gcs is None:
        gcs = await v.get_param("SYSID_MYGCS")
    if gcs is not None and int(gcs) != v.sysid:
        say(
            f"warning: the vehicle's GCS failsafe watches system {int(gcs)}, "
            f"not this ground station ({v.sysid}): set MAV_GCS_SYSID {v.sysid} "
            "for it to act when this link is lost"
        )
        log.event("gcs_failsafe_elsewhere")
