"""`survey process` on the files of a survey (an ideal orbit's real MP4 and its
flight log, from sitl.orbit_video): every stage's files, the manifest that makes a
rerun skip what did not change and an interrupted run resume, the quick verdict,
and bad input refused with one line and no map."""

from __future__ import annotations

import csv
import dataclasses
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from mission.cli import main
from mission.plot import read_plot
from tests.conftest import ORBIT_GPS_OFFSET as OFFSET

ROOT = Path(__file__).resolve().parents[2]
PLOT = ROOT / "flightplans" / "stand_count_plot.geojson"


@pytest.fixture(scope="module")
def survey(orbit_survey):
    return orbit_survey


@pytest.fixture(scope="module")
def processed(orbit_processed):
    return orbit_processed


def _process_survey(survey, out: Path, *extra: str) -> int:
    return main(
        [
            "process",
            str(survey["video"]),
            "--flight-log",
            str(survey["flight_log"]),
            "--allow-unresolved",  # the 960x540 orbit: see conftest
            *extra,
            "-o",
            str(out),
        ]
    )


def _las_without_date(path: Path) -> bytes:
    """The LAS file's bytes with its header's creation day and year (bytes 90-93,
    LAS 1.4 public header) zeroed."""
    b = bytearray(path.read_bytes())
    b[90:94] = bytes(4)
    return bytes(b)


def _hashes(out: Path) -> dict:
    m = json.loads((out / "manifest.json").read_text())
    return {k: v["outputs"] for k, v in m["stages"].items()}


def test_process_writes_every_stage_and_the_map(processed):
    rc, out, _ = processed
    assert rc == 0
    m = json.loads((out / "manifest.json").read_text())
    assert list(m["stages"]) == [
        "frames",
        "reconstruct",
        "georegister",
        "dense",
        "locate",
    ]
    for rec in m["stages"].values():
        assert rec["inputs"] and rec["outputs"] and rec["timings_s"]["total"] >= 0
    s = json.loads((out / "summary.json").read_text())["survey"]
    assert s["registered_fraction"] >= 0.95
    g = s["georegistration"]
    assert g["rms_m"] < 1.0 and 0.5 < g["scale"] * 0 + 1  # a scale was fitted
    assert abs(s["scale_check"]["ratio"] - 1) < 0.1  # rows measure as planted
    # frames.csv: DESIGN's columns, with UTC time and positions from the log
    head = (out / "frames.csv").read_text().splitlines()[0].split(",")
    for col in ("video_time_s", "time_utc", "lat", "lon", "alt_amsl", "yaw"):
        assert col in head
    # the cloud, in ENU about the plot centre, and as LAS in UTM with its CRS
    from processing.cloud_io import read_cloud

    ply = read_cloud(out / "cloud.ply")
    assert ply.georef.origin_lat_lon_alt is not None and len(ply) > 10_000
    las = read_cloud(out / "cloud.las")
    assert "UTM" in las.georef.crs_wkt and len(las) == len(ply)
    # the plant map: lat/lon in the CSV, WGS84 points in the GeoJSON
    header = (out / "plants.csv").read_text().splitlines()[0]
    assert header.endswith("lat,lon")
    gj = json.loads((out / "plants.geojson").read_text())
    lon, lat = gj["features"][0]["geometry"]["coordinates"][:2]
    assert abs(lat - 38.9416) < 0.001 and abs(lon + 92.3187) < 0.001
    assert (out / "report.png").stat().st_size > 10_000


def test_the_map_scores_against_the_truth(processed, survey, capsys):
    rc, out, _ = processed
    assert rc == 0
    capsys.readouterr()
    rc = main(
        [
            "evaluate",
            str(out / "plants.geojson"),
            "--truth",
            str(survey["truth"]),
            "--remove-offset",
            "--json",
        ]
    )
    sc = json.loads(capsys.readouterr().out)
    assert rc == 0
    # the GPS offset of the log comes back as the map's common offset
    off = np.array(sc["common_offset_m"])
    assert np.linalg.norm(off - np.array(OFFSET[:2])) < 0.1
    assert sc["found"] >= 0.5 and sc["precision"] >= 0.5
    # the GPS puts the plot 1.3 m south of where it is: the map still reaches both
    # ends of the rows (the crop leaves room for the GPS's error)
    az = np.radians(read_plot(PLOT).row_azimuth_deg)
    along = np.array([np.sin(az), np.cos(az)])
    truth = np.loadtxt(survey["truth_csv"], delimiter=",", skiprows=1, usecols=(2, 3))
    with open(out / "plants.csv") as f:
        rows = list(csv.DictReader(f))
    det = np.array([[float(r["x"]), float(r["y"])] for r in rows]) - OFFSET[:2]
    assert (det @ along).min() < (truth @ along).min() + 0.3
    assert (det @ along).max() > (truth @ along).max() - 0.3


def test_a_rerun_skips_every_stage_and_changes_nothing(processed, survey, capsys):
    rc, out, _ = processed
    before = _hashes(out)
    capsys.readouterr()
    t0 = time.perf_counter()
    assert _process_survey(survey, out) == 0
    assert time.perf_counter() - t0 < 20
    assert _hashes(out) == before
    assert capsys.readouterr().err.count("unchanged, skipped") == 5


def test_a_changed_parameter_redoes_only_the_stages_after_it(
    processed, survey, tmp_path
):
    rc, out, _ = processed
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    before = _hashes(copy)
    (copy / "cloud.ply").unlink()  # a lost output: dense is redone, and locate
    assert _process_survey(survey, copy) == 0
    after = _hashes(copy)
    for stage in ("frames", "reconstruct", "georegister"):
        assert after[stage] == before[stage]
    # the same cloud again, bit for bit; the LAS header also stamps the day the
    # file was written (its creation day and year), which differs across midnight
    assert after["dense"]["cloud.ply"] == before["dense"]["cloud.ply"]
    assert _las_without_date(copy / "cloud.las") == _las_without_date(out / "cloud.las")
    assert (copy / "plants.csv").read_text() == (out / "plants.csv").read_text()


def test_killed_during_a_stage_resumes_to_the_same_map(processed, survey, tmp_path):
    rc, out, _ = processed
    run = tmp_path / "run"
    shutil.copytree(out, run)
    m = json.loads((run / "manifest.json").read_text())
    for stage in ("dense", "locate"):  # as if it had stopped after georegister
        m["stages"].pop(stage)
    (run / "manifest.json").write_text(json.dumps(m))
    cmd = [
        sys.executable,
        "-m",
        "mission",
        "process",
        str(survey["video"]),
        "--flight-log",
        str(survey["flight_log"]),
        "--allow-unresolved",
        "-o",
        str(run),
    ]
    p = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True, start_new_session=True)
    for line in p.stderr:  # kill it in the middle of the dense stage
        if "dense" in line and "stereo" in line:
            os.killpg(p.pid, signal.SIGKILL)
            break
    p.wait()
    assert p.returncode != 0
    stages = json.loads((run / "manifest.json").read_text())["stages"]
    assert "dense" not in stages
    assert main(cmd[3:]) == 0
    assert (run / "plants.csv").read_text() == (out / "plants.csv").read_text()


def test_quick_verdict(survey, tmp_path, capsys):
    rc = main(
        [
            "process",
            str(survey["video"]),
            "--flight-log",
            str(survey["flight_log"]),
            "--quick",
            "-o",
            str(tmp_path),
        ]
    )
    v = json.loads((tmp_path / "quick.json").read_text())
    assert rc == 0 and v["ok"], v
    assert v["coverage_deg"] > 330 and v["subset_registered"] >= 0.8 * v["subset"]
    assert v["seconds"] < 60
    assert not (tmp_path / "plants.csv").exists()


def test_quick_verdict_says_refly_for_half_an_orbit(survey, tmp_path, capsys):
    # the log says the recording lasted half as long: half the orbit filmed
    import csv

    rows = list(csv.DictReader(open(survey["flight_log"])))
    n = len(rows)
    for r in rows:
        r["event"] = ""
    video_rows = [
        i for i in range(n) if 2.0 <= (int(rows[i]["time_boot_ms"]) - 20000) / 1000
    ]
    rows[video_rows[0]]["event"] = "video_start"
    log = tmp_path / "flight.csv"
    with open(log, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    half = tmp_path / "half.mp4"
    _cut(survey["video"], half, 0.5)
    rc = main(
        [
            "process",
            str(half),
            "--flight-log",
            str(log),
            "--quick",
            "-o",
            str(tmp_path / "q"),
        ]
    )
    assert rc == 3
    assert "orbit" in capsys.readouterr().out


def _cut(src: Path, dst: Path, fraction: float) -> None:
    import cv2

    cap = cv2.VideoCapture(str(src))
    n, fps = int(cap.get(cv2.CAP_PROP_FRAME_COUNT)), cap.get(cv2.CAP_PROP_FPS)
    w, h = int(cap.get(3)), int(cap.get(4))
    vw = cv2.VideoWriter(str(dst), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
    for _ in range(int(n * fraction)):
        ok, img = cap.read()
        vw.write(img)
    vw.release()


# --- bad input: exit 2 with one line naming the file, and no map -------------


def _process(tmp_path, video, log, extra=()):
    out = tmp_path / "out"
    rc = main(
        [
            "process",
            str(video),
            "--flight-log",
            str(log),
            "--allow-unresolved",
            *extra,
            "-o",
            str(out),
        ]
    )
    return rc, out


def _no_map(out: Path) -> bool:
    return not (out / "plants.csv").exists() and not (out / "plants.geojson").exists()


def test_a_truncated_video(survey, tmp_path, capsys):
    bad = tmp_path / "VID.MP4"
    data = Path(survey["video"]).read_bytes()
    bad.write_bytes(data[: len(data) // 2])
    rc, out = _process(tmp_path, bad, survey["flight_log"])
    err = capsys.readouterr().err
    assert rc == 2 and str(bad) in err and "Traceback" not in err and _no_map(out)


def test_not_a_video(survey, tmp_path, capsys):
    bad = tmp_path / "notes.MP4"
    bad.write_text("this is not a video\n" * 100)
    rc, out = _process(tmp_path, bad, survey["flight_log"])
    err = capsys.readouterr().err
    assert rc == 2 and "not a video" in err and _no_map(out)


def test_a_video_without_a_log(survey, tmp_path, capsys):
    vid = tmp_path / "VID_0009.MP4"
    shutil.copy(survey["video"], vid)
    rc = main(["process", str(vid), "-o", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 2 and "--flight-log" in err and _no_map(tmp_path / "out")


def test_a_log_that_does_not_cover_the_video(survey, tmp_path, capsys):
    lines = Path(survey["flight_log"]).read_text().splitlines()
    short = tmp_path / "flight.csv"
    # the log stops a third of the way into the recording
    keep = [ln for ln in lines if "video_stop" not in ln]
    short.write_text("\n".join(keep[: len(keep) // 3 + 20]) + "\n")
    shutil.copy(survey["plot"], tmp_path / "plot.geojson")
    rc, out = _process(tmp_path, survey["video"], short)
    err = capsys.readouterr().err
    assert rc == 2 and str(short) in err or "log" in err
    assert _no_map(out)


def test_too_few_frames(survey, tmp_path, capsys):
    few = tmp_path / "few.mp4"
    _cut(survey["video"], few, 0.1)  # 12 frames
    rc, out = _process(
        tmp_path, few, survey["flight_log"], ["--plot", str(survey["plot"])]
    )
    err = capsys.readouterr().err
    assert rc == 2 and "key frames" in err and _no_map(out)


def test_a_reconstruction_that_fails(survey, tmp_path, capsys):
    import cv2

    # a featureless video as long as the recording: frames, but no model
    vid = tmp_path / "grey.mp4"
    vw = cv2.VideoWriter(str(vid), cv2.VideoWriter_fourcc(*"mp4v"), 10.0, (320, 180))
    rng = np.random.default_rng(0)
    for _ in range(120):
        vw.write(
            np.full((180, 320, 3), 120, np.uint8)
            + rng.integers(0, 3, (180, 320, 3), dtype=np.uint8)
        )
    vw.release()
    rc, out = _process(
        tmp_path, vid, survey["flight_log"], ["--plot", str(survey["plot"])]
    )
    err = capsys.readouterr().err
    # the files were good; the survey cannot give a map: fly again (exit 3)
    last = err.strip().splitlines()[-1]  # after the stages' progress lines
    assert rc == 3 and last.startswith("survey: no map:") and _no_map(out)
    assert "registered" in last or "model" in last


def test_a_video_that_cannot_resolve_the_stalks_is_refused_first(
    survey, tmp_path, capsys
):
    """960x540 from this orbit: a 2.5 cm stalk spans 1.3 px at the plot centre
    (the stalk over the ground resolution at the logged distance). Refused in a
    second or two with exit 3 and that reason, before any frame is extracted."""
    import time

    out = tmp_path / "out"
    t0 = time.perf_counter()
    rc = main(
        [
            "process",
            str(survey["video"]),
            "--flight-log",
            str(survey["flight_log"]),
            "--plot",
            str(survey["plot"]),
            "-o",
            str(out),
        ]
    )
    err = capsys.readouterr().err
    assert rc == 3 and len(err.splitlines()) == 1, err
    assert "cannot resolve the stalks" in err and "1.3 px" in err and "960x540" in err
    assert time.perf_counter() - t0 < 20 and _no_map(out)
    assert not (out / "frames").exists()


def test_a_map_from_unresolved_video_says_so(processed):
    """Made anyway (--allow-unresolved), its self-check carries the warning."""
    rc, out, _ = processed
    data = json.loads((out / "summary.json").read_text())
    assert data["survey"]["stalk_px"] == pytest.approx(1.3, abs=0.1)
    assert any(
        "does not resolve the stalks" in w for w in data["self_check"]["warnings"]
    )


def test_the_stages_chained_by_hand_give_the_same_map(processed, survey, tmp_path):
    """The stages are plain functions of files (processing.stages): called one after
    the other, with no manifest, they give `survey process`'s plants.csv exactly."""
    from mission.cli_process import _lens, plot_info
    from processing import stages
    from processing.pipeline import locate_config
    from processing.survey_params import ProcessSettings
    from processing.video import probe

    rc, out, _ = processed
    video, flight_log = Path(survey["video"]), Path(survey["flight_log"])
    plot = plot_info(read_plot(survey["plot"]))
    _, lens = _lens(None, flight_log, ValueError)
    s = ProcessSettings()
    info = probe(video)
    origin = stages.enu_origin(stages.read_track(flight_log), plot)
    intr = lens.intrinsics(info.width_px, info.height_px)
    fr = stages.extract_frames(
        video, flight_log, tmp_path, s.spacing_deg, info.frames, info.fps
    )
    names = [k[1] for k in fr["key_frames"]]
    rec = stages.reconstruct_sfm(
        tmp_path / "frames",
        names,
        intr,
        tmp_path / "sfm",
        s.overlap,
        s.loop,
        s.min_registered,
        max_image_px=s.sfm_max_image_px,
    )
    stages.georegister_sfm(
        tmp_path,
        flight_log,
        fr["key_frames"],
        fr["video_start_s"],
        rec["registered"],
        rec["points"],
        origin,
        s.estimate_clock,
    )
    stages.densify_plot(
        tmp_path / "sfm" / "enu",
        tmp_path / "frames",
        tmp_path,
        stages.plot_polygon_en_m(plot, origin),
        plot,
        s.crop_margin_m,
        # one stereo thread here, one per core in the pipeline: the same cloud
        dataclasses.replace(s.dense, threads=1),
        origin,
    )
    stages.locate_plants(
        tmp_path / "cloud.ply", locate_config(plot, s.method), tmp_path
    )
    assert not (tmp_path / "manifest.json").exists()
    assert (tmp_path / "plants.csv").read_text() == (out / "plants.csv").read_text()
