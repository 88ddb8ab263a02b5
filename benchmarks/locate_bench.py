"""Speed and memory of the whole `survey locate` command at 1, 2, 4.34 and 8.7 M points.

Each size runs `survey locate` as a fresh process (imports, reading, every stage, the
report) on a generated Cloud 2-like PLY, ``--repeat`` times. It prints the median wall
time, the per-stage timings of the last run (summary.json) and the peak resident
memory (ru_maxrss of the children: sizes run smallest first, so each is a new peak).

    python benchmarks/locate_bench.py [--sizes 1e6 2e6 4.34e6 8.7e6] [--repeat 3]
        [--family SEED:SENSING ...]

With ``--family``, the clouds are fields of the family (`sitl/field_family.py`, e.g.
``1000:sfm``) drawn at each size instead of the preset.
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

import numpy as np

from sitl.field import PRESETS, make_field
from sitl.field_cloud import sample_cloud
from sitl.field_family import family_spec
from sitl.field_io import write_field


def run_size(n: int, preset: str, repeat: int, family: str | None = None) -> str:
    if family:
        seed, sensing = family.split(":")
        spec = family_spec(int(seed), sensing, n).with_(n_points=n)
    else:
        spec = PRESETS[preset].with_(n_points=n)
    with tempfile.TemporaryDirectory() as tmp:
        fld = make_field(spec)
        paths = write_field(Path(tmp), fld, sample_cloud(fld))
        cmd = [
            sys.executable,
            "-m",
            "mission.cli",
            "locate",
            str(paths["cloud"]),
            "--plot",
            str(paths["plot"]),
            "-o",
            str(Path(tmp) / "map"),
        ]
        walls = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            proc = subprocess.run(cmd, capture_output=True, text=True)
            walls.append(time.perf_counter() - t0)
            if proc.returncode != 0:
                return f"{n:>10,} failed: {proc.stderr.strip()}"
        peak_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
        s = json.loads((Path(tmp) / "map" / "summary.json").read_text())
    wall = float(np.median(walls))
    stages = " ".join(f"{k}={v:.2f}" for k, v in s["timings_s"].items())
    runs = ", ".join(f"{w:.2f}" for w in walls)
    return (
        f"{s['stats']['points']:>10,} {wall:7.2f} {peak_mb:8.0f}  {stages}  "
        f"[{wall / s['stats']['points'] * 1e6:.2f} s per M points; runs {runs}]"
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=float, nargs="+", default=[1e6, 2e6, 4.34e6, 8.7e6])
    ap.add_argument("--preset", default="cloud2")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--family", nargs="+", metavar="SEED:SENSING")
    args = ap.parse_args()
    print(f"{'points':>10} {'wall s':>7} {'peak MB':>8}  stages (s)")
    for field in args.family or [None]:
        if field:
            print(f"family field {field}")
        for n in sorted(args.sizes):
            print(run_size(int(n), args.preset, args.repeat, field), flush=True)


if __name__ == "__main__":
    main()
