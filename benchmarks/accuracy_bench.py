"""Accuracy of `locate` on every simulated preset over several seeds: ours and the
paper's rules, side by side. Prints a table (markdown) and writes it with --out.

    python benchmarks/accuracy_bench.py [--seeds 0 1 2] [--presets cloud1 cloud2 tof] [--out FILE]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from processing.cloud import PointCloud
from processing.errors import LocateError
from processing.evaluate import score_map
from processing.localization.config import PRESETS as METHOD_PRESETS
from processing.localization.voting_method import locate
from sitl.field import PRESETS, make_field
from sitl.field_cloud import sample_cloud

# Fields the presets do not cover, to check that nothing is tuned to them: other row
# counts and spacings, other units, steep tilt, heavy noise, tall and tiny plants.
VARIANTS = {
    "8rows_50cm_mm": PRESETS["cloud1"].with_(
        name="8rows_50cm_mm",
        n_rows=8,
        row_spacing_m=0.5,
        seed_spacing_m=0.15,
        plants_per_row=20,
        units_per_m=1000.0,
        rotation_rad=-1.2,
        tilt_deg=0.0,
        offset=(5e3, 2e3, 100.0),
        hole_radius_m=0.0,
        n_points=2_500_000,
        height_m=(0.4, 0.6),
    ),
    "3rows_1m_steep": PRESETS["cloud2"].with_(
        name="3rows_1m_steep",
        n_rows=3,
        row_spacing_m=1.0,
        seed_spacing_m=0.25,
        plants_per_row=16,
        units_per_m=7.5,
        rotation_rad=2.0,
        tilt_deg=10.0,
        n_points=1_500_000,
        weeds_per_m2=2.0,
    ),
    "noisy_cloud1": PRESETS["cloud1"].with_(
        name="noisy_cloud1", noise_m=0.009, outlier_fraction=0.02, blob_count=20
    ),
    "tall_v12": PRESETS["cloud1"].with_(
        name="tall_v12",
        height_m=(1.0, 1.5),
        plants_per_row=30,
        stalk_diameter_m=(0.025, 0.035),
        n_points=4_000_000,
        leaf_length_factor=0.6,
    ),
    "tiny_v2_cm": PRESETS["tof"].with_(
        name="tiny_v2_cm", height_m=(0.06, 0.15), n_points=1_500_000, units_per_m=100.0
    ),
}
ALL = {**PRESETS, **VARIANTS}


def _pct(v) -> str:
    return "-" if v is None else f"{100 * v:.0f}"


def _field_spacing(fld) -> float:
    """The planted rows' mean spacing (m): least squares over their positions."""
    y = np.asarray(fld.row_y_m)
    return float(np.polyfit(np.arange(len(y)), y, 1)[0])


def run_one(preset: str, seed: int, mode: str, points: int | None):
    spec = ALL[preset].with_(seed=seed, **({"n_points": points} if points else {}))
    fld = make_field(spec)
    sc = sample_cloud(fld)
    cfg = METHOD_PRESETS[mode].with_(
        row_spacing_m=spec.row_spacing_m,
        seed_spacing_m=spec.seed_spacing_m,
        stalk_diameter_m=round(spec.stalk_diameter_m[1] * 1.3, 4),
    )
    t0 = time.perf_counter()
    try:
        pm = locate(PointCloud(sc.xyz, sc.rgb), cfg)
    except LocateError as exc:
        return {"preset": preset, "seed": seed, "mode": mode, "error": str(exc)}
    dt = time.perf_counter() - t0
    s = score_map(
        pm.plants,
        sc.truth,
        spec.seed_spacing_m / 2 * spec.units_per_m,
        spec.units_per_m,
    )
    return {
        "preset": preset,
        "seed": seed,
        "mode": mode,
        "points": len(sc.xyz),
        "expected": s.expected,
        "found": s.found,
        "precision": s.precision,
        "stem_cm": s.stem_error_mean_cm,
        "height_cm": s.height_mae_cm,
        "scale_err_pct": 100 * abs(pm.frame.units_per_m / spec.units_per_m - 1),
        # against the rows as planted (each row deviates a little from nominal)
        "scale_err_field_pct": 100
        * abs(
            pm.frame.units_per_m
            / (spec.units_per_m * _field_spacing(fld) / spec.row_spacing_m)
            - 1
        ),
        "doubles_recall": s.doubles_flagged_recall,
        "doubles_precision": s.doubles_flagged_precision,
        "time_s": dt,
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument(
        "--presets",
        nargs="+",
        default=["cloud1", "cloud2", "tof"],
        help=f"any of {', '.join(ALL)}; 'variants' for the unseen-field set",
    )
    ap.add_argument("--modes", nargs="+", default=["maize", "paper"])
    ap.add_argument("--points", type=int, help="override the presets' point counts")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    lines = [
        "| preset | seed | method | points | expected | found % | precision % | stem error cm | height MAE cm | scale error % (vs planted rows) | doubles flagged R/P % | time s |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    print("\n".join(lines), flush=True)
    presets = [v for p in args.presets for v in (VARIANTS if p == "variants" else [p])]
    for preset in presets:
        for seed in args.seeds:
            for mode in args.modes:
                r = run_one(preset, seed, mode, args.points)
                if "error" in r:
                    line = f"| {preset} | {seed} | {mode} | | | failed: {r['error']} | | | | | | |"
                else:
                    line = (
                        f"| {preset} | {seed} | {mode} | {r['points']:,} | {r['expected']} | {100 * r['found']:.1f} | "
                        f"{100 * r['precision']:.1f} | {r['stem_cm']:.2f} | {r['height_cm']:.2f} | "
                        f"{r['scale_err_pct']:.2f} ({r['scale_err_field_pct']:.2f}) | {_pct(r['doubles_recall'])}/{_pct(r['doubles_precision'])} | {r['time_s']:.2f} |"
                    )
                print(line, flush=True)
                lines.append(line)
    if args.out:
        args.out.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
