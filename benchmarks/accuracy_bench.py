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
from processing.evaluate import evaluate
from processing.localization.config import PRESETS as METHOD_PRESETS
from processing.localization.voting_method import locate
from sitl.field import PRESETS, make_field
from sitl.field_cloud import sample_cloud


def run_one(preset: str, seed: int, mode: str, points: int | None):
    spec = PRESETS[preset].with_(seed=seed, **({"n_points": points} if points else {}))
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
    t = sc.truth
    s = evaluate(
        np.array([[p.x, p.y] for p in pm.plants]),
        np.array([p.height_m for p in pm.plants]),
        np.array([[r["x"], r["y"]] for r in t]),
        np.array([r["height_m"] for r in t]),
        np.array([r["plant_id"] for r in t]),
        np.array([r["double_of"] for r in t]),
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
        "time_s": dt,
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--presets", nargs="+", default=["cloud1", "cloud2", "tof"])
    ap.add_argument("--modes", nargs="+", default=["maize", "paper"])
    ap.add_argument("--points", type=int, help="override the presets' point counts")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    lines = [
        "| preset | seed | method | points | expected | found % | precision % | stem error cm | height MAE cm | scale error % | time s |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    print("\n".join(lines), flush=True)
    for preset in args.presets:
        for seed in args.seeds:
            for mode in args.modes:
                r = run_one(preset, seed, mode, args.points)
                if "error" in r:
                    line = f"| {preset} | {seed} | {mode} | | | failed: {r['error']} | | | | | |"
                else:
                    line = (
                        f"| {preset} | {seed} | {mode} | {r['points']:,} | {r['expected']} | {100 * r['found']:.1f} | "
                        f"{100 * r['precision']:.1f} | {r['stem_cm']:.2f} | {r['height_cm']:.2f} | "
                        f"{r['scale_err_pct']:.2f} | {r['time_s']:.2f} |"
                    )
                print(line, flush=True)
                lines.append(line)
    if args.out:
        args.out.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
