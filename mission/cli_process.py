"""`survey process` (and `survey plot --process`): the processing half of the CLI.
Parses, finds the files a survey left, shows progress, calls processing.pipeline."""

from __future__ import annotations

import contextlib
import json
from dataclasses import replace
from pathlib import Path

EXIT_REFLY = 3  # --quick: the video will not do


def add_parser(sub) -> None:
    pr = sub.add_parser(
        "process", help="video + flight log to the georeferenced plant map"
    )
    pr.add_argument("video", help="the survey's video (MP4/MOV: H.264, HEVC, mp4v)")
    pr.add_argument(
        "--flight-log",
        metavar="FLIGHT.csv",
        help="the flight log of `survey plot`, or a DJI .SRT (default: the .SRT "
        "beside the video)",
    )
    pr.add_argument(
        "--plot",
        metavar="PLOT.geojson",
        help="the plot (default: plot.geojson beside the flight log)",
    )
    add_options(pr)
    pr.add_argument("-o", "--out", required=True, metavar="SURVEY_DIR")
    pr.set_defaults(run=cmd_process)


def add_options(p) -> None:
    from mission.camera import CAMERAS

    p.add_argument(
        "--camera-model",
        dest="camera_model",
        choices=sorted(CAMERAS),
        help="the camera that filmed (default: camera.json beside the flight log, "
        "else sitl)",
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="only say, within about a minute, whether the video will do "
        f"(exit {EXIT_REFLY} if not)",
    )
    p.add_argument(
        "--method",
        default="auto",
        help="how plants are found in the cloud (default %(default)s: by the cloud's "
        "density; the video's dense clouds go to density maxima)",
    )
    p.add_argument(
        "--key-frame-deg",
        type=float,
        default=3.0,
        metavar="DEG",
        help="key frames round the orbit (default 3)",
    )
    add_allow_unresolved(p)


def add_allow_unresolved(p) -> None:
    p.add_argument(
        "--allow-unresolved",
        action="store_true",
        help="process a video whose stalks span under 2 px (refused, exit 3, "
        "otherwise): the map is made, its self-check says it is unreliable",
    )


def _lens(camera_name: str | None, log_path: Path, user_error):
    from mission.camera import CameraModel, camera
    from processing.survey_params import Lens

    cam_file = log_path.parent / "camera.json"
    if camera_name is None and cam_file.is_file():
        try:
            cam = CameraModel(**json.loads(cam_file.read_text()))
        except (ValueError, TypeError) as e:
            raise user_error(f"{cam_file}: not a camera description ({e})") from None
    else:
        cam = camera(camera_name or "sitl")
    return cam, Lens(cam.sensor_w_mm, cam.sensor_h_mm, cam.focal_mm)


def plot_info(plot):
    from processing.survey_params import PlotInfo

    return PlotInfo(
        tuple((lat, lon) for lon, lat in plot.boundary_lon_lat_deg[:-1]),
        plot.row_spacing_m,
        plot.seed_spacing_m,
        plot.stalk_diameter_m,
        plot.crop_height_m or 2.5,
        plot.row_azimuth_deg,
    )


def cmd_process(args, user_error) -> int:
    video = Path(args.video)
    log_path = Path(args.flight_log) if args.flight_log else None
    if log_path is None:
        from processing.stages import find_log

        log_path = find_log(video)
        if log_path is None:
            raise user_error(
                f"{video}: no flight log: give --flight-log FLIGHT.csv (or put the "
                "drone's .SRT beside the video)"
            )
    plot_path = Path(args.plot) if args.plot else log_path.parent / "plot.geojson"
    if not args.plot and not plot_path.is_file() and not args.quick:
        raise user_error(
            f"give --plot PLOT.geojson (no plot.geojson beside {log_path})"
        )
    return run(
        video,
        log_path,
        plot_path,
        Path(args.out),
        args.camera_model,
        args.quick,
        args.method,
        args.key_frame_deg,
        user_error,
        args.allow_unresolved,
    )


def run(
    video,
    log_path,
    plot_path,
    out,
    camera_name,
    quick,
    method,
    spacing_deg,
    user_error,
    allow_unresolved: bool = False,
) -> int:
    from mission.plot import read_plot
    from processing import pipeline
    from processing.quick import quick as quick_verdict
    from processing.survey_params import ProcessSettings

    if not video.is_file():
        raise user_error(f"{video}: no such file")
    if not log_path.is_file():
        raise user_error(f"{log_path}: no such file")
    if not 0.5 <= spacing_deg <= 30:
        raise user_error("--key-frame-deg must be within 0.5..30")
    if method not in ("auto", "voting", "density"):
        raise user_error(f"--method must be auto, voting or density, got {method!r}")
    plot = None if quick else read_plot(plot_path)
    cam, lens = _lens(camera_name, log_path, user_error)
    with _progress() as progress:
        if quick:
            v = quick_verdict(
                video, log_path, out, lens, spacing_deg, progress=progress
            )
        else:
            settings = replace(
                ProcessSettings(),
                spacing_deg=spacing_deg,
                method=method,
                allow_unresolved=allow_unresolved,
            )
            data = pipeline.process(
                video, log_path, plot_info(plot), out, lens, settings, progress
            )
    if quick:
        _print_quick(v, out)
        return 0 if v.ok else EXIT_REFLY
    _print_survey(data, out, cam.name)
    return 0


@contextlib.contextmanager
def _progress():
    """A live line on stderr naming the stage at work (lines when not a terminal)."""
    import sys
    import time

    from rich.console import Console

    con = Console(stderr=True)
    if not con.is_terminal:
        last = {"key": None, "t": 0.0}

        def plain(stage, index, count, note=""):
            now = time.monotonic()
            key = (stage, note if index < 0 else "")
            if key != last["key"] or now - last["t"] > 5:
                step = f" {index + 1}/{count}" if index >= 0 and count else ""
                print(f"process: {stage}{step} {note}".rstrip(), file=sys.stderr)
                last.update(key=key, t=now)

        yield plain
        return
    with con.status("starting") as status:

        def update(stage, index, count, note=""):
            step = f" {index + 1}/{count}" if index >= 0 and count else ""
            status.update(f"process: {stage}{step} {note}")
            if note == "unchanged, skipped":
                con.print(f"  {stage}: unchanged, skipped")

        yield update


def _print_quick(v, out: Path) -> None:
    from rich.console import Console

    con = Console()
    if v.ok:
        con.print(
            f"[green]the video will do[/green]: {v.key_frames} key frames over "
            f"{v.coverage_deg:.0f}°, {v.subset_registered} of {v.subset} registered "
            f"in the sparse check ({v.seconds:.0f} s)"
        )
    else:
        con.print("[red]refly[/red]: " + "; ".join(v.reasons))
    con.print(f"  verdict: {out / 'quick.json'}")


def _print_survey(data: dict, out: Path, camera: str) -> None:
    from rich.console import Console
    from rich.table import Table

    s = data["survey"]
    g = s["georegistration"]
    sc = s["scale_check"]
    t = Table(
        title=f"survey: {data['plants']} plants in {data['rows']['count']} rows",
        show_header=False,
    )
    for k, v in (
        (
            "key frames",
            f"{s['key_frames']}, {s['registered']} registered "
            f"({100 * s['registered_fraction']:.0f} %), camera {camera}",
        ),
        (
            "georegistration",
            f"{g['rms_m']:.2f} m RMS to GPS over {g['frames_used']} "
            f"frames; clock offset {g['clock_offset_s']:+.2f} s "
            f"({g['clock_offset_note']})",
        ),
        (
            "scale check",
            f"rows {sc['row_spacing_measured_m']:.3f} m apart in the cloud, "
            f"{sc['row_spacing_planted_m']:.3f} m planted "
            f"(ratio {sc['ratio']:.3f})",
        ),
        ("dense cloud", f"{s['dense_points']:,} points"),
        ("method", data["stats"].get("method_choice", data["method"])),
        (
            "stand",
            f"{data['stand_density_plants_per_ha']} plants/ha, "
            f"{data['gaps']} gaps, {len(data['probable_doubles'])} probable doubles",
        ),
        (
            "stages",
            ", ".join(
                f"{k} {'skipped' if v == 0 else f'{v:.0f} s'}"
                for k, v in s["this_run_s"].items()
            ),
        ),
    ):
        t.add_row(k, v)
    Console().print(t)
    for k, p in s["written"].items():
        Console().print(f"  {k}: {p}")
