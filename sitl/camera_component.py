"""The camera and its gimbal on the vehicle: MAVLink component 100, as MAVSDK's
camera and gimbal plugins expect one (the camera protocol and gimbal protocol v2).

It answers CAMERA_INFORMATION, CAMERA_SETTINGS, STORAGE_INFORMATION,
CAMERA_CAPTURE_STATUS and GIMBAL_MANAGER_INFORMATION requests, acknowledges
VIDEO_START_CAPTURE / VIDEO_STOP_CAPTURE (from a ground station or from the
mission), and streams its heartbeat, GIMBAL_MANAGER_STATUS and
GIMBAL_DEVICE_ATTITUDE_STATUS. The gimbal holds the autopilot's region of interest
while one is set, else the pitch it was given. While recording it takes a frame
every 1/fps of its own clock (which runs ``drift_ppm`` fast and starts
``start_latency_s`` after the command, as cameras do) and hands each pose to the
recorder.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from pymavlink.dialects.v20 import common as mav

from sitl import camera_messages as cm
from sitl.camera_messages import COMPID, PITCH_RANGE_DEG
from sitl.recorder import FrameJob, Recorder

A, DENIED, UNSUPPORTED = (
    mav.MAV_RESULT_ACCEPTED,
    mav.MAV_RESULT_DENIED,
    mav.MAV_RESULT_UNSUPPORTED,
)
SLEW_DPS = 90.0


@dataclass(frozen=True)
class CameraConfig:
    plot_path: Path
    sd_card: Path
    width_px: int = 640
    height_px: int = 360
    fps: float = 10.0
    seed: int = 0
    k1: float = 0.0  # lens distortion
    shadows: bool = True
    start_latency_s: float = 0.25
    drift_ppm: float = 50.0
    days_after_planting: float | None = None  # None: the plot's crop as drawn
    renderer: str = "raster"  # sitl.camera.RENDERERS
    day: object = None  # sitl.plot_family.FieldDay; None: the plot's usual day


class CameraComponent:
    compid = COMPID

    def __init__(self, autopilot, cfg: CameraConfig, world_frame):
        from sitl.camera import Intrinsics

        self.ap, self.cfg = autopilot, cfg
        self.intr = Intrinsics(cfg.width_px, cfg.height_px)
        self.world_frame = world_frame  # LocalFrame about the plot centre
        self.recorder = Recorder(
            cfg.plot_path,
            cfg.seed,
            cfg.width_px,
            cfg.height_px,
            cfg.k1,
            cfg.shadows,
            cfg.days_after_planting,
            cfg.renderer,
            cfg.day,
        )
        self.pitch_deg, self.yaw_deg = -45.0, 0.0  # gimbal, absolute (earth frame)
        self.commanded_pitch_deg = -45.0
        self.recording = False
        self.rec_start_s = 0.0
        self.next_frame = 0
        self.video_count = 0
        self._next_hb = self._next_att = self._next_status = 0.0
        self._last_yaw = None
        # the autopilot is the gimbal manager, this component the gimbal device
        autopilot.extra_messages[mav.MAVLINK_MSG_ID_GIMBAL_MANAGER_INFORMATION] = (
            lambda: self.encode(mav.MAVLINK_MSG_ID_GIMBAL_MANAGER_INFORMATION)
        )
        autopilot.extra_messages[mav.MAVLINK_MSG_ID_GIMBAL_MANAGER_STATUS] = (
            self._manager_status
        )
        autopilot.streams.set_interval(mav.MAVLINK_MSG_ID_GIMBAL_MANAGER_STATUS, 1e6)
        autopilot.extra_commands[mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW] = (
            self._pitchyaw
        )
        autopilot.extra_commands[mav.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE] = (
            self._configure
        )
        self.primary = (0, 0)  # (sysid, compid) in control of the gimbal

    # --- from the ground ---------------------------------------------------------

    def handle(self, m, wall_s=None) -> list:
        kind = m.get_type()
        tc = getattr(m, "target_component", None)
        if getattr(m, "target_system", 1) not in (0, 1):
            return []
        if kind in ("GIMBAL_MANAGER_SET_PITCHYAW", "GIMBAL_MANAGER_SET_ATTITUDE"):
            if tc in (0, 1, COMPID):  # to the manager (the autopilot) or to us
                self._set_attitude(m)
            return []
        if kind not in ("COMMAND_LONG", "COMMAND_INT") or tc not in (0, COMPID):
            return []
        cmd = m.command
        p = (m.param1, m.param2, m.param3, m.param4)
        res, extra = self._command(cmd, p, broadcast=tc == 0)
        if res is None:
            return []
        src = (m.get_srcSystem(), m.get_srcComponent())
        return [mav.MAVLink_command_ack_message(cmd, res, 0, 0, *src), *extra]

    def _command(self, cmd: int, p, broadcast: bool):
        """(result, extra messages); result None: not for a camera (say nothing)."""
        requests = {
            mav.MAV_CMD_REQUEST_CAMERA_INFORMATION: mav.MAVLINK_MSG_ID_CAMERA_INFORMATION,
            mav.MAV_CMD_REQUEST_CAMERA_SETTINGS: mav.MAVLINK_MSG_ID_CAMERA_SETTINGS,
            mav.MAV_CMD_REQUEST_STORAGE_INFORMATION: mav.MAVLINK_MSG_ID_STORAGE_INFORMATION,
            mav.MAV_CMD_REQUEST_CAMERA_CAPTURE_STATUS: mav.MAVLINK_MSG_ID_CAMERA_CAPTURE_STATUS,
        }
        if cmd in requests or cmd == mav.MAV_CMD_REQUEST_MESSAGE:
            mid = requests.get(cmd, int(p[0]) if math.isfinite(p[0]) else -1)
            if mid == mav.MAVLINK_MSG_ID_GIMBAL_MANAGER_INFORMATION:
                return (None if broadcast else UNSUPPORTED), []  # the autopilot's
            msg = self.encode(mid)
            if msg is None:
                return (None if broadcast else UNSUPPORTED), []
            return A, [msg]
        if broadcast:  # commands to every component: the autopilot answers those
            return None, []
        if cmd == mav.MAV_CMD_VIDEO_START_CAPTURE:
            return (A, self.start()) if not self.recording else (DENIED, [])
        if cmd == mav.MAV_CMD_VIDEO_STOP_CAPTURE:
            return (A, self.stop()) if self.recording else (DENIED, [])
        if cmd in (
            mav.MAV_CMD_SET_CAMERA_MODE,
            mav.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE,
        ):
            return A, []
        if cmd == mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW:
            if math.isfinite(p[0]):
                self.commanded_pitch_deg = max(
                    min(p[0], PITCH_RANGE_DEG[1]), PITCH_RANGE_DEG[0]
                )
            return A, []
        return UNSUPPORTED, []

    # --- recording ---------------------------------------------------------------

    def start(self) -> list:
        self.video_count += 1
        path = (
            self.cfg.sd_card / "DCIM" / "100MEDIA" / f"VID_{self.video_count:04d}.MP4"
        )
        path.parent.mkdir(parents=True, exist_ok=True)
        self.recorder.open(path, self.cfg.fps)
        self.recording, self.rec_start_s, self.next_frame = True, self.ap.time_s, 0
        return [self.encode(mav.MAVLINK_MSG_ID_CAMERA_CAPTURE_STATUS)]

    def stop(self) -> list:
        self.recorder.close_file()
        self.recording = False
        return [self.encode(mav.MAVLINK_MSG_ID_CAMERA_CAPTURE_STATUS)]

    def _frame_time(self, k: int) -> float:
        """Vehicle time of frame k: the camera's clock runs drift_ppm fast."""
        return (
            self.rec_start_s
            + self.cfg.start_latency_s
            + k / (self.cfg.fps * (1 + self.cfg.drift_ppm * 1e-6))
        )

    def _camera_pose(self) -> FrameJob:
        ap = self.ap
        n, e, d = ap.state.position_ned_m  # the truth: the camera sees where it is
        lat, lon, alt = ap.cfg.home.to_global((n, e, d))
        pe, pn = self.world_frame.to_local(lat, lon)
        up = alt - ap.cfg.home.alt_amsl_m
        roll, pitch = (0.0, 0.0)  # a gimbal holds the camera level
        yaw_rate = (
            0.0
            if self._last_yaw is None
            else ((self.yaw_deg - self._last_yaw + 180) % 360 - 180) / ap.cfg.dt_s
        )
        return FrameJob(
            self.next_frame,
            ap.time_s,
            (pe, pn, up + 0.1),
            self.yaw_deg,
            self.pitch_deg,
            roll + pitch,
            yaw_rate,
        )

    # --- each step -----------------------------------------------------------------

    def step(self, wall_s=None) -> list:
        ap, t, out = self.ap, self.ap.time_s, []
        for ev in ap.camera_events:
            out += self._mission_item(ev.item)
        ap.camera_events.clear()
        self._point_gimbal()
        if self.recording:
            while self._frame_time(self.next_frame) <= t + 1e-9:
                self.recorder.frame(self._camera_pose())
                self.next_frame += 1
        self._last_yaw = self.yaw_deg
        if t >= self._next_hb:
            self._next_hb = t + 1.0
            out.append(
                mav.MAVLink_heartbeat_message(
                    mav.MAV_TYPE_CAMERA,
                    mav.MAV_AUTOPILOT_INVALID,
                    0,
                    0,
                    mav.MAV_STATE_ACTIVE,
                    3,
                )
            )
        if t >= self._next_att:
            self._next_att = t + 0.1
            out.append(self._attitude_status(0))
            out.append((1, self._attitude_status(COMPID)))  # as the manager relays it
        if t >= self._next_status:
            self._next_status = t + 1.0
            if self.recording:
                out.append(self.encode(mav.MAVLINK_MSG_ID_CAMERA_CAPTURE_STATUS))
        self.recorder.poll()
        return out

    def _set_attitude(self, m) -> None:
        if m.get_type() == "GIMBAL_MANAGER_SET_PITCHYAW":
            pitch = math.degrees(m.pitch)
        else:  # a quaternion: its pitch
            w, x, y, z = m.q
            pitch = math.degrees(math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x)))))
        if math.isfinite(pitch):
            lo, hi = PITCH_RANGE_DEG
            self.commanded_pitch_deg = max(min(pitch, hi), lo)

    def _configure(self, p) -> int:
        """DO_GIMBAL_MANAGER_CONFIGURE: who controls the gimbal (-1 leave, -3 let go)."""
        if math.isfinite(p[0]) and math.isfinite(p[1]):
            sysid, compid = int(p[0]), int(p[1])
            if sysid >= 0:
                self.primary = (sysid, max(compid, 0))
            elif sysid == -3:
                self.primary = (0, 0)
        return A

    def _pitchyaw(self, p) -> int:
        if math.isfinite(p[0]):
            lo, hi = PITCH_RANGE_DEG
            self.commanded_pitch_deg = max(min(p[0], hi), lo)
        return A

    def _mission_item(self, it) -> list:
        if it.command == mav.MAV_CMD_VIDEO_START_CAPTURE and not self.recording:
            return self.start()
        if it.command == mav.MAV_CMD_VIDEO_STOP_CAPTURE and self.recording:
            return self.stop()
        if it.command == mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW and math.isfinite(
            it.param1
        ):
            self.commanded_pitch_deg = it.param1
        return []

    def _point_gimbal(self) -> None:
        """Towards the ROI while the autopilot has one, else the commanded pitch with
        the vehicle's heading; at the gimbal's slew rate."""
        ap = self.ap
        roi = ap.nav.roi_ned_m
        est = ap.estimate.position_ned_m
        if roi is not None:
            dn, de, dd = roi[0] - est[0], roi[1] - est[1], roi[2] - est[2]
            want_yaw = math.degrees(math.atan2(de, dn)) % 360
            want_pitch = -math.degrees(math.atan2(dd, math.hypot(dn, de)))
        else:
            want_yaw, want_pitch = ap.state.yaw_deg, self.commanded_pitch_deg
        want_pitch = max(min(want_pitch, PITCH_RANGE_DEG[1]), PITCH_RANGE_DEG[0])
        step = SLEW_DPS * ap.cfg.dt_s
        dy = (want_yaw - self.yaw_deg + 180) % 360 - 180
        self.yaw_deg = (self.yaw_deg + max(-step, min(step, dy))) % 360
        self.pitch_deg += max(-step, min(step, want_pitch - self.pitch_deg))

    # --- messages ------------------------------------------------------------------

    def _boot_ms(self) -> int:
        return int(round(self.ap.time_s * 1000))

    def _attitude_status(self, device_id: int):
        return cm.attitude_status(
            self._boot_ms(), self.pitch_deg, self.yaw_deg, device_id
        )

    def _manager_status(self):
        return cm.manager_status(self._boot_ms(), self.primary)

    def encode(self, mid: int):
        """The message with this id as the camera would send it now, or None."""
        t = self._boot_ms()
        if mid == mav.MAVLINK_MSG_ID_CAMERA_INFORMATION:
            return cm.camera_information(t, self.intr)
        if mid == mav.MAVLINK_MSG_ID_CAMERA_SETTINGS:
            return cm.camera_settings(t)
        if mid == mav.MAVLINK_MSG_ID_STORAGE_INFORMATION:
            return cm.storage_information(t)
        if mid == mav.MAVLINK_MSG_ID_CAMERA_CAPTURE_STATUS:
            # counted from when the sensor really started (the start latency after
            # the command), as a camera's own recording clock does
            began = self.rec_start_s + self.cfg.start_latency_s
            rec_ms = (
                max(int(round((self.ap.time_s - began) * 1000)), 0)
                if self.recording
                else 0
            )
            return cm.capture_status(t, self.recording, rec_ms)
        if mid == mav.MAVLINK_MSG_ID_GIMBAL_DEVICE_INFORMATION:
            return cm.gimbal_device_information(t)
        if mid == mav.MAVLINK_MSG_ID_GIMBAL_MANAGER_INFORMATION:
            return cm.gimbal_manager_information(t)
        return None

    def close(self) -> None:
        if self.recording:
            self.stop()
        self.recorder.shutdown()


def planned_frame_size(plot) -> tuple[tuple[int, int], str]:
    """The video mode the survey of this plot needs from the simulator's camera:
    the smallest in which the planned orbit resolves the plot's stalks; and a line
    saying so."""
    from mission.camera import CAMERAS, VEHICLES, video_size_for
    from mission.orbit import PlanError, plan_orbit, settings_for, width_for_stalks

    cam = CAMERAS["sitl"]
    st = settings_for(plot)  # as `survey plan` aims
    try:
        plan = plan_orbit(plot, cam, VEHICLES["sitl"], st)
    except PlanError as e:
        return (cam.width_px, cam.height_px), f"the plan's own size (no orbit: {e})"
    (w, h), ok = video_size_for(width_for_stalks(cam.width_px, plan.stalk_px))
    px = plan.stalk_px * w / cam.width_px
    why = (
        f"{100 * plot.stalk_diameter_m:.1f} cm stalks {px:.1f} px across at the centre"
    )
    if not ok:
        why += " (the largest mode, still under 2 px: the stems will not be found)"
    return (w, h), why
