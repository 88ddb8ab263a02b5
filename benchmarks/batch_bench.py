"""`survey batch` on a LocalCluster: the same surveys on 1 worker and on 2.

Makes ``--clouds`` simulated cloud surveys (cloud1 family, ``--points`` each) and
``--videos`` video surveys (sitl.orbit_video: one lap of the stand-count plot at
960x540, its flight log), then runs each set through processing.batch (the stages of
`survey batch`) into a fresh farm folder on 1 worker and on 2, and prints the wall
time, the speed-up ratio of the two runs and the peak resident memory of each worker
process (its own and its children's: the reconstruction and picture workers).

    python benchmarks/batch_bench.py [--clouds 8] [--videos 4] [--points 1000000]
                                     [--figure docs/farm.png]

``--figure`` keeps the farm picture of the clouds' 2-worker run (the README's).
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from dataclasses import replace
from pathlib import Path


def _peak_rss_mb() -> float:
    import resource

    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    kids = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return max(own, kids) / 1024.0


def make_clouds(root: Path, n: int, points: int) -> Path:
    import json

    from sitl.field import PRESETS, make_field
    from sitl.field_cloud import sample_cloud
    from sitl.field_io import DEFAULT_HOME, write_field

    jobs = root / "clouds"
    for i in range(n):
        fld = make_field(PRESETS["cloud1"].with_(seed=100 + i, n_points=points))
        east, north = 8.0 * (i % 4), 8.0 * (i // 4)  # a farm's plots, 4 abreast
        home = (
            DEFAULT_HOME[0] + north / 111_320.0,
            DEFAULT_HOME[1] + east / (111_320.0 * 0.778),  # cos(38.9°)
            DEFAULT_HOME[2],
        )
        write_field(jobs / f"plot-{i}", fld, sample_cloud(fld), home=home)
        plot = jobs / f"plot-{i}" / "plot.geojson"
        g = json.loads(plot.read_text())
        g["properties"]["name"] = f"plot {i + 1}"
        plot.write_text(json.dumps(g))
    return jobs


def make_videos(root: Path, n: int) -> Path:
    import json

    from mission.plot import read_plot
    from sitl.orbit_video import OrbitVideo, make

    plot_path = Path(__file__).resolve().parents[1] / "flightplans"
    plot = read_plot(plot_path / "stand_count_plot.geojson")
    jobs = root / "videos"
    for i in range(n):
        tmp = root / f"v{i}"
        o = OrbitVideo(frame_size=(960, 540), seconds=12.0, seed=i)
        files = make(plot, tmp, o)
        d = jobs / f"video-{i}"
        d.mkdir(parents=True)
        for k in ("flight_log", "plot"):
            shutil.copy(files[k], d)
        shutil.copy(Path(files["flight_log"]).parent / "camera.json", d)
        g = json.loads((d / "plot.geojson").read_text())  # a plot of its own
        g["properties"]["name"] = f"video-plot-{i}"
        (d / "plot.geojson").write_text(json.dumps(g))
        media = d / "sd" / "DCIM" / "100MEDIA"
        media.mkdir(parents=True)
        shutil.copy(files["video"], media)
    return jobs


def run(jobs_dir: Path, farm: Path, workers: int) -> dict:
    from mission.batch_jobs import read_jobs
    from processing.batch import ClusterOptions, open_client, run_batch

    jobs, bad = read_jobs(jobs_dir, farm)
    assert not bad, bad
    # 960x540 videos: their stalks are under 2 px (timings, not a map's accuracy)
    jobs = [replace(j, allow_unresolved=True) for j in jobs]
    with open_client(ClusterOptions(workers=workers)) as client:
        client.run(lambda: None)  # the workers are up: time the surveys only
        t0 = time.perf_counter()
        outcomes = run_batch(client, jobs, farm, retries=0)
        wall = time.perf_counter() - t0
        peaks = sorted(client.run(_peak_rss_mb).values())
    failed = [o for o in outcomes if o.status != "done"]
    from processing.farm import write_farm

    write_farm(farm, outcomes)
    return {"wall_s": wall, "peaks_mb": peaks, "failed": failed, "n": len(outcomes)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clouds", type=int, default=8)
    ap.add_argument("--videos", type=int, default=4)
    ap.add_argument("--points", type=int, default=1_000_000)
    ap.add_argument("--figure", type=Path, help="keep the clouds' farm.png here")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        t0 = time.perf_counter()
        sets = []
        if a.clouds:
            sets.append(
                (
                    f"{a.clouds} clouds of {a.points:,} points",
                    make_clouds(root, a.clouds, a.points),
                )
            )
        if a.videos:
            sets.append(
                (
                    f"{a.videos} videos (960x540, 120 frames)",
                    make_videos(root, a.videos),
                )
            )
        print(f"surveys made in {time.perf_counter() - t0:.0f} s")
        print(
            f"{'surveys':<36} {'workers':>7} {'wall s':>8} {'ratio':>6}  peak MB per worker"
        )
        for label, jobs in sets:
            base = None
            for w in (1, 2):
                r = run(jobs, root / f"farm-{jobs.name}-{w}", w)
                base = base or r["wall_s"]
                peaks = ", ".join(f"{p:,.0f}" for p in r["peaks_mb"])
                note = f"  ({len(r['failed'])} failed)" if r["failed"] else ""
                print(
                    f"{label:<36} {w:>7} {r['wall_s']:>8.1f} "
                    f"{base / r['wall_s']:>6.2f}  {peaks}{note}"
                )
                if a.figure and w == 2 and jobs.name == "clouds":
                    a.figure.parent.mkdir(parents=True, exist_ok=True)
                    shutil.copy(root / "farm-clouds-2" / "farm.png", a.figure)


if __name__ == "__main__":
    main()
