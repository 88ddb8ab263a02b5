"""Video in: real MP4 files written here by OpenCV; bad files refused by name."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from processing.errors import VideoError
from processing.video import exposure, frames, probe, sharpness


def _video(path, n=20, fps=10.0, size=(96, 64)):
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, size)
    rng = np.random.default_rng(0)
    for k in range(n):
        img = (rng.random((size[1], size[0], 3)) * 255).astype(np.uint8)
        cv2.putText(
            img, str(k), (5, 40), cv2.FONT_HERSHEY_SIMPLEX, 1, (255, 255, 255), 2
        )
        w.write(img)
    w.release()
    return path


def test_probe_and_frames_of_a_real_mp4(tmp_path):
    v = _video(tmp_path / "a.mp4")
    info = probe(v)
    assert (info.frames, info.fps, info.width_px, info.height_px) == (20, 10.0, 96, 64)
    assert info.codec in ("mp4v", "FMP4") and info.duration_s == pytest.approx(2.0)
    got = list(frames(v, step=5))
    assert [(k, t) for k, t, _ in got] == [(0, 0.0), (5, 0.5), (10, 1.0), (15, 1.5)]
    assert got[0][2].shape == (64, 96, 3)


def test_sharpness_falls_with_blur_and_exposure_sees_clipping(tmp_path):
    img = next(frames(_video(tmp_path / "b.mp4")))[2]
    assert sharpness(cv2.GaussianBlur(img, (9, 9), 3)) < 0.2 * sharpness(img)
    dark = np.zeros_like(img)
    assert exposure(dark) == (0.0, 1.0)
    mean, clipped = exposure(img)
    assert 0.3 < mean < 0.7 and clipped < 0.2


@pytest.mark.parametrize(
    "make, words",
    [
        (lambda p: p, "no such file"),
        (lambda p: (p.write_bytes(b""), p)[1], "empty file"),
        (lambda p: (p.write_text("not a video at all\n" * 100), p)[1], "not a video"),
    ],
)
def test_bad_files_are_named(tmp_path, make, words):
    with pytest.raises(VideoError, match=words) as e:
        probe(make(tmp_path / "x.mp4"))
    assert "x.mp4" in str(e.value)


def test_a_truncated_video_is_refused(tmp_path):
    """Cut in half, as a pulled SD card leaves it: refused, named."""
    v = _video(tmp_path / "c.mp4", n=60)
    data = v.read_bytes()
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(VideoError, match="cut.mp4"):
        probe(cut)
