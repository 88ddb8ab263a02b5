"""The simulated airframe: a kinematic multicopter with speed, acceleration, climb and
yaw-rate limits, ground contact and battery drain by power drawn.

Pure: a state, a setpoint, the wind and dt give the next state. No sockets, no clock,
no randomness (noise belongs to the sensors). Frame: NED metres about home; yaw in
degrees clockwise from north.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

G_MS2 = 9.80665


@dataclass(frozen=True)
class MulticopterLimits:
    max_speed_h_ms: float = 12.0
    max_climb_ms: float = 3.0
    max_descent_ms: float = 1.5
    max_accel_ms2: float = 4.0
    max_yaw_rate_dps: float = 90.0
    mass_kg: float = 1.5
    hover_power_w: float = 180.0
    drag_power_w_per_ms2: float = 0.9  # extra power per (airspeed m/s)^2
    battery_wh: float = 80.0


@dataclass(frozen=True)
class VehicleState:
    time_s: float = 0.0
    position_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    velocity_ned_ms: tuple[float, float, float] = (0.0, 0.0, 0.0)
    accel_ned_ms2: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw_deg: float = 0.0
    armed: bool = False
    on_ground: bool = True
    energy_used_wh: float = 0.0

    def battery_remaining(self, limits: MulticopterLimits) -> float:
        """0..1 of the pack's energy left."""
        return max(0.0, 1.0 - self.energy_used_wh / limits.battery_wh)


@dataclass(frozen=True)
class Setpoint:
    """What the flight controller asks of the airframe: a position to fly to (with a
    cruise speed) or a velocity to hold, and optionally a heading."""

    position_ned_m: tuple[float, float, float] | None = None
    velocity_ned_ms: tuple[float, float, float] | None = None
    speed_ms: float = 5.0
    yaw_deg: float | None = None
    max_descent_ms: float | None = None  # a slower descent (landing)


def _desired_velocity(
    state: VehicleState, sp: Setpoint, lim: MulticopterLimits
) -> np.ndarray:
    if sp.position_ned_m is None:
        v = np.array(
            sp.velocity_ned_ms if sp.velocity_ned_ms is not None else (0.0, 0.0, 0.0)
        )
    else:
        err = np.array(sp.position_ned_m) - np.array(state.position_ned_m)
        v = np.zeros(3)
        h = float(np.hypot(err[0], err[1]))
        if h > 1e-6:  # slow down in time to stop at the target: v = sqrt(2 a d)
            speed = min(
                sp.speed_ms,
                lim.max_speed_h_ms,
                math.sqrt(2 * 0.8 * lim.max_accel_ms2 * h),
            )
            v[:2] = err[:2] / h * speed
        down = lim.max_descent_ms
        if sp.max_descent_ms is not None:
            down = min(down, sp.max_descent_ms)
        vz_cap = down if err[2] > 0 else lim.max_climb_ms
        v[2] = math.copysign(
            min(vz_cap, math.sqrt(2 * 0.8 * lim.max_accel_ms2 * abs(err[2]))), err[2]
        )
    h = float(np.hypot(v[0], v[1]))
    if h > lim.max_speed_h_ms:
        v[:2] *= lim.max_speed_h_ms / h
    v[2] = float(np.clip(v[2], -lim.max_climb_ms, lim.max_descent_ms))
    return v


def _fall(state: VehicleState, dt: float) -> VehicleState:
    vn, ve, vd = state.velocity_ned_ms
    vd1 = vd + G_MS2 * dt
    n, e, d = state.position_ned_m
    d1 = d + 0.5 * (vd + vd1) * dt
    if d1 >= 0.0:
        return replace(
            state,
            time_s=state.time_s + dt,
            position_ned_m=(n, e, 0.0),
            velocity_ned_ms=(0.0, 0.0, 0.0),
            accel_ned_ms2=(0.0, 0.0, 0.0),
            on_ground=True,
        )
    return replace(
        state,
        time_s=state.time_s + dt,
        position_ned_m=(n + vn * dt, e + ve * dt, d1),
        velocity_ned_ms=(vn, ve, vd1),
        accel_ned_ms2=(0.0, 0.0, G_MS2),
    )


def _turn(yaw_deg: float, target_deg: float | None, max_step_deg: float) -> float:
    if target_deg is None:
        return yaw_deg
    diff = (target_deg - yaw_deg + 180.0) % 360.0 - 180.0
    return (yaw_deg + float(np.clip(diff, -max_step_deg, max_step_deg))) % 360.0


def power_w(velocity_ned_ms, wind_ned_ms, lim: MulticopterLimits) -> float:
    """Electrical power: hover, drag at the airspeed, and the work of climbing."""
    air = np.array(velocity_ned_ms) - np.array(wind_ned_ms)
    climb = max(0.0, -float(velocity_ned_ms[2]))
    return (
        lim.hover_power_w
        + lim.drag_power_w_per_ms2 * float(air @ air)
        + lim.mass_kg * G_MS2 * climb / 0.6
    )


def step(
    state: VehicleState,
    sp: Setpoint,
    wind_ned_ms: tuple[float, float, float],
    dt: float,
    lim: MulticopterLimits,
) -> VehicleState:
    """Advance the airframe by ``dt`` seconds towards the setpoint."""
    if dt <= 0:
        raise ValueError("dt must be positive")
    if not state.armed:
        if state.on_ground:
            return replace(
                state,
                time_s=state.time_s + dt,
                velocity_ned_ms=(0.0, 0.0, 0.0),
                accel_ned_ms2=(0.0, 0.0, 0.0),
            )
        return _fall(state, dt)  # disarmed in the air: no thrust
    v0 = np.array(state.velocity_ned_ms)
    want = _desired_velocity(state, sp, lim)
    if state.on_ground and want[2] >= -0.1:  # resting on its feet: it does not slide
        return replace(
            state,
            time_s=state.time_s + dt,
            velocity_ned_ms=(0.0, 0.0, 0.0),
            accel_ned_ms2=(0.0, 0.0, 0.0),
            yaw_deg=state.yaw_deg,
            energy_used_wh=state.energy_used_wh
            + power_w((0.0, 0.0, 0.0), wind_ned_ms, lim) * 0.15 * dt / 3600.0,
        )
    dv = want - v0
    dv_max = lim.max_accel_ms2 * dt
    n = float(np.linalg.norm(dv))
    if n > dv_max:
        dv *= dv_max / n
    v1 = v0 + dv
    p1 = np.array(state.position_ned_m) + 0.5 * (v0 + v1) * dt
    on_ground = False
    if p1[2] >= 0.0:  # the ground (home's altitude): the vehicle rests on it
        p1[2] = 0.0
        if v1[2] > 0:
            v1 = np.zeros(3)
        on_ground = bool(np.linalg.norm(v1) < 0.05)
    energy = state.energy_used_wh + power_w(v1, wind_ned_ms, lim) * dt / 3600.0
    return VehicleState(
        time_s=state.time_s + dt,
        position_ned_m=tuple(float(x) for x in p1),
        velocity_ned_ms=tuple(float(x) for x in v1),
        accel_ned_ms2=tuple(float(x) for x in dv / dt),
        yaw_deg=_turn(state.yaw_deg, sp.yaw_deg, lim.max_yaw_rate_dps * dt),
        armed=True,
        on_ground=on_ground,
        energy_used_wh=energy,
    )


def attitude_deg(
    state: VehicleState, wind_ned_ms, lim: MulticopterLimits
) -> tuple[float, float]:
    """(roll, pitch) a multicopter needs for this acceleration against the wind's
    drag, in the body frame of its heading."""
    drag = 0.12 * (
        np.array(wind_ned_ms) - np.array(state.velocity_ned_ms)
    )  # m/s^2 per m/s
    a = np.array(state.accel_ned_ms2) - drag
    yaw = math.radians(state.yaw_deg)
    fwd = a[0] * math.cos(yaw) + a[1] * math.sin(yaw)
    right = -a[0] * math.sin(yaw) + a[1] * math.cos(yaw)
    pitch = -math.degrees(math.atan2(fwd, G_MS2))
    roll = math.degrees(math.atan2(right, G_MS2))
    return roll, pitch
