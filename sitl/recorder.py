"""The camera's recorder: renders frames from recorded poses in a worker process
and writes them into an MP4 on the simulated SD card, finalized (renamed into
place) when recording stops, as a real camera closes its file.

Why behind, in a worker: rendering a frame takes 0.05-0.15 s on this CPU (0.7-2.7 s
with the ray caster) while the simulation runs at 10x real time, so rendering in the loop would either slow the
vehicle's clock or drop frames. The camera instead records each frame's pose at
its own instant in vehicle time; the worker renders them in order, however far
behind, so the video matches the flight log exactly and vehicle time never drifts.
"""

from __future__ import annotations

import csv
import multiprocessing as mp
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class FrameJob:
    index: int
    vehicle_time_s: float
    position_enu_m: tuple[float, float, float]
    yaw_deg: float
    pitch_deg: float
    roll_deg: float
    yaw_rate_dps: float


def _worker(
    plot_path: str,
    seed: int,
    width: int,
    height: int,
    k1: float,
    shadows: bool,
    days_after_planting: float | None,
    renderer: str,
    day,
    jobs: mp.Queue,
    done: mp.Queue,
) -> None:
    import cv2

    from processing.lifetime import exit_with_parent

    exit_with_parent()  # a flight killed mid-orbit leaves no renderer

    from mission.plot import read_plot
    from sitl.camera import Intrinsics, Pose, look_of, render
    from sitl.world import World

    world = World(read_plot(plot_path), seed, days_after_planting, day)
    intr = Intrinsics(width, height, k1=k1)
    look = look_of(world, shadows)
    rng = np.random.default_rng(seed + 55)
    writer, tmp, final, poses, count = None, None, None, None, 0
    while True:
        msg = jobs.get()
        kind = msg[0]
        if kind == "open":
            _, final, fps = msg
            final = Path(final)
            tmp = final.with_name("." + final.stem + ".part" + final.suffix)
            writer = cv2.VideoWriter(
                str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), fps, (width, height)
            )
            poses, count = [], 0
        elif kind == "frame" and writer is not None:
            job: FrameJob = msg[1]
            pose = Pose(
                job.position_enu_m,
                job.yaw_deg,
                job.pitch_deg,
                job.roll_deg,
                job.yaw_rate_dps,
                job.vehicle_time_s,
            )
            writer.write(render(world, intr, pose, look, rng, renderer))
            poses.append(job)
            count += 1
        elif kind == "close" and writer is not None:
            writer.release()
            os.replace(tmp, final)
            _write_poses(final.with_suffix(".poses.csv"), poses)
            done.put((str(final), count))
            writer = None
        elif kind == "quit":
            if writer is not None:  # stopped without a stop: close what there is
                writer.release()
                os.replace(tmp, final)
                _write_poses(final.with_suffix(".poses.csv"), poses)
                done.put((str(final), count))
            return


POSE_COLUMNS = (
    "index",
    "vehicle_time_s",
    "e_m",
    "n_m",
    "u_m",
    "yaw_deg",
    "pitch_deg",
    "roll_deg",
)


def _write_poses(path: Path, poses: list[FrameJob]) -> None:
    """The simulator's truth of each frame's instant and camera pose, in
    `truth/` on the SD card (not what a camera writes): ENU metres about the plot
    centre, the optical axis's yaw and pitch."""
    truth = path.parent.parent.parent / "truth" / path.name
    truth.parent.mkdir(parents=True, exist_ok=True)
    with open(truth, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(POSE_COLUMNS)
        for p in poses:
            w.writerow(
                (
                    p.index,
                    f"{p.vehicle_time_s:.4f}",
                    *(f"{v:.4f}" for v in p.position_enu_m),
                    f"{p.yaw_deg:.3f}",
                    f"{p.pitch_deg:.3f}",
                    f"{p.roll_deg:.3f}",
                )
            )


class Recorder:
    """The worker's front: open a file, add frames, close it; all return at once."""

    def __init__(
        self,
        plot_path: Path,
        seed: int,
        width: int,
        height: int,
        k1: float = 0.0,
        shadows: bool = True,
        days_after_planting: float | None = None,
        renderer: str = "raster",
        day=None,
    ):
        ctx = mp.get_context("spawn")
        self._jobs, self._done = ctx.Queue(), ctx.Queue()
        self._proc = ctx.Process(
            target=_worker,
            args=(
                str(plot_path),
                seed,
                width,
                height,
                k1,
                shadows,
                days_after_planting,
                renderer,
                day,
                self._jobs,
                self._done,
            ),
            daemon=True,
        )
        self._proc.start()
        self.finished: list[tuple[str, int]] = []

    def open(self, path: Path, fps: float) -> None:
        self._jobs.put(("open", str(path), fps))

    def frame(self, job: FrameJob) -> None:
        self._jobs.put(("frame", job))

    def close_file(self) -> None:
        self._jobs.put(("close",))

    def poll(self) -> list[tuple[str, int]]:
        new = []
        while not self._done.empty():
            new.append(self._done.get())
        self.finished += new
        return new

    def shutdown(self, timeout_s: float | None = None) -> None:
        """Finish every frame asked for, then stop the worker."""
        self._jobs.put(("quit",))
        self._proc.join(timeout_s)
        self.poll()
