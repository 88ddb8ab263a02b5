"""`python -m sitl` (also `survey sitl`): the simulator's entry.

python -m sitl field --preset cloud1 [--seed N] [--points N] [--format ply] -o DIR
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from sitl.field import PRESETS, make_field
from sitl.field_cloud import sample_cloud
from sitl.field_io import write_field


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="sitl", description="The simulated world of the survey system."
    )
    sub = p.add_subparsers(dest="command", required=True)
    f = sub.add_parser(
        "field", help="a simulated maize plot as a point cloud, with its truth"
    )
    f.add_argument("--preset", default="cloud1", choices=sorted(PRESETS))
    f.add_argument("--seed", type=int, default=0)
    f.add_argument(
        "--points", type=int, help="number of points (default: the preset's)"
    )
    f.add_argument(
        "--format",
        default="ply",
        choices=["ply", "las", "laz", "npy", "pcd", "xyz", "csv", "txt"],
    )
    f.add_argument("-o", "--out", required=True, metavar="DIR")
    args = p.parse_args(argv)
    spec = PRESETS[args.preset].with_(seed=args.seed)
    if args.points is not None:
        if args.points < 1000:
            print("sitl: error: --points must be at least 1000", file=sys.stderr)
            return 2
        spec = spec.with_(n_points=args.points)
    fld = make_field(spec)
    sc = sample_cloud(fld)
    paths = write_field(Path(args.out), fld, sc, args.format)
    n_groups = sum(1 for t in sc.truth if t["double_of"] < 0)
    print(
        f"{spec.name} seed {spec.seed}: {len(sc.xyz):,} points, {len(sc.truth)} plants "
        f"({len(sc.truth) - n_groups} doubles) in {spec.n_rows} rows"
    )
    for k, v in paths.items():
        print(f"  {k}: {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
