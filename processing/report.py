"""report.png: the plant map over the canopy's top view, and the height histogram."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from processing.atomic import atomic_path
from processing.plants import PlantMap


def _warm_up() -> None:
    """In the painter process: end with the survey's process, skip the interpreter's
    teardown at the end, and import the plotting library ahead of time."""
    from processing.lifetime import exit_with_parent, skip_teardown_at_exit

    exit_with_parent()
    skip_teardown_at_exit()
    import matplotlib.backends.backend_agg  # noqa: F401
    import matplotlib.figure  # noqa: F401


class Painter:
    """A worker process for the picture, so drawing overlaps the computing.

    with Painter() as painter: future = painter.paint(path, pm, title); future.result()
    """

    def __enter__(self) -> Painter:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        ctx = multiprocessing.get_context("spawn")  # no fork of a threaded process
        self._pool = ProcessPoolExecutor(1, mp_context=ctx, initializer=_warm_up)
        self._pool.submit(int)  # start it now, not at the first paint
        return self

    def paint(self, path: Path, pm: PlantMap, title: str = ""):
        from dataclasses import replace

        light = replace(pm, labels=None, profile=None)  # what the picture needs
        return self._pool.submit(write_report, Path(path), light, title)

    def paint_profile(self, path: Path, pm: PlantMap):
        from dataclasses import replace

        return self._pool.submit(write_profile, Path(path), replace(pm, labels=None))

    def __exit__(self, *exc) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


class InlinePainter(Painter):
    """The same pictures drawn in this process: where no child process may start
    (a daemonic worker process, as dask's are by default)."""

    def __enter__(self) -> InlinePainter:
        from concurrent.futures import ThreadPoolExecutor

        self._pool = ThreadPoolExecutor(
            1
        )  # matplotlib's Agg canvas, off the main thread
        return self


def painter() -> Painter:
    """A Painter process where this process may start one, else an InlinePainter."""
    import multiprocessing

    return InlinePainter() if multiprocessing.current_process().daemon else Painter()


def write_report(path: Path, pm: PlantMap, title: str = "") -> Path:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    xy = pm.frame.to_aligned(
        np.array([[p.x, p.y, p.z] for p in pm.plants]).reshape(-1, 3)
    )
    heights = np.array([p.height_m for p in pm.plants])
    fig = Figure(figsize=(13, 6.5))
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.05, 0.09, 0.52, 0.83), anchor="E")  # fixed layout: fast
    cax = fig.add_axes((0.585, 0.2, 0.012, 0.6))
    hx = fig.add_axes((0.69, 0.09, 0.29, 0.83))
    x0, x1, y0, y1 = pm.canopy_extent
    canopy = pm.canopy * 100 if pm.canopy is not None else np.zeros((2, 2))
    if len(heights):  # the plants' tops, not floating outliers, set the scale
        vmax = float(np.max(heights)) * 110
    else:
        vmax = (
            float(np.nanpercentile(canopy, 99.5)) if np.isfinite(canopy).any() else 1.0
        )
    im = ax.imshow(
        canopy,
        origin="lower",
        extent=(x0, x1, y0, y1),
        cmap="viridis",
        interpolation="nearest",
        vmin=0,
        vmax=vmax,
    )
    fig.colorbar(im, cax=cax, label="canopy height over soil (cm)")
    for r in pm.rows:
        ax.axhline(r.offset_m, color="white", lw=0.6, ls="--", alpha=0.7)
        ax.text(
            x0 + 0.02,
            r.offset_m + 0.1,
            f"row {r.row}: {r.plants} plants",
            color="white",
            fontsize=8,
            ha="left",
            bbox={"facecolor": "black", "alpha": 0.4, "lw": 0},
        )
    dbl = np.array([p.probable_double for p in pm.plants], bool)
    if len(xy):
        ax.scatter(
            xy[~dbl, 0],
            xy[~dbl, 1],
            s=28,
            facecolors="none",
            edgecolors="red",
            lw=1.2,
            label="plant",
        )
        ax.scatter(
            xy[dbl, 0],
            xy[dbl, 1],
            s=60,
            marker="D",
            facecolors="none",
            edgecolors="orange",
            lw=1.4,
            label="probable double",
        )
    ax.set_xlabel("along the rows (m)")
    ax.set_ylabel("across the rows (m)")
    ax.set_title(title or f"{len(pm.plants)} plants in {len(pm.rows)} rows")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_aspect("equal")
    if len(heights):
        hx.hist(
            heights * 100,
            bins=min(30, max(5, len(heights) // 4)),
            color="seagreen",
            edgecolor="black",
        )
        hx.axvline(
            np.mean(heights) * 100,
            color="k",
            ls="--",
            label=f"mean {np.mean(heights) * 100:.1f} cm",
        )
        hx.legend(fontsize=8)
    hx.set_xlabel("plant height (cm)")
    hx.set_ylabel("plants")
    hx.set_title("height distribution")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    return Path(path)


def write_profile(path: Path, pm: PlantMap) -> Path:
    """height_profile.png: each row's profile (tallest plant over the soil mesh
    along the row) with the located plants on it."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    prof = pm.profile
    n = max(len(pm.rows), 1)
    fig = Figure(figsize=(12, 1.6 * n + 0.8))
    FigureCanvasAgg(fig)
    axes = fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0]
    al = pm.frame.to_aligned(
        np.array([[p.x, p.y, p.z] for p in pm.plants]).reshape(-1, 3)
    )
    rows = np.array([p.row for p in pm.plants])
    hs = np.array([p.height_m for p in pm.plants])
    for r, ax in enumerate(axes):
        sel = prof.row == r
        ax.fill_between(
            prof.x_m[sel],
            0,
            np.nan_to_num(prof.height_m[sel]) * 100,
            color="#4caf50",
            alpha=0.6,
            lw=0,
        )
        mine = rows == r
        ax.plot(al[mine, 0], hs[mine] * 100, "v", color="#1b5e20", ms=4)
        ax.set_ylabel(f"row {r}\ncm", fontsize=8)
        ax.set_ylim(0, max(float(np.nanmax(prof.height_m, initial=0.1)) * 110, 1))
    axes[-1].set_xlabel("along the row (m)")
    axes[0].set_title(
        "height profile: tallest plant over the soil mesh; ▼ located plants"
    )
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=90, format="png")
    return path
