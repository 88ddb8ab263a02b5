"""Both locate methods on every simulated preset: the drone paper's cylinder voting
and the ToF paper's density maxima (with segmentation, DBSCAN and the height profile
against the soil mesh). Prints a markdown table and writes it with --out; README.md's
table is this output.

    python -m benchmarks.methods_bench [--seeds 0] [--presets cloud1 cloud2 tof] [--out FILE]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from benchmarks.accuracy_bench import ALL, VARIANTS
from processing.cloud import PointCloud
from processing.errors import LocateError
from processing.evaluate import score_map
from processing.localization.config import PRESETS as METHOD_PRESETS
from processing.locate import METHODS
from sitl.field import make_field
from sitl.field_cloud import sample_cloud


def profile_error_cm(pm, truth, stalk_diameter_m: float, upm: float) -> float | None:
    """Mean |profile top near each true stem - true height| (cm), over the plants
    the profile covers: the height profile's own error."""
    if pm.profile is None:
        return None
    al = pm.frame.to_aligned(np.array([[t["x"], t["y"], t["z"]] for t in truth]))
    row_y = np.array([r.offset_m for r in pm.rows])
    err = []
    for (x, y, _), t in zip(al, truth):
        r = int(np.argmin(np.abs(row_y - y)))
        h = pm.profile.at(r, x, 0.75 * stalk_diameter_m)
        if np.isfinite(h):
            err.append(abs(h - t["height_m"]))
    return float(np.mean(err)) * 100 if err else None


def run_one(preset: str, seed: int, method: str) -> dict:
    spec = ALL[preset].with_(seed=seed)
    fld = make_field(spec)
    sc = sample_cloud(fld)
    cfg = METHOD_PRESETS["maize"].with_(
        method=method,
        row_spacing_m=spec.row_spacing_m,
        seed_spacing_m=spec.seed_spacing_m,
        stalk_diameter_m=round(spec.stalk_diameter_m[1] * 1.3, 4),
    )
    t0 = time.perf_counter()
    try:
        pm = METHODS[method](PointCloud(sc.xyz, sc.rgb), cfg)
    except LocateError as exc:
        return {"error": str(exc)}
    dt = time.perf_counter() - t0
    gate = spec.seed_spacing_m / 2 * spec.units_per_m
    s = score_map(pm.plants, sc.truth, gate, spec.units_per_m)
    return {
        "points": len(sc.xyz),
        "expected": s.expected,
        "found": s.found,
        "precision": s.precision,
        "stem_cm": s.stem_error_mean_cm,
        "height_cm": s.height_mae_cm,
        "profile_cm": profile_error_cm(
            pm, sc.truth, cfg.stalk_diameter_m, spec.units_per_m
        ),
        "time_s": dt,
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--presets", nargs="+", default=["cloud1", "cloud2", "tof"])
    ap.add_argument("--methods", nargs="+", default=list(METHODS))
    ap.add_argument("--out", type=Path)
    a = ap.parse_args()
    lines = [
        "| preset | seed | method | points | expected | found % | precision % | stem error cm | height MAE cm | height-profile error cm | time s |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    print("\n".join(lines), flush=True)
    presets = [v for p in a.presets for v in (VARIANTS if p == "variants" else [p])]
    for preset in presets:
        for seed in a.seeds:
            for method in a.methods:
                r = run_one(preset, seed, method)
                if "error" in r:
                    line = f"| {preset} | {seed} | {method} | | | failed: {r['error']} | | | | | |"
                else:
                    prof = "-" if r["profile_cm"] is None else f"{r['profile_cm']:.2f}"
                    h = "-" if r["height_cm"] is None else f"{r['height_cm']:.2f}"
                    line = (
                        f"| {preset} | {seed} | {method} | {r['points']:,} | {r['expected']} | "
                        f"{100 * r['found']:.1f} | {100 * r['precision']:.1f} | "
                        f"{r['stem_cm']:.2f} | {h} | {prof} | {r['time_s']:.2f} |"
                    )
                print(line, flush=True)
                lines.append(line)
    if a.out:
        a.out.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
