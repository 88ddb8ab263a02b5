"""`survey evaluate`: a plant map scored against the truth. Its parser and command."""

from __future__ import annotations

import json
from pathlib import Path


def add_parser(sub) -> None:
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

    ev.set_defaults(run=cmd_evaluate)


def cmd_evaluate(args, user_error) -> int:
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
        det, tru = _geo_tables(plants_path, truth_path, user_error)
        upm = 1.0
    else:
        det = plantmap_io.read_table(plants_path, ["x", "y"])
        tru = plantmap_io.read_table(truth_path, ["x", "y", "plant_id", "double_of"])
    if args.gate is None and seed is None:
        raise user_error(
            "give --gate M or --seed-spacing M (no summary.json beside the plants file)"
        )
    gate_m = args.gate if args.gate is not None else seed / 2
    if gate_m <= 0:
        raise user_error(f"--gate must be positive, got {gate_m}")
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
    return 0


def _geo_tables(plants_path: Path, truth_path: Path, user_error):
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
            raise user_error(f"{p}: truth needs plant_id and double_of for every plant")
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
