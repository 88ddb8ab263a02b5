"""How fast the simulated vehicle runs, on one core.

1. Unpaced: a whole survey-like flight (arm, takeoff, a 24-waypoint ring with a
   region of interest, return, land) as fast as the CPU goes, every telemetry
   message encoded and sent over a real UDP socket; vehicle seconds per wall second.
2. Held: the real-time loop (clock, link, select) at rising --speedup values for
   60 s of vehicle time each; the highest speedup it holds to within 2 %.
3. With MAVSDK (``--mavsdk``): a whole survey flight at --speedup 10 from a MAVSDK 4
   ground station (the flight test's ring), its wall time.

    python benchmarks/sitl_bench.py [--mavsdk]
"""

from __future__ import annotations

import argparse
import math
import os
import socket
import time

from pymavlink.dialects.v20 import common as mav

from sitl.autopilot import Autopilot, VehicleConfig
from sitl.clock import SimClock
from sitl.link import UdpLink
from sitl.runner import Simulator


class _Sink:
    def write(self, b):
        pass


def _script(ap: Autopilot):
    """The ground station's side of the flight, in vehicle time."""
    enc, dec = mav.MAVLink(_Sink(), 245, 190), mav.MAVLink(None)

    def send(msg):
        return ap.handle(dec.parse_buffer(msg.pack(enc))[0])

    items = []
    lat_c, lon_c, _ = ap.cfg.home.to_global((40.0, 30.0, 0.0))
    items.append(
        (
            2,
            mav.MAV_CMD_DO_SET_ROI_LOCATION,
            0,
            1,
            0,
            0,
            0,
            0,
            int(lat_c * 1e7),
            int(lon_c * 1e7),
            ap.cfg.home.alt_amsl_m,
        )
    )
    for k in range(24):
        a = 2 * math.pi * k / 24
        lat, lon, _ = ap.cfg.home.to_global(
            (40 + 25 * math.cos(a), 30 + 25 * math.sin(a), 0)
        )
        items.append(
            (
                6,
                mav.MAV_CMD_NAV_WAYPOINT,
                0,
                1,
                0,
                0,
                0,
                math.nan,
                int(lat * 1e7),
                int(lon * 1e7),
                20.0,
            )
        )
    items.append((2, mav.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0, 1, 0, 0, 0, 0, 0, 0, 0.0))
    out = send(mav.MAVLink_mission_count_message(1, 1, len(items), 0))
    while out and out[0].get_type() == "MISSION_REQUEST_INT":
        s = out[0].seq
        out = send(mav.MAVLink_mission_item_int_message(1, 1, s, *items[s], 0))
    hb = mav.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)
    armed = False
    while True:
        t = ap.time_s
        if int(t / 0.02) % 50 == 0:
            send(hb)
        if not armed and ap.prearm_failure() is None:
            send(mav.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
            send(mav.MAVLink_command_long_message(1, 1, 300, 0, 0, 0, 0, 0, 0, 0, 0))
            armed = True
        yield armed and not ap.state.armed and ap.t.armed_s is None and t > 30


def unpaced(sink_port: int) -> tuple[float, float, int]:
    ap = Autopilot(VehicleConfig(wind_ms=3.0, gust_ms=1.0))
    link = UdpLink(f"udpout:127.0.0.1:{sink_port}")
    sim = Simulator(ap, link, SimClock(ap.cfg.dt_s, math.inf), log=None)
    t0 = time.perf_counter()
    for done in _script(ap):
        if done:
            break
        sim.step()
    wall = time.perf_counter() - t0
    link.close()
    return ap.time_s, wall, link.sent


def held(speedup: float, sink_port: int, sim_s: float = 60.0) -> float:
    ap = Autopilot(VehicleConfig())
    link = UdpLink(f"udpout:127.0.0.1:{sink_port}")
    sim = Simulator(ap, link, SimClock(ap.cfg.dt_s, speedup), log=None)
    t0 = time.perf_counter()
    sim.run(sim_s)
    wall = time.perf_counter() - t0
    link.close()
    return sim_s / wall if sim.clock.slips == 0 else 0.0


def mavsdk_survey() -> float:
    import asyncio
    import subprocess
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from sitl.field_io import DEFAULT_HOME
    from tests.mavsdk_client import Ground, item, offset

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "sitl",
            "-q",
            "--speedup",
            "10",
            "--mavlink",
            f"udpout:127.0.0.1:{port}",
        ]
    )
    lat0, lon0, alt0 = DEFAULT_HOME
    center = offset(lat0, lon0, 35.0, 25.0)

    async def fly():
        t0 = time.monotonic()
        async with await Ground.connect(f"udpin://127.0.0.1:{port}") as g:
            rec = g.record()
            items = [item(0, 195, *center, 0.0)]
            for k in range(16):
                a = 2 * math.pi * k / 16
                items.append(
                    item(
                        k + 1,
                        16,
                        *offset(*center, 22 * math.cos(a), 22 * math.sin(a)),
                        20.0,
                    )
                )
            items.append(item(17, 20))
            await g.mission.upload_mission(items)
            await g.ready()
            await g.action.arm()
            await g.mission.start_mission()
            await g.until(
                lambda: rec.armed is False and len(rec.modes) > 2, 120, "landed"
            )
        return time.monotonic() - t0

    try:
        return asyncio.run(fly())
    finally:
        proc.terminate()
        proc.wait()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mavsdk", action="store_true", help="also fly MAVSDK at 10x")
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    port = sink.getsockname()[1]
    sim_s, wall, sent = unpaced(port)
    print(
        f"unpaced survey flight: {sim_s:.0f} s of vehicle time in {wall:.2f} s "
        f"= {sim_s / wall:.0f}x real time, {sent / wall:,.0f} messages/s sent "
        "(one core)"
    )
    best = 0.0
    for target in (10, 20, 40, 80, 160, 320):
        got = held(target, port, sim_s=min(60.0, 2.0 * target))
        ok = got >= 0.98 * target
        print(f"  --speedup {target:>4}: held {got:6.1f}x {'yes' if ok else 'no'}")
        if not ok:
            break
        best = target
    print(f"highest speedup held on one core: {best}x (target: at least 20x)")
    if args.mavsdk:
        print(
            f"MAVSDK survey flight (16-waypoint ring, ROI, return) at --speedup 10: "
            f"{mavsdk_survey():.1f} s of wall time"
        )
    sink.close()


if __name__ == "__main__":
    main()
