"""The orbit the paper flies, planned from the plot and the camera.

The vehicle circles the plot centre with the camera on it. For a chosen elevation
(the angle of the ray to the centre below the horizon) the planner finds the nearest
slant distance at which every corner of the plot, on the ground and at crop height,
lies inside the frame with a margin from every waypoint of the ring (each corner is
projected through the camera model). It then moves out as far as the prop wash asks
(a horizontal stand-off from the plot edge that grows with altitude: a 15 degree
downwash cone plus 3 m), keeps the altitude within 120 m above ground (lowering the
elevation when it has to), picks a speed at which neighbouring key frames are a few
degrees apart with several video frames to choose from and motion blur stays under
half a pixel, and budgets time and battery with a reserve.

Pure: plot, camera, vehicle and settings in; an ``OrbitPlan`` out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from pyproj import Geod, Transformer

from mission.camera import CameraModel, VehicleModel
from mission.plot import Plot
from processing.resolution import STALK_PX_MIN  # the processing's own floor

WASH_HALF_ANGLE_DEG = 15.0
WASH_BASE_M = 3.0


class PlanError(ValueError):
    """A plot that cannot be flown as asked; the message says what and why."""


class LocalFrame:
    """East/north metres about a point (azimuthal equidistant: exact distances from it)."""

    def __init__(self, lat_deg: float, lon_deg: float):
        self.lat0, self.lon0 = lat_deg, lon_deg
        proj = f"+proj=aeqd +lat_0={lat_deg} +lon_0={lon_deg} +datum=WGS84 +units=m"
        self._fwd = Transformer.from_crs("EPSG:4326", proj, always_xy=True)
        self._inv = Transformer.from_crs(proj, "EPSG:4326", always_xy=True)

    def to_local(self, lat_deg, lon_deg) -> tuple[float, float]:
        e, n = self._fwd.transform(lon_deg, lat_deg)
        return float(e), float(n)

    def to_geo(self, e_m, n_m) -> tuple[float, float]:
        lon, lat = self._inv.transform(e_m, n_m)
        return float(lat), float(lon)


@dataclass(frozen=True)
class OrbitSettings:
    elevation_deg: float = 45.0  # of the ray to the plot centre
    margin: float = 0.10  # of the frame kept free on each side
    keyframe_deg: float = 3.0  # spacing of the frames the reconstruction keeps
    frames_per_keyframe: int = 3  # video frames to choose the sharpest from
    laps: int = 1
    waypoint_step_deg: float = 10.0
    max_alt_m: float = 120.0  # above ground
    min_alt_m: float = 10.0
    crop_height_m: float = 2.5  # the tallest the crop may be
    max_blur_px: float = 0.5
    reserve: float = 0.25  # of the battery, left on landing
    home_lat_lon_deg: tuple[float, float] | None = None  # launch point


@dataclass(frozen=True)
class OrbitPlan:
    plot: Plot
    camera: CameraModel
    vehicle: VehicleModel
    settings: OrbitSettings
    centre_lat_lon_deg: tuple[float, float]
    home_lat_lon_deg: tuple[float, float]
    radius_m: float
    alt_m: float  # above the launch point (the ground)
    elevation_deg: float
    gimbal_pitch_deg: float
    roi_alt_m: float  # the aim point above ground
    standoff_m: float  # horizontal, orbit to the nearest plot edge point
    speed_ms: float
    laps: int
    ring_lat_lon_deg: tuple[tuple[float, float], ...]  # first == last: the loop closed
    gsd_centre_m: float
    gsd_far_m: float
    stalk_px: float  # the plot's stalk diameter in pixels at the centre's distance
    frame_step_deg: float  # between neighbouring video frames
    worst_frame_use: float  # of the half-frame, the plot's farthest corner
    flight_time_s: float
    battery_use: float  # 0..1
    fence_radius_m: float
    fence_max_alt_m: float
    notes: tuple[str, ...] = field(default=())

    @property
    def ring_length_m(self) -> float:
        return 2 * math.pi * self.radius_m * self.laps


def _basis(pos: np.ndarray, target: np.ndarray):
    f = target - pos
    f = f / np.linalg.norm(f)
    r = np.cross(f, [0.0, 0.0, 1.0])
    r = r / np.linalg.norm(r)
    d = np.cross(f, r)
    return r, d, f


def frame_use(points_enu, pos, target, cam: CameraModel) -> float:
    """The largest |image coordinate| of the points as a fraction of the half-frame
    (1.0: on the frame's edge); inf when a point is behind the camera."""
    r, d, f = _basis(np.asarray(pos, float), np.asarray(target, float))
    rel = np.asarray(points_enu, float) - pos
    zf = rel @ f
    if np.any(zf <= 0.1):
        return math.inf
    u = cam.fx_px * (rel @ r) / zf / (cam.width_px / 2)
    v = cam.fy_px * (rel @ d) / zf / (cam.height_px / 2)
    return float(max(np.abs(u).max(), np.abs(v).max()))


def _corners(plot: Plot, frame: LocalFrame, crop_h: float) -> np.ndarray:
    ring = [frame.to_local(lat, lon) for lon, lat in plot.boundary_lon_lat_deg[:-1]]
    ground = [(e, n, 0.0) for e, n in ring]
    top = [(e, n, crop_h) for e, n in ring]
    return np.array(ground + top)


def _ring_angles(step_deg: float, laps: int, start_deg: float) -> np.ndarray:
    """Clockwise seen from above (decreasing math angle), the loop closed."""
    n = max(8, int(math.ceil(360.0 / step_deg)))
    k = np.arange(n * laps + 1)
    return np.radians(start_deg) - 2 * math.pi * k / n


def _worst(corners, dist_m, elev, roi_z, cam, angles) -> float:
    worst = 0.0
    for a in angles:
        pos = np.array(
            [
                dist_m * math.cos(elev) * math.cos(a),
                dist_m * math.cos(elev) * math.sin(a),
                roi_z + dist_m * math.sin(elev),
            ]
        )
        worst = max(worst, frame_use(corners, pos, np.array([0, 0, roi_z]), cam))
    return worst


def _fit_distance(corners, elev, roi_z, cam, angles, limit: float) -> float:
    """The nearest slant distance at which every corner is within ``limit``."""
    lo, hi = 0.5, 5000.0
    if _worst(corners, hi, elev, roi_z, cam, angles) > limit:
        raise PlanError("the plot does not fit the camera's frame from any distance")
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if _worst(corners, mid, elev, roi_z, cam, angles) <= limit:
            hi = mid
        else:
            lo = mid
    return hi


def settings_for(plot: Plot, st: OrbitSettings = OrbitSettings()) -> OrbitSettings:
    """The settings aimed at this plot: its own crop height, where the file gives one."""
    if plot.crop_height_m is None:
        return st
    return replace(st, crop_height_m=plot.crop_height_m)


def standoff_for(alt_m: float) -> float:
    return WASH_BASE_M + math.tan(math.radians(WASH_HALF_ANGLE_DEG)) * alt_m


def plan_orbit(
    plot: Plot, cam: CameraModel, veh: VehicleModel, st: OrbitSettings = OrbitSettings()
) -> OrbitPlan:
    if not 10.0 <= st.elevation_deg <= 85.0:
        raise PlanError(f"--elevation {st.elevation_deg:g}: between 10 and 85 degrees")
    if st.laps < 1:
        raise PlanError("--laps must be at least 1")
    lat0, lon0 = plot.centre_lat_lon_deg
    frame = LocalFrame(lat0, lon0)
    corners = _corners(plot, frame, st.crop_height_m)
    r_edge = float(np.hypot(corners[:, 0], corners[:, 1]).max())
    roi_z = st.crop_height_m / 2
    home = st.home_lat_lon_deg or frame.to_geo(0.0, -(r_edge + 25.0))
    he, hn = frame.to_local(*home)
    start_deg = math.degrees(math.atan2(hn, he)) if math.hypot(he, hn) > 1 else -90.0
    angles = _ring_angles(st.waypoint_step_deg, 1, start_deg)[:-1]
    limit = 1.0 - 2 * st.margin
    notes = []
    elev = st.elevation_deg
    while True:
        e = math.radians(elev)
        dist = _fit_distance(corners, e, roi_z, cam, angles, limit)
        for _ in range(20):  # the stand-off grows with altitude: settle it
            alt = roi_z + dist * math.sin(e)
            need_r = r_edge + standoff_for(alt)
            dist = max(dist, need_r / math.cos(e), (st.min_alt_m - roi_z) / math.sin(e))
        alt = roi_z + dist * math.sin(e)
        if alt <= st.max_alt_m:
            break
        if elev <= 20.0:
            raise PlanError(
                f"plot {plot.name!r} needs {alt:.0f} m of altitude with this camera, over "
                f"the {st.max_alt_m:.0f} m limit: a wider lens or a smaller plot"
            )
        elev -= 5.0
        notes.append(
            f"elevation lowered to {elev:.0f} deg to stay under {st.max_alt_m:.0f} m"
        )
    radius = dist * math.cos(e)
    geo = _Geometry(frame, corners, r_edge, roi_z, tuple(home), start_deg)
    return _finish(plot, cam, veh, st, geo, elev, radius, alt, notes)


@dataclass(frozen=True)
class _Geometry:
    """The plot in the local frame, as the planner measured it."""

    frame: LocalFrame
    corners: np.ndarray
    r_edge: float
    roi_z: float
    home: tuple[float, float]
    start_deg: float


def _finish(plot, cam, veh, st, geo: _Geometry, elev, radius, alt, notes) -> OrbitPlan:
    frame, corners, r_edge, roi_z = geo.frame, geo.corners, geo.r_edge, geo.roi_z
    home, start_deg = geo.home, geo.start_deg
    e = math.radians(elev)
    dist = math.hypot(radius, alt - roi_z)
    all_angles = _ring_angles(st.waypoint_step_deg, st.laps, start_deg)
    worst = _worst(corners, dist, e, roi_z, cam, all_angles[:-1])
    far = float(
        max(np.linalg.norm(corners - np.array([radius, 0.0, alt]) * [1, 1, 1], axis=1))
    )
    gsd_c, gsd_far = cam.gsd_m(dist), cam.gsd_m(far)
    stalk_px = plot.stalk_diameter_m / gsd_c
    if stalk_px < STALK_PX_MIN:
        need = width_for_stalks(cam.width_px, stalk_px)
        notes.append(
            f"the camera cannot resolve the stalks: a {100 * plot.stalk_diameter_m:.1f} "
            f"cm stalk spans {stalk_px:.1f} px at the plot centre, {STALK_PX_MIN:g} are "
            f"needed to find stems; film at {need} px wide or more, or fly closer "
            "(--elevation, a smaller plot); stand counts from such video are unreliable"
        )
    key = math.radians(st.keyframe_deg)
    v_frames = cam.fps * key * radius / st.frames_per_keyframe
    v_blur = st.max_blur_px * gsd_far * radius / (max(r_edge, 0.1) * cam.exposure_s)
    speed = min(veh.cruise_ms, v_frames, v_blur)
    if speed < 1.0:
        notes.append(
            f"slow orbit: {speed:.2f} m/s keeps blur and frame spacing in check"
        )
    ring = tuple(
        frame.to_geo(radius * math.cos(a), radius * math.sin(a)) for a in all_angles
    )
    he, hn = frame.to_local(*home)
    sx, sy = radius * math.cos(all_angles[0]), radius * math.sin(all_angles[0])
    transit = math.hypot(sx - he, sy - hn)
    t = (
        alt / veh.climb_ms
        + 2 * transit / veh.cruise_ms
        + 2 * math.pi * radius * st.laps / speed
        + alt / veh.descent_ms
        + 20.0  # settling at waypoints, landing flare
    )
    use = veh.hover_power_w * 1.08 * t / 3600.0 / veh.battery_wh
    if use > 1.0 - st.reserve:
        raise PlanError(
            f"plot {plot.name!r}: the orbit needs {100 * use:.0f} % of the battery, more "
            f"than the {100 * (1 - st.reserve):.0f} % allowed with a "
            f"{100 * st.reserve:.0f} % reserve (fewer laps or a smaller plot)"
        )
    return OrbitPlan(
        plot=plot,
        camera=cam,
        vehicle=veh,
        settings=st,
        centre_lat_lon_deg=(frame.lat0, frame.lon0),
        home_lat_lon_deg=tuple(home),
        radius_m=radius,
        alt_m=alt,
        elevation_deg=elev,
        gimbal_pitch_deg=-elev,
        roi_alt_m=roi_z,
        standoff_m=radius - r_edge,
        speed_ms=speed,
        laps=st.laps,
        ring_lat_lon_deg=ring,
        gsd_centre_m=gsd_c,
        gsd_far_m=gsd_far,
        stalk_px=stalk_px,
        frame_step_deg=math.degrees(speed / radius / cam.fps),
        worst_frame_use=worst,
        flight_time_s=t,
        battery_use=use,
        fence_radius_m=max(radius, math.hypot(he, hn)) + 30.0,
        fence_max_alt_m=alt + 20.0,
        notes=tuple(notes),
    )


def width_for_stalks(width_px: int, stalk_px: float) -> int:
    """The frame width at which the same lens and orbit resolve the stalks."""
    return int(math.ceil(width_px * STALK_PX_MIN / max(stalk_px, 1e-9)))


def replan_from(plan: OrbitPlan, home_lat_lon_deg) -> OrbitPlan:
    """The same orbit, started from where the vehicle actually stands."""
    st = replace(plan.settings, home_lat_lon_deg=tuple(home_lat_lon_deg))
    return plan_orbit(plan.plot, plan.camera, plan.vehicle, st)


def distance_m(a_lat_lon, b_lat_lon) -> float:
    _, _, d = Geod(ellps="WGS84").inv(
        a_lat_lon[1], a_lat_lon[0], b_lat_lon[1], b_lat_lon[0]
    )
    return float(d)


def describe(plan: OrbitPlan) -> list[tuple[str, str]]:
    """The plan as a farmer reads it: (what, value) lines."""
    c = plan.camera
    mins, secs = divmod(int(round(plan.flight_time_s)), 60)
    return [
        ("plot", f"{plan.plot.name}, {plan.plot.area_m2:.0f} m²"),
        (
            "orbit",
            f"radius {plan.radius_m:.1f} m at {plan.alt_m:.1f} m above the launch point",
        ),
        (
            "camera",
            f"{c.name}: gimbal {plan.gimbal_pitch_deg:.0f}°, {c.width_px}×{c.height_px} "
            f"at {c.fps:g} fps, the plot fills {100 * plan.worst_frame_use:.0f} % of the "
            "half-frame at most",
        ),
        (
            "ground resolution",
            f"{100 * plan.gsd_centre_m:.2f} cm/px at the centre, "
            f"{100 * plan.gsd_far_m:.2f} cm/px at the far corner",
        ),
        (
            "stalks",
            f"{100 * plan.plot.stalk_diameter_m:.1f} cm, {plan.stalk_px:.1f} px across "
            f"at the centre ({STALK_PX_MIN:g} needed)",
        ),
        ("prop wash", f"{plan.standoff_m:.1f} m between the orbit and the plot edge"),
        (
            "speed",
            f"{plan.speed_ms:.1f} m/s, {plan.laps} lap(s) of "
            f"{2 * math.pi * plan.radius_m:.0f} m; video frames "
            f"{plan.frame_step_deg:.2f}° apart, key frames every "
            f"{plan.settings.keyframe_deg:g}°",
        ),
        (
            "flight",
            f"about {mins} min {secs:02d} s, {100 * plan.battery_use:.0f} % of the "
            f"battery ({100 * plan.settings.reserve:.0f} % reserve kept)",
        ),
        (
            "limits",
            f"altitude {plan.alt_m:.0f} m of {plan.settings.max_alt_m:.0f} m allowed; "
            f"geofence {plan.fence_radius_m:.0f} m around the plot centre",
        ),
        *[("note", n) for n in plan.notes],
    ]
