"""The whole product on the simulator: `survey plot --process` flies the orbit over
a simulated early-season plot through MAVSDK, the simulated camera films it onto the
SD card, the video becomes the plant map, and `survey evaluate` scores the map
against the SD card's truth after removing the GPS's common offset.

What it prints is what the README reports; what it asserts is the issue's targets
(the GPS's own offset aside: see below). The camera films 1920x1080: at 1280x720
the plants' tops are too few pixels (85 % found in one flight)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PLOT = ROOT / "flightplans" / "stand_count_plot.geojson"


@pytest.mark.slow
def test_survey_plot_process_then_evaluate(sitl_vehicle, tmp_path, request):
    sd = tmp_path / "sd"
    v = sitl_vehicle(
        "--plot",
        str(PLOT),
        "--sd-card",
        str(sd),
        "--frame-size",
        "1920x1080",
        "--fps",
        "10",
    )
    out = tmp_path / "survey"
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "mission",
            "plot",
            str(PLOT),
            "--connect",
            v.url,
            "--process",
            "--sd-card",
            str(sd),
            "-o",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=3000,
    )
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    s = json.loads((out / "summary.json").read_text())["survey"]
    print(
        json.dumps(
            {
                k: s[k]
                for k in (
                    "key_frames",
                    "registered",
                    "georegistration",
                    "scale_check",
                    "timings_s",
                )
            },
            indent=1,
        )
    )
    assert s["registered_fraction"] >= 0.95  # measured 111/111 in two flights
    e = subprocess.run(
        [
            sys.executable,
            "-m",
            "mission",
            "evaluate",
            str(out / "plants.geojson"),
            "--truth",
            str(sd / "truth" / "truth.geojson"),
            "--remove-offset",
            "2.5",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert e.returncode == 0, e.stderr
    sc = json.loads(e.stdout)
    print(json.dumps(sc, indent=1))
    # kept for the README's figures: .pytest_cache/v/end_to_end/last
    cache = getattr(request.config, "cache", None)  # None under -p no:cacheprovider
    if cache is not None:
        cache.set("end_to_end/last", {"survey": s, "scores": sc})
    # the simulator's GPS wanders 0.6 m per axis: its common error is under 1.5 m in
    # about 96 % of flights (measured 1.39 and 1.07 m here); 2 m keeps the test from
    # failing on the GPS alone while still catching an offset processing adds
    assert sum(v * v for v in sc["common_offset_m"]) ** 0.5 <= 2.0
    # the targets; measured at 1920x1080 in two flights (seeds 0 and 1):
    # found 97.8 %, 97.8 %; precision 94.8 %, 93.8 %; stem error 3.35, 3.19 cm
    assert sc["found"] >= 0.92 and sc["precision"] >= 0.90
    assert sc["stem_error_mean_cm"] <= 5.0
