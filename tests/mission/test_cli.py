"""`survey locate`, `survey evaluate` and `survey sitl field` as a user runs them."""

import json
import subprocess
import sys

import numpy as np
import pytest


def survey(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "mission.cli", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=cwd,
    )


@pytest.fixture(scope="module")
def located(tmp_path_factory):
    """A generated field (f/) and the plant map `survey locate` made of it (map/)."""
    d = tmp_path_factory.mktemp("cli")
    r = survey("sitl", "field", "--preset", "tof", "--points", "300000", "-o", d / "f")
    assert r.returncode == 0, r.stderr
    r = survey(
        "locate",
        d / "f" / "cloud.ply",
        "--plot",
        d / "f" / "plot.geojson",
        "-o",
        d / "map",
    )
    assert r.returncode == 0, r.stderr
    return d, r.stdout


def test_field_locate_evaluate_end_to_end(located):
    """Generate a field, locate its plants from the plot file, score them."""
    d, stdout = located
    assert "plants in 5 rows" in stdout
    r = survey(
        "evaluate", d / "map" / "plants.csv", "--truth", d / "f" / "truth.csv", "--json"
    )
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert (
        s["found"] >= 0.95 and s["precision"] >= 0.9 and s["stem_error_mean_cm"] < 1.5
    )


def test_evaluate_geojson_against_truth_csv_with_lat_lon(located, tmp_path):
    """plants.geojson is scored in metres after projecting both to a local frame."""
    d, _ = located
    from processing.georef import enu_to_wgs84

    t = np.genfromtxt(d / "f" / "truth.csv", delimiter=",", names=True)
    ll = enu_to_wgs84(
        np.column_stack([t["x"], t["y"], t["z"]]), (38.9412, -92.3190, 240.0)
    )
    feats = [
        {
            "type": "Feature",
            "geometry": {"type": "Point", "coordinates": [b, a]},
            "properties": {
                "plant_id": int(i),
                "double_of": int(d),
                "height_m": float(h),
            },
        }
        for (a, b), i, d, h in zip(
            ll[:, :2], t["plant_id"], t["double_of"], t["height_m"]
        )
    ]
    (tmp_path / "truth.geojson").write_text(
        json.dumps({"type": "FeatureCollection", "features": feats})
    )
    r = survey(
        "evaluate",
        d / "map" / "plants.geojson",
        "--truth",
        tmp_path / "truth.geojson",
        "--json",
    )
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["stem_error_mean_cm"] < 1.5


@pytest.mark.parametrize(
    "args,message",
    [
        (
            [
                "locate",
                "{d}/nope.ply",
                "--row-spacing",
                "0.76",
                "--seed-spacing",
                "0.18",
            ],
            "nope.ply: no such file",
        ),
        (
            [
                "locate",
                "{d}/empty.ply",
                "--row-spacing",
                "0.76",
                "--seed-spacing",
                "0.18",
            ],
            "empty.ply: the file is empty",
        ),
        (
            [
                "locate",
                "{d}/words.csv",
                "--row-spacing",
                "0.76",
                "--seed-spacing",
                "0.18",
            ],
            "words.csv",
        ),
        (
            [
                "locate",
                "{d}/few.xyz",
                "--row-spacing",
                "0.76",
                "--seed-spacing",
                "0.18",
            ],
            "only 3 points",
        ),
        (
            [
                "locate",
                "{d}/nan.xyz",
                "--row-spacing",
                "0.76",
                "--seed-spacing",
                "0.18",
            ],
            "NaN/inf",
        ),
        (
            ["locate", "{d}/few.xyz", "--row-spacing", "-1", "--seed-spacing", "0.18"],
            "--row-spacing must be a positive",
        ),
        (
            ["locate", "{d}/few.xyz", "--row-spacing", "0.76", "--seed-spacing", "0"],
            "--seed-spacing must be a positive",
        ),
        (
            [
                "locate",
                "{d}/few.xyz",
                "--row-spacing",
                "0.76",
                "--seed-spacing",
                "0.18",
                "--units",
                "yd",
            ],
            "--units",
        ),
        (["locate", "{d}/few.xyz"], "--plot PLOT.geojson or --row-spacing"),
        (
            [
                "locate",
                "{d}/soil.npy",
                "--row-spacing",
                "0.76",
                "--seed-spacing",
                "0.18",
                "--method",
                "magic",
            ],
            "--method",
        ),
        (
            [
                "locate",
                "{d}/soil.npy",
                "--row-spacing",
                "0.76",
                "--seed-spacing",
                "0.18",
            ],
            "bare ground|no crop rows",
        ),
        (
            ["evaluate", "{d}/nope.csv", "--truth", "{d}/nope.csv", "--gate", "0.09"],
            "nope.csv: no such file",
        ),
    ],
)
def test_user_errors_exit_2_with_one_line_and_no_map(tmp_path, args, message):
    d = tmp_path
    (d / "empty.ply").write_bytes(b"")
    (d / "words.csv").write_text("x,y,z\n1,2,three\n")
    (d / "few.xyz").write_text("1 2 3\n4 5 6\n7 8 9\n")
    (d / "nan.xyz").write_text("1 2 3\nnan 5 6\n7 8 9\n")
    rng = np.random.default_rng(0)
    np.save(
        d / "soil.npy",
        np.column_stack(
            [
                rng.uniform(0, 4, 30000),
                rng.uniform(0, 4, 30000),
                rng.normal(0, 0.003, 30000),
            ]
        ),
    )
    r = (
        survey(*[a.format(d=d) for a in args], "-o", d / "out")
        if args[0] == "locate"
        else survey(*[a.format(d=d) for a in args])
    )
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr
    import re

    assert re.search(message, lines[0]), lines[0]
    assert not (d / "out" / "plants.csv").exists()
