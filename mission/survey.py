"""`survey plot`: fly the orbit and bring the vehicle home whatever happens.

connect → telemetry → preflight checks and upload (`mission.preflight`) → arm →
mission → watch until landed and disarmed, logging every sample. When things go wrong: Ctrl-C or SIGTERM returns (a second one lands);
a lost link is said, logged, and waited out while the vehicle's own failsafe acts;
the battery under the reserve returns; a GPS loss is logged as the vehicle lands; a
refused command or a failed upload never arms.

Exit: 0 the survey was flown; 2 a user error (bad plot, bad option, no vehicle);
3 aborted, with the vehicle on the ground and disarmed.
"""

from __future__ import annotations

import asyncio
import math
import signal
import time
from dataclasses import dataclass, field
from pathlib import Path

from mission.adapter import Telemetry, Vehicle, VehicleRefused
from mission.camera import (
    CameraError,
    CameraModel,
    VehicleModel,
    from_camera_information,
)
from mission.flightlog import FlightLog
from mission.orbit import OrbitPlan, OrbitSettings, PlanError, distance_m
from mission.plot import Plot
from mission.preflight import Aborted, preflight, prepare, write_survey_files
from mission.qgc_plan import for_autopilot, mission_items

EXIT_OK, EXIT_USER, EXIT_ABORTED = 0, 2, 3
AIRBORNE_MODES = ("RETURN_TO_LAUNCH", "LAND")
WARNING = 3  # MAVSDK's StatusTextType.WARNING; higher is more severe
FAULT_WORDS = ("failsafe", "battery", "gps", "ekf")
SAID = {
    "takeoff": "took off",
    "video_start": "video recording",
    "orbit_start": "orbit started",
    "orbit_end": "orbit complete",
    "video_stop": "video stopped",
}


@dataclass
class FlightOptions:
    url: str = "udpin://0.0.0.0:14540"
    settings: OrbitSettings = OrbitSettings()
    connect_timeout_s: float = 30.0
    ready_timeout_s: float = 120.0
    link_lost_s: float = 3.0  # wall seconds without a message
    max_wall_s: float = 3600.0


@dataclass
class Watch:
    """What the watcher knows between two looks."""

    items: list
    ring: tuple[int, int]  # indices of the first and last ring waypoints
    reached: int = -1
    mode: str = ""
    was_airborne: bool = False
    link_lost: bool = False
    gps_lost: bool = False
    rtl_sent: bool = False
    aborted: str = ""
    orbit_done: bool = False
    texts_seen: int = 0
    takeoff_ms: int | None = None
    confirm_at: float | None = None
    signals: int = 0
    handled_signals: int = 0
    notes: list[str] = field(default_factory=list)


class Survey:
    def __init__(
        self,
        plot: Plot,
        cam: CameraModel,
        veh: VehicleModel,
        out_dir: Path,
        opts: FlightOptions,
        say=print,
        display=None,
    ):
        self.plot, self.cam, self.veh = plot, cam, veh
        self.out = Path(out_dir)
        self.opts, self.say, self.display = opts, say, display
        self.plan: OrbitPlan | None = None
        self.log: FlightLog | None = None
        self.v: Vehicle | None = None
        self.w: Watch | None = None
        self._camera_start: int | None = None

    async def run(self) -> int:
        self.v = await Vehicle.connect(self.opts.url, self.opts.connect_timeout_s)
        self.say(f"connected: {self.v.autopilot} autopilot on {self.opts.url}")
        info = await self.v.camera_information()
        self._no_camera = info is None
        if info is not None:
            try:
                self.cam = from_camera_information(info, self.cam.fps)
                self.say(
                    f"camera: the vehicle's own ({self.cam.name}, "
                    f"{self.cam.width_px}x{self.cam.height_px})"
                )
            except CameraError as e:
                self.say(
                    f"camera information unusable ({e}); planning with {self.cam.name}"
                )
        self.out.mkdir(parents=True, exist_ok=True)
        self.log = FlightLog(self.out / "flight.csv")
        loop = asyncio.get_running_loop()
        pre = Watch(items=[], ring=(0, 0))
        self.w = pre
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, self._on_signal)
        try:
            self.v.start_streams(self._on_sample)
            await self.v.request_telemetry()
            if self._no_camera:
                # ArduPilot without a camera passes VIDEO_START/STOP_CAPTURE items
                # and films nothing; an external camera may still record
                self.log.event("camera:none")
                self.say(
                    "no camera on the vehicle: its video items pass without "
                    "recording (film with a camera of its own, or use the SD card)"
                )
            plan = await preflight(
                self.v,
                self.plot,
                self.cam,
                self.veh,
                self.opts.settings,
                self.opts.ready_timeout_s,
                lambda: bool(self.w.signals),
                self.say,
            )
            self.plan = plan
            items = for_autopilot(
                mission_items(plan), self.v.autopilot, plan.home_lat_lon_deg
            )
            write_survey_files(self.out, plan, self.plot, self.cam)
            await prepare(self.v, plan, items, self.log, self.say)
            self.w = Watch(items=items, ring=_ring_span(items), signals=pre.signals)
            if self.w.signals:
                raise Aborted("stopped before takeoff")
            await self.v.arm()
            self.log.event("arm")
            try:
                if self.v.autopilot == "ardupilot":
                    await self._guided_takeoff(plan)
                await self.v.start_mission()
            except VehicleRefused:
                await self.v.disarm()
                raise
            return await self._watch()
        except (VehicleRefused, PlanError) as e:
            self.say(f"aborted: {e}; the vehicle was not armed")
            self.log.event("fault:" + _slug(str(e)))
            return EXIT_ABORTED
        except Aborted as e:
            self.say(f"aborted: {e}")
            return EXIT_ABORTED
        finally:
            for sig in (signal.SIGINT, signal.SIGTERM):
                loop.remove_signal_handler(sig)
            self.log.close(self.v.t if self.v else None)
            await self.v.close()

    async def _guided_takeoff(self, plan: OrbitPlan) -> None:
        """ArduCopter's AUTO does not lift off the ground by itself: take off in
        GUIDED to the orbit's altitude, then the mission (its takeoff item passes)."""
        await self.v.takeoff(plan.alt_m)
        t0 = time.monotonic()
        while self.v.t.alt_rel < 0.9 * plan.alt_m:
            if time.monotonic() - t0 > 120.0:
                raise VehicleRefused("takeoff: the vehicle did not climb")
            await asyncio.sleep(0.1)

    def _on_sample(self, t: Telemetry) -> None:
        """Each position sample: mission events first, so that they land on the
        sample at which the vehicle reported them, then the row."""
        if self.w is not None and self.w.items:
            self._progress(self.w, t)
            self._mode(self.w, t)
        if t.camera_start_ms is not None and (
            self._camera_start is None
            or abs(t.camera_start_ms - self._camera_start) > 2
        ):
            # when the recording really began, by the camera's own account
            self._camera_start = t.camera_start_ms
            self.log.event(f"camera_start_ms={t.camera_start_ms}")
        self.log.sample(t)

    def _on_signal(self) -> None:
        self.w.signals += 1

    # --- in the air -------------------------------------------------------------------

    async def _watch(self) -> int:
        t0 = time.monotonic()
        w, t = self.w, self.v.t
        while time.monotonic() - t0 < self.opts.max_wall_s:
            await asyncio.sleep(0.05)
            await self._look(w, t)
            if self.display is not None:
                self.display(self.status(t, time.monotonic() - t0))
            if w.was_airborne and not t.armed and not t.in_air:
                break
        else:
            self.say(
                "still not landed after the time limit; take control of the vehicle"
            )
            return 1
        self.log.event("landed")
        home = t.home[:2] if t.home else self.plan.home_lat_lon_deg
        d = distance_m((t.lat, t.lon), home) if math.isfinite(t.lat) else math.nan
        self.say(f"landed and disarmed, {d:.1f} m from home")
        if w.orbit_done and not w.aborted:
            self.say("survey flown: the orbit is complete")
            return EXIT_OK
        self.say(
            f"aborted: {w.aborted or 'the orbit was not completed'}; "
            "the vehicle is on the ground"
        )
        return EXIT_ABORTED

    async def _look(self, w: Watch, t: Telemetry) -> None:
        now = time.monotonic()
        self._link(w, t, now)
        self._progress(w, t)
        self._mode(w, t)
        self._texts(w, t)
        if t.in_air and not w.was_airborne:
            w.was_airborne, w.takeoff_ms = True, t.time_boot_ms
        if (
            w.was_airborne
            and t.in_air
            and not w.gps_lost
            and (t.gps_fix < 3 or not t.global_ok)
        ):
            w.gps_lost = True
            self._fault("gps_lost", "GPS lost: the vehicle's failsafe takes over")
        await self._signals(w, t)
        reserve = 100.0 * self.plan.settings.reserve
        if (
            t.in_air
            and math.isfinite(t.battery_pct)
            and t.battery_pct < reserve
            and t.mode not in AIRBORNE_MODES
            and not w.rtl_sent
        ):
            self._fault(
                "battery_reserve",
                f"battery {t.battery_pct:.0f} % under the {reserve:.0f} % reserve",
            )
            await self._rtl(w)

    def _fault(self, name: str, text: str, aborting: bool = True) -> None:
        self.log.event("fault:" + name)
        self.say(text)
        if aborting and not self.w.aborted and not self.w.orbit_done:
            self.w.aborted = text

    async def _rtl(self, w: Watch) -> None:
        w.rtl_sent = True
        try:
            await self.v.return_to_launch()
        except VehicleRefused as e:
            self.say(f"{e}; the vehicle's own failsafes remain")

    async def _signals(self, w: Watch, t: Telemetry) -> None:
        if w.signals == w.handled_signals:
            return
        w.handled_signals = w.signals
        if w.signals == 1:
            self._fault(
                "user_abort", "stop asked: returning to launch (again to land here)"
            )
            await self._rtl(w)
        else:
            self._fault("user_land", "second stop: landing where it is")
            try:
                await self.v.land()
            except VehicleRefused as e:
                self.say(str(e))

    def _link(self, w: Watch, t: Telemetry, now: float) -> None:
        stale = now - t.wall_s > self.opts.link_lost_s
        if stale and not w.link_lost:
            w.link_lost = True
            self._fault(
                "link_lost",
                "link lost: logging what arrives, waiting for it; "
                "the vehicle's own failsafe brings it home",
            )
        elif not stale and w.link_lost:
            w.link_lost = False
            self.log.event("link_back")
            w.confirm_at = now + 1.5  # a fresh heartbeat tells the mode it is in now
        elif w.confirm_at is not None and now >= w.confirm_at:
            w.confirm_at = None
            self.say(
                f"link back: the vehicle is in {t.mode or 'an unknown mode'}"
                + (" (its failsafe)" if t.mode in AIRBORNE_MODES else "")
            )

    def _progress(self, w: Watch, t: Telemetry) -> None:
        cur = t.mission_current
        while w.reached + 1 < min(cur, len(w.items)):
            w.reached += 1
            tag = w.items[w.reached].tag
            if tag:
                self.log.event(tag)
                if tag in SAID:
                    self.say(SAID[tag])
            if tag == "video_start":
                self.log.gimbal = (self.plan.gimbal_pitch_deg, math.nan)
            if w.reached >= w.ring[1]:
                w.orbit_done = True

    def _mode(self, w: Watch, t: Telemetry) -> None:
        if t.mode == w.mode:
            return
        prev, w.mode = w.mode, t.mode
        if t.mode == "RETURN_TO_LAUNCH":
            self.log.event("return")
            if not w.rtl_sent and not w.orbit_done and prev == "MISSION":
                self._fault(
                    "vehicle_return", "the vehicle is returning on its own (failsafe)"
                )
        elif t.mode == "LAND":
            self.log.event("land")
            if not w.orbit_done and not w.aborted:
                self._fault(
                    "vehicle_land", "the vehicle is landing on its own (failsafe)"
                )

    def _texts(self, w: Watch, t: Telemetry) -> None:
        for k in range(w.texts_seen, len(t.texts)):
            text = t.texts[k]
            self.say(f"vehicle: {text}")
            low = text.lower()
            # a warning or worse about a failsafe, the battery or the GPS is a
            # fault; "EKF3 IMU0 is using GPS" (INFO) is not
            level = t.text_levels[k] if k < len(t.text_levels) else WARNING
            if level >= WARNING and any(w_ in low for w_ in FAULT_WORDS):
                self.log.event("fault:" + _slug(text))
        w.texts_seen = len(t.texts)

    def status(self, t: Telemetry, elapsed_s: float) -> dict:
        w, plan = self.w, self.plan
        first, last = w.ring
        cur = t.mission_current
        if not w.was_airborne:
            phase = "takeoff"
        elif t.mode in AIRBORNE_MODES:
            phase = "return" if t.mode == "RETURN_TO_LAUNCH" else "landing"
        elif cur < first:
            phase = "to the orbit"
        elif cur <= last:
            phase = f"orbit {cur - first + 1}/{last - first + 1}"
        else:
            phase = "orbit done"
        flown_s = (
            0.0 if w.takeoff_ms is None else (t.time_boot_ms - w.takeoff_ms) / 1000
        )
        dist = math.nan
        if 0 <= cur < len(w.items) and w.items[cur].lat_deg and math.isfinite(t.lat):
            dist = distance_m(
                (t.lat, t.lon), (w.items[cur].lat_deg, w.items[cur].lon_deg)
            )
        return {
            "phase": phase,
            "waypoint": f"{max(cur, 0)}/{len(w.items)}",
            "distance_m": dist,
            "alt_m": t.alt_rel,
            "battery_pct": t.battery_pct,
            "elapsed_s": elapsed_s,
            "remaining_s": max(0.0, plan.flight_time_s - flown_s),
            "mode": t.mode,
            "link": "lost" if w.link_lost else "ok",
        }


def _ring_span(items) -> tuple[int, int]:
    tags = [i.tag for i in items]
    return tags.index("orbit_start"), tags.index("orbit_end")


def _slug(text: str) -> str:
    return "_".join(text.lower().replace(":", " ").replace(",", " ").split())[:60]
