"""`python -m sitl` (also `survey sitl`): the simulator's entry.

python -m sitl [--mavlink udpout:127.0.0.1:14540] [--home LAT,LON,ALT] [--speedup N]
               [--seed N] [--wind SPEED[,FROM_DEG[,GUST]]] [--fault SPEC ...]
    the simulated PX4 quadcopter, until Ctrl-C (or --duration of vehicle time)
python -m sitl field --preset cloud1 [--seed N] [--points N] [--format ply] -o DIR
python -m sitl field --family sfm|tof|tls --seed N ... -o DIR
    a simulated maize plot as a point cloud, with its truth (a preset, or a field of
    the family drawn from its seed)
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
from pathlib import Path

from sitl.field import PRESETS, make_field
from sitl.field_cloud import sample_cloud
from sitl.field_family import SENSING, family_spec
from sitl.field_io import DEFAULT_HOME, write_field


def _field(argv: list[str]) -> int:
    p = argparse.ArgumentParser(
        prog="sitl field",
        description="A simulated maize plot as a point cloud, with its truth.",
    )
    p.add_argument("--preset", default="cloud1", choices=sorted(PRESETS))
    p.add_argument(
        "--family",
        choices=list(SENSING),
        help="a field of the family (sitl/field_family.py) sensed so, drawn from --seed",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--points", type=int, help="number of points (default: the preset's)"
    )
    p.add_argument(
        "--format",
        default="ply",
        choices=["ply", "las", "laz", "npy", "pcd", "xyz", "csv", "txt"],
    )
    p.add_argument(
        "--days-after-planting",
        type=float,
        metavar="D",
        help="the same field on this day of its season (sitl/season.py): plants "
        "emerged, grown, some late, some lost; the truth keeps each plant's id",
    )
    p.add_argument("-o", "--out", required=True, metavar="DIR")
    args = p.parse_args(argv)
    if args.family:
        spec = family_spec(args.seed, args.family)
    else:
        spec = PRESETS[args.preset].with_(seed=args.seed)
    if args.points is not None:
        if args.points < 1000:
            print("sitl: error: --points must be at least 1000", file=sys.stderr)
            return 2
        spec = spec.with_(n_points=args.points)
    if args.days_after_planting is not None:
        from sitl.season import season_spec

        spec = season_spec(spec)
    fld = make_field(spec)
    if args.days_after_planting is not None:
        if not 0 <= args.days_after_planting <= 200:
            print(
                "sitl: error: --days-after-planting must be within 0..200",
                file=sys.stderr,
            )
            return 2
        from sitl.season import grow

        fld = grow(fld, args.days_after_planting)
        if not fld.plants:
            print(
                f"sitl: error: no plant has emerged {args.days_after_planting:g} days "
                "after planting",
                file=sys.stderr,
            )
            return 2
    sc = sample_cloud(fld)
    paths = write_field(Path(args.out), fld, sc, args.format)
    n_groups = sum(1 for t in sc.truth if t["double_of"] < 0)
    print(
        f"{spec.name} seed {spec.seed}: {len(sc.xyz):,} points, {len(sc.truth)} plants "
        f"({len(sc.truth) - n_groups} doubles) in {spec.n_rows} rows"
    )
    for k, v in paths.items():
        print(f"  {k}: {v}")
    return 0


def _floats(text: str, n_min: int, n_max: int, what: str) -> list[float]:
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{what}: {text!r} is not numbers") from None
    if not n_min <= len(vals) <= n_max or not all(map(math.isfinite, vals)):
        raise argparse.ArgumentTypeError(f"{what}: {text!r}")
    return vals


def _home(text: str):
    lat, lon, alt = _floats(text, 3, 3, "--home LAT,LON,ALT")
    if not (-90 < lat < 90 and -180 <= lon <= 180):
        raise argparse.ArgumentTypeError(
            f"--home {text!r}: latitude or longitude out of range"
        )
    return lat, lon, alt


def _speedup(text: str) -> float:
    if text == "max":
        return math.inf
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--speedup {text!r}: a number or max"
        ) from None
    if not v > 0:
        raise argparse.ArgumentTypeError("--speedup must be positive")
    return v


def _vehicle_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="sitl",
        description="The simulated PX4 quadcopter: MAVLink 2 over UDP, as PX4's SITL "
        "speaks it. `sitl field --help` for simulated point clouds.",
    )
    p.add_argument(
        "--mavlink",
        default="udpout:127.0.0.1:14540",
        metavar="ADDRESS",
        help="udpout:HOST:PORT (send there, as PX4 SITL does; default "
        "%(default)s) or udpin:HOST:PORT (listen)",
    )
    p.add_argument(
        "--home",
        type=_home,
        default=DEFAULT_HOME,
        metavar="LAT,LON,ALT",
        help="where the vehicle stands, WGS84 degrees and metres AMSL",
    )
    p.add_argument(
        "--speedup",
        type=_speedup,
        default=1.0,
        metavar="N",
        help="run N times faster than real time (max: as fast as possible)",
    )
    p.add_argument("--seed", type=int, default=0, help="for wind and GPS noise")
    p.add_argument(
        "--autopilot",
        default="px4",
        choices=["px4", "ardupilot"],
        help="whose ways it has: PX4's (default) or ArduCopter's (modes, parameter "
        "names, silent until asked, item 0 as home, GUIDED takeoff)",
    )
    p.add_argument(
        "--wind",
        default="0",
        metavar="SPEED[,FROM_DEG[,GUST]]",
        help="mean wind m/s, the direction it comes from, gust m/s",
    )
    p.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="SPEC",
        help="gps-loss@T, link-loss@T:D, battery-low@T, battery-critical@T, "
        "gust@T:D[:MS], reject:COMMAND, mission-upload-fail (repeatable)",
    )
    p.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="set a PX4 parameter at boot (repeatable)",
    )
    p.add_argument(
        "--gps-warmup",
        type=float,
        default=5.0,
        metavar="S",
        help="vehicle seconds before the first GPS fix (default 5)",
    )
    p.add_argument(
        "--duration",
        type=float,
        metavar="S",
        help="stop after S seconds of vehicle time",
    )
    c = p.add_argument_group("the camera (with --plot)")
    c.add_argument(
        "--plot",
        metavar="PLOT.geojson",
        help="fill this plot with a maize field and fly a camera over it",
    )
    c.add_argument(
        "--family",
        type=int,
        metavar="SEED",
        help="instead of --plot: the plot and day of this seed of sitl/plot_family.py "
        "(its GeoJSON goes to the SD card's truth/plot.geojson)",
    )
    c.add_argument(
        "--sd-card",
        default="sdcard",
        metavar="DIR",
        help="the camera's SD card: videos in DCIM/100MEDIA, the field's "
        "truth in truth/ (default %(default)s)",
    )
    c.add_argument(
        "--frame-size",
        default="plan",
        metavar="WxH",
        help="the video's frame size; 'plan' (the default): the smallest 16:9 "
        "mode in which the orbit the planner flies over --plot resolves its stalks",
    )
    c.add_argument("--fps", type=float, default=10.0, help="frame rate (default 10)")
    c.add_argument("--lens-k1", type=float, default=0.0, help="radial distortion")
    c.add_argument(
        "--camera-drift-ppm",
        type=float,
        default=50.0,
        help="the camera clock's rate error (default 50 ppm)",
    )
    c.add_argument("--no-shadows", action="store_true")
    c.add_argument(
        "--renderer",
        choices=("raster", "raycast"),
        default="raster",
        help="raster: OpenGL on the CPU (Mesa llvmpipe), the default; raycast: "
        "open3d ray casting, the slow reference",
    )
    c.add_argument(
        "--days-after-planting",
        type=float,
        metavar="D",
        help="the plot's field on this day of its season (sitl/season.py): plants "
        "emerged, grown, some late, some lost (default: the plot's crop as drawn)",
    )
    p.add_argument("-q", "--quiet", action="store_true", help="no console log")
    return p


def _camera(a, ap, p):
    """The camera component, its world and the truth on the SD card."""
    from mission.plot import PlotError, read_plot, write_plot
    from sitl.camera_component import CameraComponent, CameraConfig
    from sitl.world import World, write_truth

    day = None
    if a.family is not None:
        from sitl.plot_family import family_plot

        plot, day = family_plot(a.family)
        a.plot = str(write_plot(plot, Path(a.sd_card) / "truth" / "plot.geojson"))
        if not a.quiet:
            print(f"plot: {plot.name} of the family, in {a.plot}", flush=True)
    try:
        plot = read_plot(a.plot)
    except PlotError as e:
        p.error(str(e))
    if a.frame_size == "plan":
        from sitl.camera_component import planned_frame_size

        (w, h), why = planned_frame_size(plot)
        if not a.quiet:
            print(f"camera: {w}x{h}, the size the survey needs: {why}", flush=True)
    else:
        try:
            w, h = (int(v) for v in a.frame_size.lower().split("x"))
        except ValueError:
            p.error(
                f"--frame-size {a.frame_size!r}: expected WxH, e.g. 640x360, or plan"
            )
    if not (16 <= w <= 4096 and 16 <= h <= 4096) or not 0.5 <= a.fps <= 120:
        p.error("--frame-size or --fps out of range")
    if a.days_after_planting is not None and not 0 <= a.days_after_planting <= 200:
        p.error("--days-after-planting must be within 0..200")
    if a.renderer == "raster":
        from sitl.camera import RendererUnavailable
        from sitl.raster import check_available

        try:
            check_available()
        except RendererUnavailable as e:
            p.error(str(e))
    world = World(plot, a.seed, a.days_after_planting, day)
    sd = Path(a.sd_card)
    write_truth(world, sd)
    cfg = CameraConfig(
        Path(a.plot),
        sd,
        w,
        h,
        a.fps,
        a.seed,
        a.lens_k1,
        not a.no_shadows,
        drift_ppm=a.camera_drift_ppm,
        days_after_planting=a.days_after_planting,
        renderer=a.renderer,
        day=day,
    )
    return CameraComponent(ap, cfg, world.frame)


def _vehicle(argv: list[str]) -> int:
    from sitl.autopilot import Autopilot, VehicleConfig
    from sitl.clock import SimClock
    from sitl.faults import FaultError, Faults
    from sitl.geodesy import Home
    from sitl.link import LinkError, UdpLink
    from sitl.runner import Simulator

    p = _vehicle_parser()
    a = p.parse_args(argv)
    try:
        wind = _floats(a.wind, 1, 3, "--wind SPEED[,FROM_DEG[,GUST]]") + [0.0, 0.0]
        faults = Faults.parse(a.fault)
    except (argparse.ArgumentTypeError, FaultError) as e:
        p.error(str(e))
    if a.gps_warmup < 0:
        p.error("--gps-warmup must not be negative")
    cfg = VehicleConfig(
        home=Home(*a.home),
        seed=a.seed,
        wind_ms=wind[0],
        wind_from_deg=wind[1],
        gust_ms=wind[2],
        gps_warmup_s=a.gps_warmup,
        faults=faults,
        autopilot=a.autopilot,
    )
    ap = Autopilot(cfg)
    for kv in a.param:
        name, _, value = kv.partition("=")
        try:
            known = ap.params.set_by_name(name, float(value))
        except ValueError:
            p.error(f"--param {kv!r}: {value!r} is not a number")
        if not known:
            p.error(f"--param {kv!r}: no parameter {name!r}")
    ap._limits = ap._limits_from_params()
    try:
        link = UdpLink(a.mavlink)
    except LinkError as e:
        print(f"sitl: error: {e}", file=sys.stderr)
        return 2
    if a.plot and a.family is not None:
        p.error("--plot or --family, not both")
    components = [_camera(a, ap, p)] if a.plot or a.family is not None else []
    sim = Simulator(
        ap,
        link,
        SimClock(cfg.dt_s, a.speedup),
        components=components,
        log=None if a.quiet else print,
    )
    stopping = []
    signal.signal(signal.SIGTERM, lambda *_: stopping.append(1))
    if not a.quiet:
        who = "ArduCopter" if a.autopilot == "ardupilot" else "PX4"
        print(
            f"sitl: {who}-like quadcopter at {a.home[0]:.6f},{a.home[1]:.6f},"
            f"{a.home[2]:.1f}; MAVLink 2 to {a.mavlink}; speedup {a.speedup:g}",
            flush=True,
        )
    try:
        sim.run(a.duration, stop=lambda: bool(stopping))
    except KeyboardInterrupt:
        pass
    finally:
        link.close()
        for c in components:  # finish and finalize the videos recorded
            c.close()
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] == "field":
        return _field(argv[1:])
    if argv and argv[0] == "vehicle":
        argv = argv[1:]
    return _vehicle(argv)


if __name__ == "__main__":
    sys.exit(main())
