"""`survey merge`: several clouds of one plot registered into one. Parser, command."""

from __future__ import annotations


def add_parser(sub) -> None:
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

    mg.set_defaults(run=cmd_merge)


def cmd_merge(args, user_error) -> int:
    import numpy as np

    from processing.cloud_io import read_cloud, write_cloud
    from processing.merge import merge

    clouds = [read_cloud(p) for p in args.clouds]
    if args.voxel is not None:
        voxel = args.voxel
        if not voxel > 0:
            raise user_error(f"--voxel must be positive, got {voxel}")
    else:  # 1/100 of the first cloud's horizontal extent
        voxel = float(np.ptp(clouds[0].xyz[:, :2], axis=0).max()) / 100
    merged, regs = merge(clouds, voxel)
    write_cloud(args.out, merged)
    for r in regs[1:]:
        print(
            f"{r.source}: fitness {r.fitness:.3f}, inlier RMSE {r.rmse:.4g} (cloud units)"
        )
    print(f"merged {len(merged):,} points: {args.out}")
    return 0
