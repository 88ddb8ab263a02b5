"""Video to map over the plot family: fly, film, process and score held-out plots.

For each seed, the simulator (`survey sitl --family SEED`, the camera at the frame
size the plan needs) flies `survey plot --process` over real UDP through MAVSDK,
and `survey evaluate --remove-offset` scores the map against the simulator's truth.
Per flight it prints the plot (stage, rows, size, light), the stalk's planned width
in pixels, the exit status and its one-line reason, frames registered, the GPS's
common offset, found, precision, stem error, height MAE, the self-check's warnings
and the seconds per stage; then the median and the worst flight of those that gave
a map, and how many gave none.

    python -m benchmarks.e2e_bench [--seeds 2000 2012] [--json OUT.json]

Seeds 2000-2099 are held out (sitl/plot_family.py): no rule is tuned on them.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from tests.conftest import free_udp_port


def _fly(seed: int, work: Path) -> dict:
    sd, out = work / f"sd{seed}", work / f"survey{seed}"
    port = free_udp_port()
    sim_log = open(work / f"sitl{seed}.log", "w")
    sim = subprocess.Popen(
        [sys.executable, "-m", "sitl", "--mavlink", f"udpout:127.0.0.1:{port}"]
        + ["--speedup", "10", "--family", str(seed), "--sd-card", str(sd)]
        + ["--duration", "3000"],
        stdout=sim_log,
        stderr=subprocess.STDOUT,
    )
    plot = sd / "truth" / "plot.geojson"
    t0 = time.monotonic()
    while not plot.is_file() and time.monotonic() - t0 < 60:
        time.sleep(0.2)
    row: dict = {"seed": seed}
    try:
        t0 = time.perf_counter()
        p = subprocess.run(
            [sys.executable, "-m", "mission", "plot", str(plot)]
            + ["--connect", f"udpin://127.0.0.1:{port}", "--process"]
            + ["--sd-card", str(sd), "-o", str(out)],
            capture_output=True,
            text=True,
            timeout=3600,
        )
        row["wall_s"] = round(time.perf_counter() - t0, 1)
    finally:
        sim.terminate()
        sim.wait(30)
        sim_log.close()
    props = json.loads(plot.read_text())["properties"]
    sim_text = (work / f"sitl{seed}.log").read_text()
    row["plot"] = props["name"]
    row["rows"] = props["rows"]
    row["row_spacing_m"] = props["row_spacing_m"]
    row["camera"] = next(
        (ln.split("camera: ")[1] for ln in sim_text.splitlines() if "camera: " in ln),
        "",
    )
    row["exit"] = p.returncode
    err = [ln for ln in p.stderr.strip().splitlines() if ln.startswith("survey: ")]
    row["reason"] = err[-1] if err else ""
    summary = out / "summary.json"
    if p.returncode != 0 or not summary.is_file():
        return row
    data = json.loads(summary.read_text())
    s = data["survey"]
    row["registered"] = f"{s['registered']}/{s['key_frames']}"
    row["stalk_px"] = s.get("stalk_px")
    row["timings_s"] = s.get("timings_s", {})
    row["warnings"] = data.get("self_check", {}).get("warnings", [])
    e = subprocess.run(
        [sys.executable, "-m", "mission", "evaluate", str(out / "plants.geojson")]
        + ["--truth", str(sd / "truth" / "truth.geojson")]
        + ["--remove-offset", "2.5", "--json"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    if e.returncode == 0:
        sc = json.loads(e.stdout)
        row["found"] = sc["found"]
        row["precision"] = sc["precision"]
        row["stem_error_cm"] = sc["stem_error_mean_cm"]
        row["height_mae_cm"] = sc.get("height_mae_cm")
        row["offset_m"] = round(sum(v * v for v in sc["common_offset_m"]) ** 0.5, 2)
    return row


def _pct(v) -> str:
    return "" if v is None else f"{100 * v:.1f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs=2, default=(2000, 2012))
    ap.add_argument("--json", metavar="OUT.json")
    ap.add_argument("--keep", metavar="DIR", help="keep the flights' files here")
    a = ap.parse_args()
    work = Path(a.keep or tempfile.mkdtemp(prefix="e2e_bench_"))
    work.mkdir(parents=True, exist_ok=True)
    rows = []
    for seed in range(*a.seeds):
        r = _fly(seed, work)
        rows.append(r)
        print(json.dumps(r), flush=True)
    print()
    print(
        "| seed | plot | camera | exit | registered | offset m | found % | "
        "precision % | stem cm | height MAE cm | s | reason or warnings |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        note = r.get("reason") or "; ".join(r.get("warnings", []))
        print(
            f"| {r['seed']} | {r['plot']} ({r['rows']} rows, {r['row_spacing_m']} m) "
            f"| {r['camera'].split(',')[0]} | {r['exit']} | {r.get('registered', '')} "
            f"| {r.get('offset_m', '')} | {_pct(r.get('found'))} "
            f"| {_pct(r.get('precision'))} | {r.get('stem_error_cm', '')} "
            f"| {r.get('height_mae_cm', '')} | {r.get('wall_s', '')} | {note[:160]} |"
        )
    mapped = [r for r in rows if "found" in r]
    print(f"\n{len(mapped)} of {len(rows)} flights gave a map")
    if mapped:
        for k in ("found", "precision"):
            vals = [r[k] for r in mapped]
            print(
                f"{k}: median {100 * statistics.median(vals):.1f} %, worst "
                f"{100 * min(vals):.1f} %"
            )
        for k in ("stem_error_cm", "height_mae_cm", "offset_m"):
            vals = [r[k] for r in mapped if r.get(k) is not None]
            if vals:
                print(
                    f"{k}: median {statistics.median(vals):.2f}, worst {max(vals):.2f}"
                )
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
    main()
