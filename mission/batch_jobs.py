"""The surveys of `survey batch JOBS`: a folder of survey folders, or a CSV.

A survey folder holds its plot GeoJSON (``plot.geojson``, or the only ``*.geojson``)
and either a video (MP4/MOV, anywhere below it: an SD card's DCIM/ too) with its
flight log (``flight.csv``, or the drone's .SRT beside the video), or a point cloud
(PLY, LAS/LAZ, PCD, NPY, XYZ) in the folder itself. What `survey plot -o DIR`
leaves, with the SD card copied in, is such a folder.

A CSV has a survey a row: ``plot`` and ``input`` (paths, relative to the CSV),
and optionally ``flight_log``, ``date`` (YYYY-MM-DD), ``method``, ``camera``,
``units``, ``soil`` and ``key_frame_deg``, as the same options of `survey process`
and `survey locate`.

A survey that cannot be read fails alone (its row in the farm table says why);
JOBS that cannot be read at all, or two surveys of one plot on one date, are a
BatchError.
"""

from __future__ import annotations

import csv
import datetime as dt
from pathlib import Path

from processing.batch import BatchError, Outcome, SurveyJob

VIDEOS = (".mp4", ".mov")
CLOUDS = (".ply", ".las", ".laz", ".pcd", ".npy", ".xyz", ".txt", ".csv")
FOLDER_CLOUDS = (".ply", ".las", ".laz", ".pcd", ".npy", ".xyz")  # not .csv/.txt:
# a survey folder's CSVs are its flight log and outputs
REQUIRED = ("plot", "input")
OPTIONAL = (
    "flight_log",
    "date",
    "method",
    "camera",
    "units",
    "soil",
    "key_frame_deg",
)
CHOICES = {
    "method": ("auto", "voting", "density"),
    "units": ("auto", "m", "cm", "mm"),
    "soil": ("auto", "present", "absent"),
}
# outputs a processed survey folder may hold: never taken as its input (its
# cloud.ply is, when it has no video: a survey re-located)
OUTPUT_NAMES = {"segments.ply", "plants.geojson", "farm.geojson"}


class JobError(ValueError):
    """One survey that cannot be read; the message names the file and the problem."""


def read_jobs(path: Path, farm_dir: Path | None = None):
    """The jobs of ``path``, and an Outcome (failed) for each survey that could not
    be read."""
    path = Path(path)
    if path.is_dir():
        entries = _folder_entries(path, farm_dir)
    elif path.is_file() and path.suffix.lower() == ".csv":
        entries = _csv_entries(path)
    elif not path.exists():
        raise BatchError(f"{path}: no such file or folder")
    else:
        raise BatchError(
            f"{path}: JOBS must be a folder of survey folders or a CSV of surveys"
        )
    jobs, failed = [], []
    for source, name, make in entries:
        try:
            jobs.append(make())
        except JobError as exc:
            failed.append(Outcome(None, name, "", source, "failed", str(exc)))
    if not jobs and not failed:
        raise BatchError(f"{path}: no surveys in it")
    seen: dict[str, str] = {}
    for j in jobs:
        if j.folder in seen:
            raise BatchError(
                f"{path}: {seen[j.folder]} and {j.source} are both {j.name} on "
                f"{j.date}: give one a date (the CSV's date column)"
            )
        seen[j.folder] = j.source
    return jobs, failed


def _folder_entries(path: Path, farm_dir: Path | None):
    farm = farm_dir.resolve() if farm_dir is not None else None
    subs = sorted(
        p
        for p in path.iterdir()
        if p.is_dir() and not p.name.startswith(".") and p.resolve() != farm
    )
    return [(str(p), p.name, lambda p=p: _from_folder(p)) for p in subs]


def _from_folder(d: Path) -> SurveyJob:
    geo = [p for p in d.glob("*.geojson") if p.name not in OUTPUT_NAMES]
    plot = d / "plot.geojson"
    if not plot.is_file():
        if len(geo) != 1:
            raise JobError(
                f"{d}: no plot.geojson"
                + (f" and {len(geo)} other GeoJSON files" if geo else "")
            )
        plot = geo[0]
    videos = sorted(
        p
        for p in d.rglob("*")
        if p.suffix.lower() in VIDEOS
        and p.is_file()
        and not any(part.startswith(".") for part in p.relative_to(d).parts)
    )
    if len(videos) > 1:
        raise JobError(
            f"{d}: {len(videos)} videos ({', '.join(p.name for p in videos[:3])}): "
            "one survey a folder (or list them in a JOBS CSV)"
        )
    if videos:
        log = d / "flight.csv" if (d / "flight.csv").is_file() else None
        return make_job(str(d), plot, videos[0], flight_log=log)
    clouds = sorted(
        p
        for p in d.iterdir()
        if p.suffix.lower() in FOLDER_CLOUDS
        and p.is_file()
        and p.name not in OUTPUT_NAMES
    )
    if len(clouds) != 1:
        raise JobError(
            f"{d}: no video and "
            + (f"{len(clouds)} point clouds" if clouds else "no point cloud")
            + ": a survey folder holds one video with its flight log, or one cloud"
        )
    return make_job(str(d), plot, clouds[0])


def _csv_entries(path: Path):
    try:
        with open(path, newline="") as fh:
            rows = list(csv.DictReader(fh))
    except (UnicodeDecodeError, csv.Error) as exc:
        raise BatchError(f"{path}: not a CSV table ({exc})") from None
    header = list(rows[0]) if rows else []
    if not rows:
        raise BatchError(f"{path}: no surveys in it (a header and a row a survey)")
    missing = [c for c in REQUIRED if c not in header]
    unknown = [c for c in header if c not in (*REQUIRED, *OPTIONAL)]
    if missing or unknown:
        raise BatchError(
            f"{path}: "
            + "; ".join(
                [f"missing column(s) {', '.join(missing)}"] * bool(missing)
                + [
                    f"unknown column(s) {', '.join(map(str, unknown))} (known: "
                    f"{', '.join((*REQUIRED, *OPTIONAL))})"
                ]
                * bool(unknown)
            )
        )
    base = path.parent
    entries = []
    for i, row in enumerate(rows, start=2):
        source = f"{path}:{i}"
        name = Path(row.get("plot") or f"row {i}").stem

        def make(row=row, source=source):
            def rel(key):
                v = (row.get(key) or "").strip()
                return (base / v) if v else None

            if rel("plot") is None or rel("input") is None:
                raise JobError(f"{source}: plot and input are both needed")
            opts = {k: row[k].strip() for k in OPTIONAL if (row.get(k) or "").strip()}
            return make_job(
                source,
                rel("plot"),
                rel("input"),
                flight_log=rel("flight_log"),
                date=opts.get("date"),
                method=opts.get("method"),
                camera=opts.get("camera"),
                units=opts.get("units", "auto"),
                soil=opts.get("soil", "auto"),
                key_frame_deg=opts.get("key_frame_deg", "3"),
            )

        entries.append((source, name, make))
    return entries


def make_job(
    source: str,
    plot_path: Path,
    input_path: Path,
    flight_log: Path | None = None,
    date: str | None = None,
    method: str | None = None,
    camera: str | None = None,
    units: str = "auto",
    soil: str = "auto",
    key_frame_deg: str | float = 3.0,
) -> SurveyJob:
    """One survey, its files checked and its options validated (JobError)."""
    from mission.cli_process import plot_info
    from mission.plot import PlotError, read_plot

    try:
        plot = read_plot(plot_path)
    except PlotError as exc:
        raise JobError(str(exc)) from None
    input_path = Path(input_path)
    if not input_path.is_file():
        raise JobError(f"{input_path}: no such file")
    for key, value in (("method", method), ("units", units), ("soil", soil)):
        if value is not None and value not in CHOICES[key]:
            raise JobError(
                f"{source}: {key} must be one of {', '.join(CHOICES[key])}, got {value!r}"
            )
    try:
        kf = float(key_frame_deg)
    except ValueError:
        kf = float("nan")
    if not 0.5 <= kf <= 30:
        raise JobError(f"{source}: key_frame_deg must be within 0.5..30")
    if date is not None:
        try:
            date = dt.date.fromisoformat(date).isoformat()
        except ValueError:
            raise JobError(f"{source}: date {date!r} is not YYYY-MM-DD") from None
    common = {
        "name": plot.name,
        "source": source,
        "plot": plot_info(plot),
        "ring_lon_lat_deg": tuple(tuple(p) for p in plot.boundary_lon_lat_deg),
        "units": units,
        "soil": soil,
        "key_frame_deg": kf,
    }
    suffix = input_path.suffix.lower()
    if suffix in VIDEOS:
        log = flight_log or _find_log(input_path, Path(plot_path))
        if log is None or not Path(log).is_file():
            raise JobError(
                f"{input_path}: no flight log (flight.csv beside the plot, or the "
                "drone's .SRT beside the video)"
                + (f": {log} does not exist" if log is not None else "")
            )
        cam = _camera(camera, Path(log))
        return SurveyJob(
            **common,
            kind="video",
            date=date or _log_date(Path(log)) or _mtime_date(input_path),
            video=str(input_path),
            flight_log=str(log),
            camera=cam,
            method=method or "auto",
        )
    if suffix in CLOUDS:
        return SurveyJob(
            **common,
            kind="cloud",
            date=date or _las_date(input_path) or _mtime_date(input_path),
            cloud=str(input_path),
            method=method or "voting",  # survey locate's default
        )
    raise JobError(
        f"{input_path}: neither a video ({', '.join(VIDEOS)}) nor a point cloud "
        f"({', '.join(CLOUDS)})"
    )


def _find_log(video: Path, plot_path: Path) -> Path | None:
    from processing.stages import find_log

    srt = find_log(video)
    if srt is not None:
        return srt
    for d in (plot_path.parent, video.parent):
        if (d / "flight.csv").is_file():
            return d / "flight.csv"
    return None


def _camera(name: str | None, log: Path) -> dict:
    from mission.cli_process import _lens

    cam, _ = _lens(name, log, JobError)
    return {
        "name": cam.name,
        "sensor_w_mm": cam.sensor_w_mm,
        "sensor_h_mm": cam.sensor_h_mm,
        "focal_mm": cam.focal_mm,
    }


def _log_date(log: Path) -> str | None:
    """The UTC date of the flight log's first sample (our flight.csv)."""
    from processing.flight_log import flight_date

    d = flight_date(log)
    return d.isoformat() if d else None


def _las_date(path: Path) -> str | None:
    """A LAS/LAZ file's creation date from its header, where it has one."""
    if path.suffix.lower() not in (".las", ".laz"):
        return None
    try:
        import laspy

        with laspy.open(path) as f:
            d = f.header.date
        return d.isoformat() if d else None
    except Exception:  # an unreadable header: locate will say what is wrong
        return None


def _mtime_date(path: Path) -> str:
    """The file's modification date (UTC): the date a camera or scanner wrote it."""
    t = Path(path).stat().st_mtime
    return dt.datetime.fromtimestamp(t, dt.timezone.utc).date().isoformat()
