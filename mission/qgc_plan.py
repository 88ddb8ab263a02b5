"""The orbit as MAVLink mission items, and as QGroundControl's `.plan` JSON.

The mission is portable between PX4 and ArduPilot (DESIGN.md, "Plan"): takeoff,
cruise speed, DO_SET_ROI_LOCATION on the plot centre, gimbal pitch, video start, the
lead-in to the ring, orbit speed, the ring of waypoints (the loop closed), video stop,
ROI none, return to launch. ArduPilot reads mission item 0 as home, so for it a home item is
put first (``for_autopilot``). Altitudes are relative to the launch point.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from pathlib import Path

from mission.orbit import OrbitPlan
from processing.atomic import write_text

FRAME_MISSION = 2
FRAME_REL = 3  # MAV_FRAME_GLOBAL_RELATIVE_ALT
NAV_WAYPOINT, NAV_RTL, NAV_TAKEOFF = 16, 20, 22
DO_CHANGE_SPEED, DO_SET_ROI_LOCATION, DO_SET_ROI_NONE = 178, 195, 197
VIDEO_START, VIDEO_STOP = 2500, 2501
DO_GIMBAL_PITCHYAW = 1000
NAN = math.nan


@dataclass(frozen=True)
class Item:
    command: int
    frame: int = FRAME_MISSION
    params: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    lat_deg: float = 0.0
    lon_deg: float = 0.0
    alt_m: float = 0.0
    tag: str = ""  # what the flight log calls reaching it (orbit_start, ...)


def mission_items(plan: OrbitPlan) -> list[Item]:
    clat, clon = plan.centre_lat_lon_deg
    ring = plan.ring_lat_lon_deg
    alt = round(plan.alt_m, 2)
    acc = 1.0  # m: the ring is a circle, not a string of stops
    items = [
        Item(
            NAV_TAKEOFF,
            FRAME_REL,
            (0.0, 0.0, 0.0, NAN),
            *plan.home_lat_lon_deg,
            alt,
            "takeoff",
        ),
        Item(DO_CHANGE_SPEED, params=(1.0, plan.vehicle.cruise_ms, -1.0, 0.0)),
        Item(
            DO_SET_ROI_LOCATION,
            FRAME_REL,
            (0.0, 0.0, 0.0, 0.0),
            clat,
            clon,
            round(plan.roi_alt_m, 2),
        ),
        Item(DO_GIMBAL_PITCHYAW, params=(plan.gimbal_pitch_deg, NAN, NAN, NAN)),
        # video from the straight lead-in on: on the circle alone a clock offset
        # between camera and log looks like a turn of the whole orbit
        Item(VIDEO_START, params=(0.0, 0.0, 0.0, 0.0), tag="video_start"),
        Item(NAV_WAYPOINT, FRAME_REL, (0.0, 2.0, 0.0, NAN), *ring[0], alt, "lead_in"),
        Item(DO_CHANGE_SPEED, params=(1.0, round(plan.speed_ms, 2), -1.0, 0.0)),
    ]
    for k, (lat, lon) in enumerate(ring[1:], start=1):
        tag = "orbit_start" if k == 1 else ("orbit_end" if k == len(ring) - 1 else "")
        items.append(
            Item(NAV_WAYPOINT, FRAME_REL, (0.0, acc, 0.0, NAN), lat, lon, alt, tag)
        )
    items += [
        Item(VIDEO_STOP, params=(0.0, 0.0, 0.0, 0.0), tag="video_stop"),
        Item(DO_SET_ROI_NONE),
        Item(DO_CHANGE_SPEED, params=(1.0, plan.vehicle.cruise_ms, -1.0, 0.0)),
        Item(NAV_RTL, tag="return"),
    ]
    return items


def for_autopilot(items: list[Item], autopilot: str, home_lat_lon_deg) -> list[Item]:
    """ArduPilot treats item 0 as home: give it one; PX4 flies item 0. ArduPilot
    takes NaN ("no change") only in param 4 of a navigation command (its
    AP_Mission::sanity_check_params; anything else is MAV_MISSION_INVALID_PARAMn):
    the gimbal's yaw and rates become 0 (yaw straight ahead, where the nose
    already points at the ROI; no rate target)."""
    if autopilot.lower() != "ardupilot":
        return list(items)
    home = Item(NAV_WAYPOINT, 0, (0.0, 0.0, 0.0, 0.0), *home_lat_lon_deg, 0.0, "home")
    fixed = []
    for i in items:
        if i.command == NAV_TAKEOFF:
            i = replace(i, lat_deg=0.0, lon_deg=0.0)
        if i.command == DO_GIMBAL_PITCHYAW:
            i = replace(i, params=tuple(0.0 if math.isnan(v) else v for v in i.params))
        fixed.append(i)
    return [home, *fixed]


def _json_num(x: float):
    return None if isinstance(x, float) and math.isnan(x) else x


def _simple(item: Item, jump_id: int) -> dict:
    p = [*item.params, item.lat_deg, item.lon_deg, item.alt_m]
    d = {
        "autoContinue": True,
        "command": item.command,
        "doJumpId": jump_id,
        "frame": item.frame,
        "params": [_json_num(float(v)) for v in p],
        "type": "SimpleItem",
    }
    if item.frame == FRAME_REL:
        d.update(
            {"AMSLAltAboveTerrain": None, "Altitude": item.alt_m, "AltitudeMode": 1}
        )
    return d


def qgc_plan(plan: OrbitPlan, items: list[Item] | None = None) -> dict:
    items = mission_items(plan) if items is None else items
    hlat, hlon = plan.home_lat_lon_deg
    clat, clon = plan.centre_lat_lon_deg
    return {
        "fileType": "Plan",
        "groundStation": "QGroundControl",
        "version": 1,
        "mission": {
            "cruiseSpeed": plan.vehicle.cruise_ms,
            "firmwareType": 12,  # PX4; QGroundControl converts for ArduPilot on load
            "globalPlanAltitudeMode": 1,
            "hoverSpeed": plan.vehicle.cruise_ms,
            "items": [_simple(it, k + 1) for k, it in enumerate(items)],
            "plannedHomePosition": [hlat, hlon, 0],
            "vehicleType": 2,  # MAV_TYPE_QUADROTOR
            "version": 2,
        },
        "geoFence": {
            "circles": [
                {
                    "circle": {
                        "center": [clat, clon],
                        "radius": round(plan.fence_radius_m, 1),
                    },
                    "inclusion": True,
                    "version": 1,
                }
            ],
            "polygons": [],
            "version": 2,
        },
        "rallyPoints": {"points": [[hlat, hlon, round(plan.alt_m, 1)]], "version": 2},
    }


def write_plan(path: Path, plan: OrbitPlan) -> Path:
    """Write the .plan atomically: a reader never sees half a file."""
    return write_text(Path(path), json.dumps(qgc_plan(plan), indent=2) + "\n")
