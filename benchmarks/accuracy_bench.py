"""Accuracy of `locate` on simulated fields: ours and the paper's rules, side by side.
Prints a table (markdown) and writes it with --out.

    python benchmarks/accuracy_bench.py [--seeds 0 1 2] [--presets cloud1 cloud2 tof] [--out FILE]

On the field family (sitl/field_family.py), per sensing family and over all, the
median and the worst decile of each measure for voting, density, auto and the
paper's preset on the same clouds; the held-out seeds 1000-1099 by default:

    python benchmarks/accuracy_bench.py --family [--family-seeds 1000 1100] [--max-points N] [--jobs 2]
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


FAMILY_METHODS = ("voting", "density", "auto", "paper")


def run_family_one(seed: int, sensing: str, max_points: int) -> list[dict]:
    """Every method on one field of the family, as `survey locate` runs them with
    the planter's values from the plot (its upper stalk diameter, 1.3 x)."""
    from processing import selfcheck
    from processing.locate import METHODS, locate_auto
    from sitl.field_family import family_spec

    spec = family_spec(seed, sensing, max_points)
    fld = make_field(spec)
    sc = sample_cloud(fld)
    cloud = PointCloud(sc.xyz, sc.rgb)
    out = []
    for method in FAMILY_METHODS:
        preset = "paper" if method == "paper" else "maize"
        cfg = METHOD_PRESETS[preset].with_(
            method="voting" if method == "paper" else method,
            row_spacing_m=spec.row_spacing_m,
            seed_spacing_m=spec.seed_spacing_m,
            stalk_diameter_m=round(spec.stalk_diameter_m[1] * 1.3, 4),
        )
        r = {"seed": seed, "sensing": sensing, "method": method, "points": len(cloud)}
        t0 = time.perf_counter()
        try:
            if cfg.method == "auto":
                pm = locate_auto(cloud, cfg)[0]
            else:
                pm = METHODS[cfg.method](cloud, cfg)
        except (LocateError, ValueError) as exc:
            r.update(error=str(exc), found=0.0, precision=0.0)
            out.append(r)
            continue
        s = score_map(
            pm.plants,
            sc.truth,
            spec.seed_spacing_m / 2 * spec.units_per_m,
            spec.units_per_m,
        )
        r.update(
            expected=s.expected,
            found=s.found,
            precision=s.precision,
            stem_cm=s.stem_error_mean_cm,
            height_cm=s.height_mae_cm,
            time_s=time.perf_counter() - t0,
            warnings=selfcheck.check(pm, spec.seed_spacing_m, spec.row_spacing_m)[
                "warnings"
            ],
        )
        out.append(r)
    return out


def _family_table(results: list[dict], title: str) -> list[str]:
    """Median and worst decile per sensing family and method, then over all."""
    lines = [
        f"### {title}",
        "",
        "| family | method | fields | failed | found % median / worst decile | precision % median / worst decile | stem error cm median / worst decile | height MAE cm median / worst decile |",
        "|---|---|---|---|---|---|---|---|",
    ]
    groups = sorted({r["sensing"] for r in results}) + ["all"]
    for g in groups:
        for m in FAMILY_METHODS:
            rs = [
                r
                for r in results
                if r["method"] == m and (g == "all" or r["sensing"] == g)
            ]
            if not rs:
                continue
            fail = sum("error" in r for r in rs)

            def q(key, worst_high, scale=1.0, rs=rs):
                v = np.array(  # a map with no true plant has no stem error
                    [
                        r[key]
                        for r in rs
                        if r.get(key) is not None
                        and np.isfinite(r[key])
                        and "error" not in r
                    ]
                )
                if key in ("found", "precision"):  # a refusal finds nothing
                    v = np.array([r[key] for r in rs])
                if not len(v):
                    return "-"
                w = np.percentile(v, 90 if worst_high else 10)
                return f"{scale * np.median(v):.1f} / {scale * w:.1f}"

            lines.append(
                f"| {g} | {m} | {len(rs)} | {fail} | {q('found', False, 100)} | "
                f"{q('precision', False, 100)} | {q('stem_cm', True)} | {q('height_cm', True)} |"
            )
    return lines


def _num(v) -> str:
    return "-" if v is None else f"{v:.2f}"


def main_family(args) -> None:
    from concurrent.futures import ProcessPoolExecutor

    from sitl.field_family import SENSING

    lo, hi = args.family_seeds
    jobs = [(s, f, args.max_points) for s in range(lo, hi) for f in SENSING]
    results: list[dict] = []
    with ProcessPoolExecutor(args.jobs) as ex:
        for rs in ex.map(run_family_one, *zip(*jobs)):
            for r in rs:
                tag = r.get("error", "")
                print(
                    f"{r['sensing']} {r['seed']} {r['method']}: "
                    + (
                        f"failed: {tag}"
                        if tag
                        else f"found {100 * r['found']:.1f} precision {100 * r['precision']:.1f} "
                        f"stem {_num(r['stem_cm'])} height {_num(r['height_cm'])} "
                        f"({r['time_s']:.1f} s)"
                    ),
                    flush=True,
                )
            results += rs
    lines = _family_table(
        results,
        f"field family, seeds {lo}-{hi - 1}, at most {args.max_points:,} points",
    )
    print("\n".join(lines))
    if args.out:
        args.out.write_text("\n".join(lines) + "\n")
    if args.json:
        import json

        args.json.write_text(json.dumps(results, indent=1))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--family", action="store_true", help="the field family")
    ap.add_argument("--family-seeds", type=int, nargs=2, default=[1000, 1100])
    ap.add_argument("--max-points", type=int, default=10_000_000)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--json", type=Path, help="every run's figures (family)")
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
    if args.family:
        return main_family(args)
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
