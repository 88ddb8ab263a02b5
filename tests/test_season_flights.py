"""The season end to end: the simulator grows the example plot (sitl.season) and
`survey plot --process` flies it on two dates, 14 days apart, through MAVSDK; the
two maps become the plot's season with `survey season`: the second map registered
onto the first, the plants grown, and scored against the SD cards' truth (the same
plant ids on both dates).

The camera films 1280x720 to keep the two flights within CI's time (about 6.5
minutes each here): at that size a map finds about 60 % of the plants at 80 %
precision (1080p, the end-to-end test's, 95 %), so the floors here are for following
the plants the two maps share, not for the maps. At 960x540 a V3 plot's map found 4
plants of 90, a V8 plot's 28 %."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PLOT = ROOT / "flightplans" / "stand_count_plot.geojson"
# V7 and V8, 0.55 and 0.8 m (at 1.1 m, 52 days, the leaves close the 76 cm rows and
# the map refuses: "no crop rows found", the map's open problem on closed canopies)
DATES = ((38, "2026-06-08"), (45, "2026-06-15"))


@pytest.mark.slow
def test_two_flights_of_one_plot_make_its_season(sitl_vehicle, tmp_path):
    maps, truths = [], []
    for dap, date in DATES:
        sd = tmp_path / f"sd{dap}"
        v = sitl_vehicle(
            "--plot",
            str(PLOT),
            "--sd-card",
            str(sd),
            "--frame-size",
            "1280x720",
            "--days-after-planting",
            str(dap),
        )
        out = tmp_path / f"survey{dap}"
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
                # 1280x720 over this plot: 2.5 cm stalks span 1.7 px, under the 2
                # a map needs (survey plan says so); this test is the season's
                # plumbing, its recall is what unresolved stalks give
                "--allow-unresolved",
                "--sd-card",
                str(sd),
                "-o",
                str(out),
            ],
            capture_output=True,
            text=True,
            timeout=1500,
        )
        assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
        v.stop()
        maps.append(f"{out}@{date}")
        truths.append(sd / "truth" / "truth.csv")
    season = tmp_path / "season"
    p = subprocess.run(
        [sys.executable, "-m", "mission", "season", *maps, "-o", str(season)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 0, p.stderr
    s = json.loads((season / "season.json").read_text())
    print(json.dumps({k: s[k] for k in ("registration", "stand", "growth")}))
    reg = s["registration"][1]
    # the second flight's map is put onto the first: most of its plants match one
    assert reg["matched"] >= 0.5 * reg["plants"]
    h = s["growth"]["height_mean_m"]
    assert h["2026-06-08"] < h["2026-06-15"]  # the plants grew
    # the two SD cards' truth name the same plants: the season's ids follow them
    from processing.season_eval import score

    dated = [(Path(m.split("@")[0]) / "plants.csv", t) for m, t in zip(maps, truths)]
    sc = score(season, dated, 0.18, offset_search_m=2.5)  # each flight's GPS error
    print(json.dumps(sc))
    assert sc["pairs"] >= 20  # true plants both maps found
    # a plant the first map missed is no late emerger unless that map's cloud shows
    # its place empty: these clouds cannot tell (their plants and gaps do not part),
    # and before, every plant the first map missed was reported late (12, none true)
    assert sc["late"]["reported"] <= sc["late"]["true"] + 3
    # how many of them keep one season id is printed, not held to a floor: on these
    # maps (about 60 % of the plants, each at its top) it was 74 % in one run and 6 %
    # in the next, where the second map was registered a seed spacing along the rows
    # off; since the plants' heights take part in the registration, 85 % and 86 %
