"""Time per stage of `survey process` on 100 frames at 1280x720, beside COLMAP's own
command-line defaults on the same frames (Debian's `colmap` package, when present).

    python -m benchmarks.process_bench [--frames 100] [--size 1280x720] [--keep DIR]

The survey is an ideal orbit of flightplans/stand_count_plot.geojson filmed by the
simulated camera (sitl.orbit_video): 100 video frames round the orbit, every one a
key frame. Our run is `processing.pipeline.process` (frames, the pycolmap worker,
georegistration, the CPU dense step, locate); COLMAP's is `feature_extractor`,
`exhaustive_matcher` and `mapper` with their defaults (CPU: this machine has no
CUDA, so COLMAP's own dense step, patch_match_stereo, cannot run). Printed: seconds
per stage, frames registered by each, and the ratio of the sparse stages' times.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PLOT = ROOT / "flightplans" / "stand_count_plot.geojson"


def colmap_cli(images: Path, work: Path) -> dict | None:
    exe = shutil.which("colmap")
    if exe is None:
        return None
    db, sparse = work / "database.db", work / "sparse"
    sparse.mkdir(parents=True, exist_ok=True)
    t = {}
    steps = {
        "features": [
            exe,
            "feature_extractor",
            "--database_path",
            str(db),
            "--image_path",
            str(images),
            "--SiftExtraction.use_gpu",
            "0",
        ],
        "matching": [
            exe,
            "exhaustive_matcher",
            "--database_path",
            str(db),
            "--SiftMatching.use_gpu",
            "0",
        ],
        "mapping": [
            exe,
            "mapper",
            "--database_path",
            str(db),
            "--image_path",
            str(images),
            "--output_path",
            str(sparse),
        ],
    }
    for name, cmd in steps.items():
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True)
        t[name] = round(time.perf_counter() - t0, 1)
    import pycolmap

    best = 0
    for d in sparse.iterdir():
        best = max(best, pycolmap.Reconstruction(str(d)).num_reg_images())
    return {"timings_s": t, "registered": best}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=100)
    ap.add_argument("--size", default="1280x720")
    ap.add_argument("--keep", help="work here and keep the files")
    a = ap.parse_args()
    w, h = (int(v) for v in a.size.split("x"))
    from mission.camera import CAMERAS
    from mission.cli_process import plot_info
    from mission.plot import read_plot
    from processing import pipeline
    from processing.survey_params import Lens, ProcessSettings
    from sitl.orbit_video import OrbitVideo, make

    work = Path(a.keep) if a.keep else Path(tempfile.mkdtemp(prefix="process_bench."))
    plot = read_plot(PLOT)
    t0 = time.perf_counter()
    files = make(
        plot,
        work / "survey",
        OrbitVideo(
            frame_size=(w, h), fps=10.0, seconds=a.frames / 10.0, gps_noise_m=0.3
        ),
    )
    t_render = time.perf_counter() - t0
    cam = CAMERAS["sitl"]
    lens = Lens(cam.sensor_w_mm, cam.sensor_h_mm, cam.focal_mm)
    # 3.6 degrees between video frames: with 3-degree bins every frame is a key frame
    # timings at every size, the ones that do not resolve the stalks too
    settings = ProcessSettings(spacing_deg=3.0, method="density", allow_unresolved=True)
    t0 = time.perf_counter()
    data = pipeline.process(
        files["video"],
        files["flight_log"],
        plot_info(plot),
        work / "out",
        lens,
        settings,
    )
    total = time.perf_counter() - t0
    s = data["survey"]
    m = json.loads((work / "out" / "manifest.json").read_text())["stages"]
    ours_sparse = m["reconstruct"]["result"]["timings_s"]
    print(
        f"survey: {s['key_frames']} key frames at {w}x{h} (rendered in {t_render:.0f} s)"
    )
    print(f"{'stage':<14}{'ours s':>10}")
    for k, v in s["this_run_s"].items():
        print(f"{k:<14}{v:>10.1f}")
    print(
        f"{'total':<14}{total:>10.1f}   ({total / 60:.1f} min; target 5 min at 1080p)"
    )
    print("reconstruct: " + ", ".join(f"{k} {v:.1f} s" for k, v in ours_sparse.items()))
    print(
        f"registered: {s['registered']} of {s['key_frames']}; "
        f"dense points {s['dense_points']:,}; plants {data['plants']}"
    )
    cm = colmap_cli(work / "out" / "frames", work / "colmap")
    if cm is None:
        print("COLMAP CLI: not installed (apt-get install colmap) - no comparison")
        return
    print(f"\n{'sparse stage':<14}{'ours s':>10}{'colmap s':>10}{'ratio':>8}")
    for k in ("features", "matching", "mapping"):
        o, c = ours_sparse.get(k, float("nan")), cm["timings_s"][k]
        print(f"{k:<14}{o:>10.1f}{c:>10.1f}{c / o:>8.2f}")
    o_sum, c_sum = sum(ours_sparse.values()), sum(cm["timings_s"].values())
    print(f"{'sum':<14}{o_sum:>10.1f}{c_sum:>10.1f}{c_sum / o_sum:>8.2f}")
    print(
        f"registered: ours {s['registered']}, COLMAP CLI {cm['registered']} "
        f"of {s['key_frames']}"
    )
    print(
        "COLMAP CLI dense (patch_match_stereo): needs CUDA, not run; ours (CPU "
        f"stereo + fusion): {s['this_run_s'].get('dense', 0):.0f} s"
    )
    if not a.keep:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
