"""`survey locate`: a point cloud to the plant map. Its parser and its command."""

from __future__ import annotations

import contextlib
import json
from pathlib import Path


def add_parser(sub) -> None:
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

    lo.set_defaults(run=cmd_locate)


def _floats(
    text: str, n_min: int, n_max: int, name: str, user_error
) -> tuple[float, ...]:
    try:
        vals = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise user_error(
            f"{name} takes {n_min}-{n_max} comma-separated numbers, got {text!r}"
        ) from None
    if not n_min <= len(vals) <= n_max:
        raise user_error(
            f"{name} takes {n_min}-{n_max} comma-separated numbers, got {text!r}"
        )
    return vals


def _crop_values(args, user_error) -> dict:
    vals = {}
    if args.plot:
        from mission.plot import read_plot

        plot = read_plot(args.plot)
        vals = {
            "row_spacing_m": plot.row_spacing_m,
            "seed_spacing_m": plot.seed_spacing_m,
            "stalk_diameter_m": plot.stalk_diameter_m,
        }
        if plot.row_azimuth_deg is not None:
            vals["row_azimuth_deg"] = plot.row_azimuth_deg
    for key in ("row_spacing_m", "seed_spacing_m", "stalk_diameter_m"):
        v = getattr(args, key)
        if v is not None:
            vals[key] = v
    missing = [k for k in ("row_spacing_m", "seed_spacing_m") if k not in vals]
    if missing:
        raise user_error(
            "give --plot PLOT.geojson or --row-spacing and --seed-spacing (metres)"
        )
    return vals


def cmd_locate(args, user_error) -> int:
    from processing import locate
    from processing.localization.config import PRESETS

    cfg = PRESETS[args.preset].with_(
        method=args.method,
        units=args.units,
        soil=args.soil,
        **_crop_values(args, user_error),
    )
    try:
        cfg.validate()
    except ValueError as exc:
        raise user_error(str(exc)) from None
    origin = _floats(args.origin, 2, 3, "--origin", user_error) if args.origin else None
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
    return 0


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
