"""`survey plan` and `survey plot`: the flight half of the command line."""

from __future__ import annotations

import argparse
import asyncio
import time
from pathlib import Path

from mission.camera import CAMERAS, VEHICLES


def add_parsers(sub) -> None:
    pl = sub.add_parser(
        "plan", help="plan the orbit over a plot; write a QGroundControl .plan"
    )
    pl.add_argument("plot", help="plot GeoJSON")
    pl.add_argument(
        "-o",
        "--out",
        metavar="PLAN.plan",
        help="where to write the plan (default: flightplans/NAME.plan)",
    )
    _orbit_options(pl)
    pl.set_defaults(run=cmd_plan)
    fl = sub.add_parser("plot", help="fly the survey of a plot (MAVSDK), log it, land")
    fl.add_argument("plot", help="plot GeoJSON")
    fl.add_argument(
        "--connect",
        default="udpin://0.0.0.0:14540",
        metavar="URL",
        help="udpin://, udpout://, tcpout:// or serial:// (default %(default)s)",
    )
    fl.add_argument("-o", "--out", required=True, metavar="SURVEY_DIR")
    fl.add_argument("--connect-timeout", type=float, default=30.0, metavar="S")
    fl.add_argument(
        "--process",
        action="store_true",
        help="after landing, process the video into the plant map (needs --sd-card)",
    )
    fl.add_argument(
        "--sd-card",
        metavar="DIR",
        help="where the drone's video is (DCIM/...): the simulator's --sd-card, or "
        "the card mounted after landing",
    )
    fl.add_argument(
        "--quick",
        action="store_true",
        help="with --process: only the quick verdict on the video",
    )
    from mission.cli_process import add_allow_unresolved

    add_allow_unresolved(fl)
    _orbit_options(fl)
    fl.set_defaults(run=cmd_plot)


def _orbit_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--camera",
        default="sitl",
        choices=sorted(CAMERAS),
        help="camera model (default %(default)s: the simulator's)",
    )
    p.add_argument(
        "--vehicle",
        default="sitl",
        choices=sorted(VEHICLES),
        help="airframe for speeds and battery (default %(default)s)",
    )
    p.add_argument(
        "--elevation",
        type=float,
        default=45.0,
        metavar="DEG",
        help="camera ray to the plot centre below the horizon (default 45)",
    )
    p.add_argument("--laps", type=int, default=1)
    p.add_argument(
        "--margin",
        type=float,
        default=0.10,
        help="fraction of the frame kept free on each side (default 0.10)",
    )
    p.add_argument(
        "--max-alt",
        type=float,
        default=120.0,
        metavar="M",
        help="altitude limit above ground (default 120)",
    )
    p.add_argument(
        "--reserve",
        type=float,
        default=0.25,
        help="battery fraction to land with (default 0.25)",
    )
    p.add_argument(
        "--home",
        metavar="LAT,LON",
        help="launch point (plan only; `survey plot` uses where the vehicle stands)",
    )


def _settings(args, user_error):
    from mission.orbit import OrbitSettings

    if not 0.0 <= args.margin < 0.45:
        raise user_error("--margin must be within 0..0.45")
    if not 0.0 <= args.reserve < 0.9:
        raise user_error("--reserve must be within 0..0.9")
    if not 10.0 <= args.max_alt <= 500.0:
        raise user_error("--max-alt must be within 10..500 m")
    home = None
    if args.home:
        try:
            lat, lon = (float(v) for v in args.home.split(","))
        except ValueError:
            raise user_error(f"--home takes LAT,LON, got {args.home!r}") from None
        home = (lat, lon)
    return OrbitSettings(
        elevation_deg=args.elevation,
        margin=args.margin,
        laps=args.laps,
        max_alt_m=args.max_alt,
        reserve=args.reserve,
        home_lat_lon_deg=home,
    )


def _plot_and_models(args, user_error):
    from mission.camera import camera, vehicle
    from mission.plot import read_plot

    plot = read_plot(args.plot)
    from mission.orbit import settings_for

    st = settings_for(plot, _settings(args, user_error))
    return plot, camera(args.camera), vehicle(args.vehicle), st


def cmd_plan(args, user_error) -> int:
    from rich.console import Console
    from rich.table import Table

    from mission.orbit import PlanError, describe, plan_orbit
    from mission.qgc_plan import write_plan

    plot, cam, veh, st = _plot_and_models(args, user_error)
    try:
        plan = plan_orbit(plot, cam, veh, st)
    except PlanError as e:
        raise user_error(f"{args.plot}: {e}") from None
    out = Path(args.out) if args.out else Path("flightplans") / f"{plot.name}.plan"
    write_plan(out, plan)
    t = Table(title=f"orbit over {plot.name}", show_header=False)
    for k, v in describe(plan):
        t.add_row(k, v)
    Console().print(t)
    print(f"plan: {out}")
    return 0


def cmd_plot(args, user_error) -> int:
    from mission.adapter import ConnectError, check_url
    from mission.display import FlightDisplay
    from mission.orbit import PlanError, plan_orbit
    from mission.survey import FlightOptions, Survey

    plot, cam, veh, st = _plot_and_models(args, user_error)
    if args.process and not args.sd_card:
        raise user_error("--process needs --sd-card DIR (where the video is written)")
    started = time.time()
    try:
        check_url(args.connect)
        plan_orbit(plot, cam, veh, st)  # a plot that cannot be flown: say so now
    except (ConnectError, PlanError) as e:
        raise user_error(str(e)) from None
    opts = FlightOptions(
        url=args.connect, settings=st, connect_timeout_s=args.connect_timeout
    )
    with FlightDisplay() as disp:
        survey = Survey(
            plot, cam, veh, Path(args.out), opts, say=disp.say, display=disp.update
        )
        try:
            code = asyncio.run(survey.run())
        except ConnectError as e:
            raise user_error(str(e)) from None
    log = Path(args.out) / "flight.csv"
    if log.exists():
        disp.say(f"flight log: {log} ({survey.log.rows} samples)")
    if code != 0 or not args.process:
        return code
    video = newest_video(Path(args.sd_card), started)
    if video is None:
        raise user_error(
            f"--sd-card {args.sd_card}: no video recorded during this flight under DCIM/"
        )
    from mission import cli_process

    print(f"processing {video}")
    return cli_process.run(
        video,
        log,
        Path(args.out) / "plot.geojson",
        Path(args.out),
        None,
        args.quick,
        "auto",
        3.0,
        user_error,
        args.allow_unresolved,
    )


def newest_video(
    sd_card: Path, since_epoch_s: float, stall_s: float = 120.0, cap_s: float = 3600.0
):
    """The newest finished video (MP4/MOV) under DCIM/ written since the flight
    started. While the camera is still writing one (a hidden ``.NAME.part`` file
    beside it) this waits for it, for as long as it grows (a large video can take
    minutes to finish), but no more than ``stall_s`` after it stops growing."""
    t0 = time.monotonic()
    last_growth = t0
    seen = None
    while True:
        dcim = sd_card / "DCIM"
        files = [p for p in dcim.rglob("*") if p.is_file()] if dcim.is_dir() else []
        vids = [
            p
            for p in files
            if p.suffix.lower() in (".mp4", ".mov")
            and not p.name.startswith(".")
            and p.stat().st_mtime >= since_epoch_s - 1
        ]
        parts = [p for p in files if p.name.startswith(".") and ".part" in p.name]
        now = time.monotonic()
        state = tuple(sorted((p.name, p.stat().st_size) for p in parts))
        if state != seen:
            seen, last_growth = state, now
        writing = bool(parts) and now - last_growth < stall_s
        idle = not vids and not parts and now - t0 > 30.0
        if (vids or parts) and not writing or idle or now - t0 > cap_s:
            return max(vids, key=lambda p: p.stat().st_mtime) if vids else None
        time.sleep(0.5)
