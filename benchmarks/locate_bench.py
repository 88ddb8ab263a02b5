"""Speed and memory of the whole `survey locate` command at 1, 2, 4.34 and 8.7 M points.

Each size runs `survey locate` as a fresh process on a generated Cloud 2-like PLY and
reports wall time, the per-stage timings from summary.json and the peak resident
memory of the process (ru_maxrss of the child).

    python benchmarks/locate_bench.py [--sizes 1e6 2e6 4.34e6 8.7e6]
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from sitl.field import PRESETS, make_field
from sitl.field_cloud import sample_cloud
from sitl.field_io import write_field


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=float, nargs="+", default=[1e6, 2e6, 4.34e6, 8.7e6])
    ap.add_argument("--preset", default="cloud2")
    args = ap.parse_args()
    print(f"{'points':>10} {'wall s':>7} {'peak MB':>8}  stages (s)")
    base = None
    for n in args.sizes:
        with tempfile.TemporaryDirectory() as tmp:
            fld = make_field(PRESETS[args.preset].with_(n_points=int(n)))
            paths = write_field(Path(tmp), fld, sample_cloud(fld))
            before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
            t0 = time.perf_counter()
            proc = subprocess.run(
                [
                    sys.executable,
                    "-m",
                    "mission.cli",
                    "locate",
                    str(paths["cloud"]),
                    "--plot",
                    str(paths["plot"]),
                    "-o",
                    str(Path(tmp) / "map"),
                ],
                capture_output=True,
                text=True,
            )
            wall = time.perf_counter() - t0
            peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
            if proc.returncode != 0:
                print(f"{int(n):>10} failed: {proc.stderr.strip()}")
                continue
            s = json.loads((Path(tmp) / "map" / "summary.json").read_text())
            stages = " ".join(f"{k}={v:.2f}" for k, v in s["timings_s"].items())
            rate = wall / n * 1e6
            base = base or rate
            note = "" if peak > before else " (peak below an earlier run's)"
            print(
                f"{s['stats']['points']:>10,} {wall:7.2f} {peak / 1024:8.0f}  {stages}  [{rate:.2f} s per M points, "
                f"{rate / base:.2f}x the smallest]{note}",
                flush=True,
            )


if __name__ == "__main__":
    main()
