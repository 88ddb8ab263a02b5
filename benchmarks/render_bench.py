"""Render time per frame of the simulated camera (CPU, open3d raycasting) at
640x360, 1280x720 and 1920x1080, from poses around the example plot's orbit, with
and without shadows; and how long building the world takes.

    python benchmarks/render_bench.py [--frames 6]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from pathlib import Path

from mission.plot import read_plot
from sitl.camera import Intrinsics, Look, Pose, render
from sitl.world import World

EXAMPLE = Path(__file__).resolve().parents[1] / "flightplans" / "example_plot.geojson"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=6)
    args = ap.parse_args()
    t0 = time.perf_counter()
    world = World(read_plot(EXAMPLE), seed=0)
    _ = world.scene
    tris = sum(len(m.triangles) for m in world.meshes)
    print(
        f"world: {len(world.field.plants)} plants, {tris:,} triangles, built in "
        f"{time.perf_counter() - t0:.2f} s"
    )
    poses = []
    for k in range(args.frames):
        a = 2 * math.pi * k / args.frames
        pos = (15.7 * math.sin(a), 15.7 * math.cos(a), 16.9)
        yaw = math.degrees(math.atan2(-pos[0], -pos[1])) % 360
        poses.append(Pose(pos, yaw, -45.0, yaw_rate_dps=18.0))
    print("| frame | shadows | s per frame (median) | frames/s |")
    print("|---|---|---|---|")
    for w, h in ((640, 360), (1280, 720), (1920, 1080)):
        for shadows in (True, False):
            intr, look = Intrinsics(w, h), Look(shadows=shadows)
            render(world, intr, poses[0], look)  # warm
            times = []
            for p in poses:
                t0 = time.perf_counter()
                render(world, intr, p, look)
                times.append(time.perf_counter() - t0)
            med = statistics.median(times)
            print(
                f"| {w}x{h} | {'on' if shadows else 'off'} | {med:.3f} | {1 / med:.1f} |"
            )


if __name__ == "__main__":
    main()
