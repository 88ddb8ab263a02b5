"""Video in (the first stage of `survey process`): what a file holds, its frames
with their video times, and the measures key-frame choice needs (sharpness by the
variance of the Laplacian, exposure by mean luma and clipping). OpenCV decodes
MP4/MOV with H.264, HEVC or mp4v.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from processing.errors import VideoError


@dataclass(frozen=True)
class VideoInfo:
    path: Path
    frames: int
    fps: float
    width_px: int
    height_px: int
    codec: str

    @property
    def duration_s(self) -> float:
        return self.frames / self.fps


def _open(path: Path):
    import cv2

    if not path.exists():
        raise VideoError(f"{path}: no such file")
    if path.stat().st_size == 0:
        raise VideoError(f"{path}: empty file")
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise VideoError(f"{path}: not a video OpenCV can read")
    return cap


def probe(path: str | Path) -> VideoInfo:
    """The video's frames, rate and size; VideoError when it will not do (checked
    by decoding its first and last frames, so a truncated file is caught here)."""
    import cv2

    path = Path(path)
    cap = _open(path)
    try:
        n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
        fps = float(cap.get(cv2.CAP_PROP_FPS))
        w, h = (
            int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)),
            int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)),
        )
        fourcc = int(cap.get(cv2.CAP_PROP_FOURCC))
        codec = "".join(chr((fourcc >> (8 * i)) & 0xFF) for i in range(4)).strip("\0")
        if n <= 0 or not fps > 0 or w <= 0 or h <= 0:
            raise VideoError(
                f"{path}: no video stream (frames {n}, {fps:g} fps, {w}x{h})"
            )
        ok, _ = cap.read()
        if not ok:
            raise VideoError(f"{path}: the first frame does not decode")
        cap.set(cv2.CAP_PROP_POS_FRAMES, n - 1)
        ok, _ = cap.read()
        if not ok:
            raise VideoError(
                f"{path}: truncated: the last of {n} frames does not decode"
            )
        return VideoInfo(path, n, fps, w, h, codec)
    finally:
        cap.release()


def frames(path: str | Path, step: int = 1) -> Iterator[tuple[int, float, np.ndarray]]:
    """(index, video time s, BGR image) for every ``step``-th frame, in order."""
    path = Path(path)
    info = probe(path)
    cap = _open(path)
    try:
        k = 0
        while True:
            ok = cap.grab()
            if not ok:
                break
            if k % step == 0:
                ok, img = cap.retrieve()
                if not ok:
                    raise VideoError(f"{path}: frame {k} does not decode")
                yield k, k / info.fps, img
            k += 1
    finally:
        cap.release()


def sharpness(img: np.ndarray) -> float:
    """Variance of the Laplacian of the grey image: falls with blur and defocus."""
    import cv2

    grey = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY) if img.ndim == 3 else img
    return float(cv2.Laplacian(grey, cv2.CV_64F).var())


def exposure(img: np.ndarray) -> tuple[float, float]:
    """(mean luma 0..1, fraction of pixels clipped dark or bright)."""
    import cv2

    grey = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY) if img.ndim == 3 else img
    clipped = float(np.mean((grey <= 3) | (grey >= 252)))
    return float(grey.mean() / 255.0), clipped
