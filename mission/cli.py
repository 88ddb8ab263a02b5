"""`survey`: the command line. Parses arguments, sets up logging, calls the library.

Exit status: 0 success; 2 a user error (one line on stderr naming the file or
option); 1 an internal failure.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import sys
from pathlib import Path

EXIT_OK, EXIT_INTERNAL, EXIT_USER = 0, 1, 2


class UserError(Exception):
    pass


def _floats(text: str, n_min: int, n_max: int, name: str) -> tuple[float, ...]:
    try:
        vals = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise UserError(
            f"{name} takes {n_min}-{n_max} comma-separated numbers, got {text!r}"
        ) from None
    if not n_min <= len(vals) <= n_max:
        raise UserError(
            f"{name} takes {n_min}-{n_max} comma-separated numbers, got {text!r}"
        )
    return vals


def _crop_values(args) -> dict:
    vals = {}
    if args.plot:
        from mission.plot import read_plot

        plot = read_plot(args.plot)
        vals = {
            "row_spacing_m": plot.row_spacing_m,
            "seed_spacing_m": plot.seed_spacing_m,
            "stalk_diameter_m": plot.stalk_diameter_m,
        }
    for key in ("row_spacing_m", "seed_spacing_m", "stalk_diameter_m"):
        v = getattr(args, key)
        if v is not None:
            vals[key] = v
    missing = [k for k in ("row_spacing_m", "seed_spacing_m") if k not in vals]
    if missing:
        raise UserError(
            "give --plot PLOT.geojson or --row-spacing and --seed-spacing (metres)"
        )
    return vals


def cmd_locate(args) -> int:
    from processing import locate
    from processing.localization.config import PRESETS

    cfg = PRESETS[args.preset].with_(
        method=args.method, units=args.units, soil=args.soil, **_crop_values(args)
    )
    try:
        cfg.validate()
    except ValueError as exc:
        raise UserError(str(exc)) from None
    origin = _floats(args.origin, 2, 3, "--origin") if args.origin else None
    if origin is not None and len(origin) == 2:
        origin = (*origin, 0.0)
    with _stage_progress() as progress:
        written = locate.main(
            cfg,
            Path(args.cloud),
            Path(args.out),
            origin=origin,
            drop_invalid=args.drop_invalid,
            picture=not args.no_picture,
            progress=progress,
        )
    s = json.loads(Path(written["summary"]).read_text())
    _print_locate(s, written)
    return EXIT_OK


@contextlib.contextmanager
def _stage_progress():
    """A live line on stderr naming the stage at work (only on a terminal)."""
    from rich.console import Console

    con = Console(stderr=True)
    if not con.is_terminal:
        yield None
        return
    with con.status("reading the cloud") as status:

        def update(stage: str, index: int, count: int) -> None:
            step = f" ({index + 1}/{count})" if index >= 0 else ""
            status.update(f"locate: {stage}{step}")

        yield update


def _print_locate(s: dict, written: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    con = Console()
    t = Table(
        title=f"{s['plants']} plants in {s['rows']['count']} rows", show_header=True
    )
    for col in ("row", "plants", "gaps", "doubles", "length m"):
        t.add_column(col, justify="right")
    for r in s["rows"]["per_row"]:
        t.add_row(
            str(r["row"]),
            str(r["plants"]),
            str(r["gaps"]),
            str(r["doubles"]),
            f"{r['length_m']:.2f}",
        )
    con.print(t)
    h = s["height_m"]
    if s["stats"].get("method_choice"):
        con.print(s["stats"]["method_choice"])
    con.print(
        f"scale: {s['units']}; stand {s['stand_density_plants_per_ha']} plants/ha; "
        f"height mean {h.get('mean', 0) * 100:.1f} cm (min {h.get('min', 0) * 100:.1f}, max {h.get('max', 0) * 100:.1f}); "
        f"{s['timings_s'].get('total', 0):.2f} s"
    )
    if s.get("height_base") == "stalk bases":
        con.print("no soil in the cloud: heights are over the stalks' lowest points")
    for w in s.get("self_check", {}).get("warnings", []):
        con.print(f"[bold yellow]warning:[/] {w}")
    for k, p in written.items():
        con.print(f"  {k}: {p}")


def cmd_evaluate(args) -> int:
    from processing import plantmap_io
    from processing.evaluate import evaluate

    plants_path, truth_path = Path(args.plants), Path(args.truth)
    summary = plants_path.with_name("summary.json")
    upm, seed = args.units_per_m, args.seed_spacing
    if summary.is_file():
        s = json.loads(summary.read_text())
        upm = upm or s.get("units_per_m")
        seed = seed or s.get("parameters", {}).get("seed_spacing_m")
    upm = upm or 1.0
    flagged_ids = set(s.get("probable_doubles", [])) if summary.is_file() else None
    geo = (
        plants_path.suffix.lower() == ".geojson"
        or truth_path.suffix.lower() == ".geojson"
    )
    if geo:
        det, tru = _geo_tables(plants_path, truth_path)
        upm = 1.0
    else:
        det = plantmap_io.read_table(plants_path, ["x", "y"])
        tru = plantmap_io.read_table(truth_path, ["x", "y", "plant_id", "double_of"])
    if args.gate is None and seed is None:
        raise UserError(
            "give --gate M or --seed-spacing M (no summary.json beside the plants file)"
        )
    gate_m = args.gate if args.gate is not None else seed / 2
    if gate_m <= 0:
        raise UserError(f"--gate must be positive, got {gate_m}")
    import numpy as np

    from processing.evaluate import common_offset

    det_xy = np.column_stack([det["x"], det["y"]])
    tru_xy = np.column_stack([tru["x"], tru["y"]])
    offset = None
    if args.remove_offset:
        offset = common_offset(det_xy, tru_xy, gate_m * upm, args.remove_offset * upm)
        det_xy = det_xy - offset
    sc = evaluate(
        det_xy,
        det.get("height_m"),
        tru_xy,
        tru.get("height_m"),
        tru["plant_id"].astype(int),
        tru["double_of"].astype(int),
        gate_m * upm,
        upm,
        det_double=None
        if flagged_ids is None or "plant_id" not in det
        else np.isin(det["plant_id"].astype(int), list(flagged_ids)),
    )
    if offset is not None:
        from dataclasses import replace

        sc = replace(
            sc, common_offset_m=tuple(round(float(v) / upm, 4) for v in offset)
        )
    if args.json:
        print(json.dumps(sc.as_dict(), indent=2))
    else:
        _print_scores(sc)
    return EXIT_OK


def _geo_tables(plants_path: Path, truth_path: Path):
    """Both files to local ENU metres about the truth's centre."""
    import numpy as np

    from processing import plantmap_io
    from processing.georef import wgs84_to_enu

    def load(p: Path, truth: bool):
        if p.suffix.lower() == ".geojson":
            t = plantmap_io.read_geojson_points(p)
        else:
            t = plantmap_io.read_table(p, ["lat", "lon"])
        if truth and not {"plant_id", "double_of"} <= set(t):
            raise UserError(f"{p}: truth needs plant_id and double_of for every plant")
        return t

    det, tru = load(plants_path, False), load(truth_path, True)
    origin = (float(np.mean(tru["lat"])), float(np.mean(tru["lon"])), 0.0)
    for t in (det, tru):
        enu = wgs84_to_enu(
            np.column_stack([t["lat"], t["lon"], np.zeros(len(t["lat"]))]), origin
        )
        t["x"], t["y"] = enu[:, 0], enu[:, 1]
    return det, tru


def _pct(v: float | None) -> str:
    return "n/a" if v is None else f"{v * 100:.0f} %"


def _print_scores(sc) -> None:
    from rich.console import Console
    from rich.table import Table

    t = Table(title="plant map against the truth", show_header=False)
    rows = [
        ("truth plants (doubles)", f"{sc.truth_plants} ({sc.doubles})"),
        ("expected detections", str(sc.expected)),
        ("detections", str(sc.detections)),
        ("found", f"{sc.matched} = {sc.found * 100:.1f} %"),
        ("precision", f"{sc.precision * 100:.1f} %"),
        ("F1", f"{sc.f1:.3f}"),
        (
            "stem error mean / median / max",
            f"{sc.stem_error_mean_cm:.2f} / {sc.stem_error_median_cm:.2f} / {sc.stem_error_max_cm:.2f} cm",
        ),
        (
            "height MAE",
            "n/a" if sc.height_mae_cm is None else f"{sc.height_mae_cm:.2f} cm",
        ),
        (
            "mean offset x, y",
            f"{sc.mean_offset_cm[0]:.2f}, {sc.mean_offset_cm[1]:.2f} cm",
        ),
        ("match gate", f"{sc.gate_cm:.1f} cm"),
        *(
            []
            if sc.common_offset_m is None
            else [
                (
                    "common offset removed",
                    f"{sc.common_offset_m[0]:+.3f}, {sc.common_offset_m[1]:+.3f} m",
                )
            ]
        ),
        (
            "doubles flagged (recall / precision)",
            "n/a"
            if sc.doubles_flagged_recall is None
            and sc.doubles_flagged_precision is None
            else f"{_pct(sc.doubles_flagged_recall)} / {_pct(sc.doubles_flagged_precision)}",
        ),
    ]
    for k, v in rows:
        t.add_row(k, v)
    Console().print(t)


def cmd_merge(args) -> int:
    import numpy as np

    from processing.cloud_io import read_cloud, write_cloud
    from processing.merge import merge

    clouds = [read_cloud(p) for p in args.clouds]
    if args.voxel is not None:
        voxel = args.voxel
        if not voxel > 0:
            raise UserError(f"--voxel must be positive, got {voxel}")
    else:  # 1/100 of the first cloud's horizontal extent
        voxel = float(np.ptp(clouds[0].xyz[:, :2], axis=0).max()) / 100
    merged, regs = merge(clouds, voxel)
    write_cloud(args.out, merged)
    for r in regs[1:]:
        print(
            f"{r.source}: fitness {r.fitness:.3f}, inlier RMSE {r.rmse:.4g} (cloud units)"
        )
    print(f"merged {len(merged):,} points: {args.out}")
    return EXIT_OK


def cmd_sitl(args, rest: list[str]) -> int:
    from sitl.__main__ import main as sitl_main

    return sitl_main(rest)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="survey",
        description="Drone survey of row crops: from a point cloud to a map of every plant.",
    )
    p.add_argument("-v", "--verbose", action="store_true", help="log each stage")
    sub = p.add_subparsers(dest="command", required=True)

    lo = sub.add_parser("locate", help="locate every plant in a point cloud")
    lo.add_argument("cloud", help="PLY, LAS/LAZ, PCD, XYZ/CSV/TXT or NPY")
    lo.add_argument(
        "--plot",
        help="plot GeoJSON with row_spacing_m, seed_spacing_m, stalk_diameter_m",
    )
    lo.add_argument("--row-spacing", dest="row_spacing_m", type=float, metavar="M")
    lo.add_argument("--seed-spacing", dest="seed_spacing_m", type=float, metavar="M")
    lo.add_argument(
        "--stalk-diameter",
        dest="stalk_diameter_m",
        type=float,
        metavar="M",
        help="upper end of the crop's stalk diameter (default 0.045)",
    )
    lo.add_argument(
        "--method",
        default="voting",
        help="voting (the drone paper's cylinder votes), density (the ToF paper's "
        "density maxima, segmentation and DBSCAN) or auto (by the cloud's density)",
    )
    lo.add_argument(
        "--preset",
        default="maize",
        choices=["maize", "paper"],
        help="maize: our method; paper: the drone paper's rules as published",
    )
    lo.add_argument(
        "--soil",
        default="auto",
        choices=["auto", "present", "absent"],
        help="is there soil in the cloud? absent: a cropped or TLS cloud, heights "
        "over the stalks' lowest points (default auto: tried with soil, then without)",
    )
    lo.add_argument(
        "--units",
        default="auto",
        help="auto|m|cm|mm: the cloud's units (auto: from the row spacing)",
    )
    lo.add_argument(
        "--origin",
        metavar="LAT,LON[,ALT]",
        help="the cloud is ENU metres about this point",
    )
    lo.add_argument(
        "--drop-invalid",
        action="store_true",
        help="drop NaN/inf points instead of refusing the file",
    )
    lo.add_argument("--no-picture", action="store_true", help="skip report.png")
    lo.add_argument("-o", "--out", required=True, metavar="OUT_DIR")

    ev = sub.add_parser("evaluate", help="score a plant map against the truth")
    ev.add_argument("plants", help="plants.csv (or plants.geojson)")
    ev.add_argument("--truth", required=True, help="truth.csv (or truth.geojson)")
    ev.add_argument(
        "--gate",
        type=float,
        metavar="M",
        help="match distance in metres (default: half the seed spacing)",
    )
    ev.add_argument("--seed-spacing", type=float, metavar="M")
    ev.add_argument(
        "--units-per-m",
        type=float,
        help="cloud units per metre (default: from summary.json)",
    )
    ev.add_argument(
        "--remove-offset",
        nargs="?",
        type=float,
        const=1.5,
        default=None,
        metavar="M",
        help="first remove the map's common offset (a GPS error), searched up to M "
        "metres (default 1.5)",
    )
    ev.add_argument("--json", action="store_true")

    mg = sub.add_parser("merge", help="register several clouds of one plot into one")
    mg.add_argument(
        "clouds", nargs="+", help="two or more clouds; the first is the frame"
    )
    mg.add_argument(
        "--voxel",
        type=float,
        metavar="SIZE",
        help="feature scale in the clouds' units (default 1/100 of the plot's extent)",
    )
    mg.add_argument("-o", "--out", required=True, metavar="MERGED.ply")

    from mission.cli_batch import add_parser as add_batch
    from mission.cli_flight import add_parsers
    from mission.cli_process import add_parser as add_process
    from mission.cli_season import add_parser as add_season

    add_parsers(sub)
    add_process(sub)
    add_batch(sub)
    add_season(sub)
    sub.add_parser(
        "sitl",
        help="the simulator (python -m sitl): the vehicle; `sitl field`: simulated fields",
        add_help=False,
    )
    return p


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser()
    if argv and argv[0] == "sitl":
        args, rest = parser.parse_args(["sitl"]), argv[1:]
    else:
        args, rest = parser.parse_args(argv), []
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
        stream=sys.stderr,
    )
    from mission.plot import PlotError
    from processing.errors import ProcessingError

    try:
        if args.command == "locate":
            return cmd_locate(args)
        if args.command == "evaluate":
            return cmd_evaluate(args)
        if args.command == "merge":
            return cmd_merge(args)
        if args.command in ("plan", "plot"):
            from mission import cli_flight

            cmd = cli_flight.cmd_plan if args.command == "plan" else cli_flight.cmd_plot
            return cmd(args, UserError)
        if args.command == "process":
            from mission import cli_process

            return cli_process.cmd_process(args, UserError)
        if args.command == "batch":
            from mission import cli_batch

            return cli_batch.cmd_batch(args, UserError)
        if args.command == "season":
            from mission import cli_season

            return cli_season.cmd_season(args, UserError)
        return cmd_sitl(args, rest)
    except (UserError, ProcessingError, PlotError) as exc:
        print(f"survey: error: {exc}", file=sys.stderr)
        return EXIT_USER
    except KeyboardInterrupt:
        print("survey: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # an internal failure: one line, details with -v
        logging.getLogger("mission").debug("internal error", exc_info=True)
        print(
            f"survey: internal error: {type(exc).__name__}: {exc} (run with -v for details)",
            file=sys.stderr,
        )
        if args.verbose:
            import traceback

            traceback.print_exc()
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
