"""How well `survey season` follows plants, against the GPS offset between flights
and against the share of plants lost: simulated seasons of clouds (sitl.season, the
cloud1 layout grown to maize's mature height), each date's cloud placed by a GPS off
by the offset in a random direction, its map by `survey locate`, the season scored
against each date's truth (processing.season_eval). The seeds are the held-out
range's (1000-1099); "seasons" counts those whose every date gave a map.

    python benchmarks/season_bench.py [--seeds 1000 1001 1002 1003] [--days 14 25 35 50]
                                      [--points 250000] [--figure docs/season.png]
"""

from __future__ import annotations

import argparse
import math
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np


def one_season(root: Path, seed: int, days, points: int, offset_m: float, loss: float):
    from mission.cli import main
    from processing.season_eval import score
    from sitl.field import PRESETS, make_field
    from sitl.field_cloud import sample_cloud
    from sitl.field_io import DEFAULT_HOME, write_field
    from sitl.season import Season, grow, season_spec

    spec = PRESETS["cloud1"].with_(
        seed=seed, n_points=points, units_per_m=1.0, tilt_deg=0.0, offset=(0, 0, 0)
    )
    fld = make_field(season_spec(spec))
    season = replace(Season(), loss_rate=loss)
    rng = np.random.default_rng(seed)
    args, dated = [], []
    for d in days:
        a = rng.uniform(0, 2 * math.pi)
        e, n = offset_m * math.cos(a), offset_m * math.sin(a)
        home = (
            DEFAULT_HOME[0] + n / 111_320.0,
            DEFAULT_HOME[1] + e / (111_320.0 * math.cos(math.radians(DEFAULT_HOME[0]))),
            DEFAULT_HOME[2],
        )
        g = grow(fld, d, season)
        out = root / f"d{d}"
        write_field(out, g, sample_cloud(g), home=home)
        rc = main(
            [
                "locate",
                str(out / "cloud.ply"),
                "--plot",
                str(out / "plot.geojson"),
                "--no-picture",
                "-o",
                str(out / "map"),
            ]
        )
        if rc != 0:
            return None
        date = (np.datetime64("2026-05-01") + np.timedelta64(d, "D")).astype(str)
        args.append(f"{out / 'map'}@{date}")
        dated.append((out / "map" / "plants.csv", out / "truth.csv"))
    if main(["season", *args, "-o", str(root / "season")]) != 0:
        return None
    return score(root / "season", dated, spec.seed_spacing_m)


def _fmt(v) -> str:
    return "  -  " if v is None else f"{100 * v:5.1f}"


def main() -> None:
    import contextlib
    import io

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1000, 1001, 1002, 1003])
    ap.add_argument("--days", type=int, nargs="+", default=[14, 25, 35, 50])
    ap.add_argument("--points", type=int, default=250_000)
    ap.add_argument(
        "--figure", type=Path, help="keep the first season's season.png here"
    )
    a = ap.parse_args()
    cases = [(off, 0.05) for off in (0.5, 1.0, 2.0, 3.0)]
    cases += [(1.5, loss) for loss in (0.0, 0.1, 0.2)]
    print(
        f"seasons of {len(a.days)} dates (days {', '.join(map(str, a.days))} after "
        f"planting), seeds {', '.join(map(str, a.seeds))}, {a.points:,} points a cloud"
    )
    print(
        f"{'GPS offset m':>12} {'lost %':>6} | {'self-matched %':>14} | "
        f"{'lost: true rep recall prec':>27} | {'sites: true rep recall prec':>27} | "
        f"{'late: true rep recall prec':>27} | "
        f"{'growth MAE cm/d':>15} | seasons"
    )
    for off, loss in cases:
        agg = {"pairs": 0, "same": 0.0, "g": []}
        agg |= {k: [0, 0, 0] for k in ("lost", "lost_sites", "late")}
        ok = 0
        for seed in a.seeds:
            with (
                tempfile.TemporaryDirectory() as tmp,
                contextlib.redirect_stdout(io.StringIO()),
            ):
                sc = one_season(Path(tmp), seed, a.days, a.points, off, loss)
                if a.figure and sc is not None and not a.figure.exists():
                    import shutil

                    a.figure.parent.mkdir(parents=True, exist_ok=True)
                    shutil.copy(Path(tmp) / "season" / "season.png", a.figure)
            if sc is None:  # a date's map refused (locate's error)
                continue
            ok += 1
            agg["pairs"] += sc["pairs"]
            agg["same"] += (sc["self_matched"] or 0) * sc["pairs"]
            for k in ("lost", "lost_sites", "late"):
                t, r = sc[k]["true"], sc[k]["reported"]
                tp = round((sc[k]["recall"] or 0) * t)
                agg[k] = [agg[k][0] + t, agg[k][1] + r, agg[k][2] + tp]
            if sc["growth_rate_mae_cm_per_day"] is not None:
                agg["g"].append(sc["growth_rate_mae_cm_per_day"])

        def pr(v):
            t, r, tp = v
            return (
                f"{t:>4} {r:>3} {_fmt(tp / t if t else None)} "
                f"{_fmt(tp / r if r else None)}"
            )

        same = agg["same"] / agg["pairs"] if agg["pairs"] else None
        g = f"{np.mean(agg['g']):.3f}" if agg["g"] else "-"
        print(
            f"{off:>12.1f} {100 * loss:>6.0f} | {_fmt(same):>14} | "
            f"{pr(agg['lost']):>27} | {pr(agg['lost_sites']):>27} | "
            f"{pr(agg['late']):>27} | {g:>15} | "
            f"{ok}/{len(a.seeds)}"
        )


if __name__ == "__main__":
    main()
