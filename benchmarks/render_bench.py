"""Render time per frame of the simulated camera, both renderers in one run: the
rasteriser (OpenGL on the CPU, Mesa's llvmpipe) beside the ray caster (open3d),
at 640x360, 1280x720 and 1920x1080, shadows on and off, from poses around the
example plot's orbit; and how long building and uploading the world takes.

    python -m benchmarks.render_bench [--frames 6] [--plot PLOT.geojson]
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time
from pathlib import Path

from mission.plot import read_plot
from sitl.camera import Intrinsics, Look, Pose, rasteriser, render
from sitl.world import World

EXAMPLE = Path(__file__).resolve().parents[1] / "flightplans" / "example_plot.geojson"


def _median_s(world, intr, poses, look, renderer) -> float:
    render(world, intr, poses[0], look, renderer=renderer)  # warm: compile, upload
    times = []
    for p in poses:
        t0 = time.perf_counter()
        render(world, intr, p, look, renderer=renderer)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=6)
    ap.add_argument("--plot", default=str(EXAMPLE))
    args = ap.parse_args()
    t0 = time.perf_counter()
    world = World(read_plot(args.plot), seed=0)
    t_world = time.perf_counter() - t0
    t0 = time.perf_counter()
    _ = world.scene
    t_scene = time.perf_counter() - t0
    t0 = time.perf_counter()
    gl = rasteriser(world)
    t_gl = time.perf_counter() - t0
    print(
        f"world: {len(world.field.plants)} plants, {gl.n_triangles:,} triangles, "
        f"built in {t_world:.2f} s; ray-casting scene {t_scene:.2f} s; "
        f"GL upload {t_gl:.2f} s; {os.cpu_count()} CPUs; {gl.ctx.info['GL_RENDERER']}"
    )
    poses = []
    for k in range(args.frames):
        a = 2 * math.pi * k / args.frames
        pos = (15.7 * math.sin(a), 15.7 * math.cos(a), 16.9)
        yaw = math.degrees(math.atan2(-pos[0], -pos[1])) % 360
        poses.append(Pose(pos, yaw, -45.0, yaw_rate_dps=18.0))
    print(
        "| frame | shadows | raster s/frame | raster frames/s | raycast s/frame "
        "| raycast frames/s | raster / raycast speed |"
    )
    print("|---|---|---|---|---|---|---|")
    for w, h in ((640, 360), (1280, 720), (1920, 1080)):
        for shadows in (True, False):
            intr, look = Intrinsics(w, h), Look(shadows=shadows)
            r = _median_s(world, intr, poses, look, "raster")
            c = _median_s(world, intr, poses, look, "raycast")
            print(
                f"| {w}x{h} | {'on' if shadows else 'off'} | {r:.3f} | {1 / r:.1f} "
                f"| {c:.3f} | {1 / c:.2f} | {c / r:.1f}x |"
            )


if __name__ == "__main__":
    main()
