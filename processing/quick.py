"""`survey process --quick`: will the video do, before the long run? Usable key
frames, how much of the orbit they cover, and a sparse registration of a subset."""

from __future__ import annotations

import json
import shutil
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from processing import frames as frames_mod
from processing.atomic import write_text
from processing.errors import ProcessingError
from processing.reconstruct import reconstruct
from processing.stages import read_track
from processing.survey_params import Lens
from processing.video import probe


@dataclass(frozen=True)
class QuickVerdict:
    ok: bool
    reasons: tuple[str, ...]
    frames_in_video: int
    key_frames: int
    coverage_deg: float
    subset: int
    subset_registered: int
    seconds: float

    def as_dict(self) -> dict:
        return asdict(self)


def quick(
    video: str | Path,
    flight_log: str | Path,
    out_dir: str | Path,
    lens: Lens,
    spacing_deg: float = 3.0,
    subset: int = 24,
    progress=None,
) -> QuickVerdict:
    """Will the video do? Usable key frames, how much of the orbit they cover, and
    a sparse registration of ``subset`` of them spread round the orbit."""
    t0 = time.perf_counter()
    video, out = Path(video), Path(out_dir)
    progress = progress or (lambda *a: None)
    info = probe(video)
    track = read_track(flight_log)
    tmp = out / "quick"
    if tmp.exists():
        shutil.rmtree(tmp)
    progress("frames", -1, 0, "")
    keys = frames_mod.select(
        video,
        track,
        tmp,
        spacing_deg=spacing_deg,
        progress=lambda k, n: progress("frames", k - 1, n, ""),
    )
    yaw = np.array([k.yaw for k in keys])  # the log's heading at each key frame
    turned = np.degrees(np.unwrap(np.radians(yaw[np.isfinite(yaw)])))
    coverage = float(np.ptp(turned)) if len(turned) > 1 else 0.0
    reasons = []
    need = 0.8 * 360.0 / spacing_deg
    if len(keys) < need:
        reasons.append(
            f"{len(keys)} usable key frames, {need:.0f} expected (blur or exposure)"
        )
    if coverage < 330.0:
        reasons.append(f"the frames cover {coverage:.0f}° of the orbit, not all 360°")
    pick = [
        keys[i]
        for i in np.linspace(0, len(keys) - 1, min(subset, len(keys)))
        .round()
        .astype(int)
    ]
    pick = list({k.image: k for k in pick}.values())
    registered = 0
    if len(pick) >= 3:
        progress("reconstruct", -1, len(pick), "a subset")
        try:
            m = reconstruct(
                tmp / "frames",
                [k.image for k in pick],
                lens.intrinsics(info.width_px, info.height_px),
                tmp / "sfm",
                overlap=4,
                loop=3,
                min_fraction=0.0,
            )
            registered = len(m.registered)
        except ProcessingError as e:
            reasons.append(f"the sparse check failed: {e}")
    if registered < 0.8 * len(pick):
        reasons.append(
            f"{registered} of {len(pick)} frames of the sparse check registered"
        )
    v = QuickVerdict(
        not reasons,
        tuple(reasons),
        info.frames,
        len(keys),
        round(coverage, 1),
        len(pick),
        registered,
        round(time.perf_counter() - t0, 1),
    )
    write_text(out / "quick.json", json.dumps(v.as_dict(), indent=2) + "\n")
    shutil.rmtree(tmp, ignore_errors=True)
    return v
