"""The camera's clock against the autopilot's, estimated rather than assumed.

A frame's vehicle time is the logged video start plus its video time plus an unknown
offset (the camera's start latency). For each candidate offset the frames' logged
positions are compared with the reconstruction's camera centres through the best
similarity transform (Umeyama's closed form); the offset that fits best wins,
refined by a parabola through its neighbours. On a circle flown with the nose on the
centre an offset is indistinguishable from a turn of the whole orbit, so the
estimate needs the video to hold some other motion (the mission films the straight
lead-in for this); ``observable`` says whether the fit had a clear minimum (0.3 s
either side of it, clearly worse).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


def umeyama(
    src: np.ndarray, dst: np.ndarray
) -> tuple[float, np.ndarray, np.ndarray, float]:
    """(scale, rotation, translation, rms) with dst ~ s R src + t."""
    mu_s, mu_d = src.mean(0), dst.mean(0)
    a, b = src - mu_s, dst - mu_d
    cov = b.T @ a / len(src)
    u, d, vt = np.linalg.svd(cov)
    sign = np.eye(3)
    if np.linalg.det(u) * np.linalg.det(vt) < 0:
        sign[2, 2] = -1
    r = u @ sign @ vt
    var = (a**2).sum() / len(src)
    s = float(np.trace(np.diag(d) @ sign) / var)
    t = mu_d - s * r @ mu_s
    res = dst - (s * (r @ src.T).T + t)
    return s, r, t, float(np.sqrt((res**2).sum(1).mean()))


@dataclass(frozen=True)
class OffsetEstimate:
    offset_s: float
    rms_m: float  # of the best fit
    observable: bool  # the fit's minimum stands out from its worst
    curve: tuple[tuple[float, float], ...]  # (offset, rms) tried


def estimate_offset(
    centres: np.ndarray,
    nominal_times_s: np.ndarray,
    positions_at: Callable[[np.ndarray], np.ndarray],
    search_s: tuple[float, float] = (-1.0, 1.5),
    step_s: float = 0.02,
) -> OffsetEstimate:
    """``centres`` (N, 3) in any frame; ``nominal_times_s`` the frames' vehicle times
    without the offset; ``positions_at(t)`` the logged positions (N, 3), metres."""
    centres = np.asarray(centres, float)
    t = np.asarray(nominal_times_s, float)
    grid = np.arange(search_s[0], search_s[1] + 1e-9, step_s)
    rms = []
    for d in grid:
        p = positions_at(t + d)
        ok = np.isfinite(p).all(1)
        rms.append(umeyama(centres[ok], p[ok])[3] if ok.sum() >= 4 else np.inf)
    rms = np.array(rms)
    i = int(np.argmin(rms))
    best = float(grid[i])
    if 0 < i < len(grid) - 1 and np.isfinite(rms[i - 1 : i + 2]).all():
        y0, y1, y2 = rms[i - 1 : i + 2]
        den = y0 - 2 * y1 + y2
        if den > 0:
            best += 0.5 * step_s * (y0 - y2) / den
    # a clear minimum: 0.3 s either side of it the fit is clearly worse
    near = [
        j
        for j in (i - round(0.3 / step_s), i + round(0.3 / step_s))
        if 0 <= j < len(grid)
    ]
    observable = bool(near) and all(rms[j] > 1.5 * rms[i] + 0.02 for j in near)
    return OffsetEstimate(
        best, float(rms[i]), observable, tuple(zip(grid.tolist(), rms.tolist()))
    )
