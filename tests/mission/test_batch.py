"""`survey batch` on dask.distributed: a LocalCluster of 2 workers over small surveys
(clouds and one short video) with a bad one among them; a worker killed mid-survey;
a second run that does no work; Ctrl-C; a real `dask scheduler` with two `dask
worker` processes; the same map as `survey locate` alone; bad JOBS refused."""

from __future__ import annotations

import csv
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from mission.cli import main
from processing.batch import RUNNING
from sitl.field import PRESETS, make_field
from sitl.field_cloud import sample_cloud
from sitl.field_io import DEFAULT_HOME, write_field

EXIT_SOME_FAILED = 4


def _cloud_survey(d: Path, seed: int, north_m: float, points: int = 250_000) -> Path:
    """A simulated cloud1 plot (cloud + plot.geojson) ``north_m`` north of the
    others, so that the farm's plots lie side by side."""
    fld = make_field(PRESETS["cloud1"].with_(seed=seed, n_points=points))
    lat = DEFAULT_HOME[0] + north_m / 111_320.0
    write_field(d, fld, sample_cloud(fld), home=(lat, DEFAULT_HOME[1], DEFAULT_HOME[2]))
    (d / "truth.csv").unlink()  # a farmer's folder has no truth
    return d


@pytest.fixture(scope="module")
def clouds(tmp_path_factory):
    """Two cloud surveys, made once; each test copies them."""
    base = tmp_path_factory.mktemp("clouds")
    return [_cloud_survey(base / f"plot-{i}", i, 12.0 * i) for i in range(2)]


def _jobs(tmp: Path, clouds, video=None, bad=True) -> Path:
    jobs = tmp / "jobs"
    for c in clouds:
        shutil.copytree(c, jobs / c.name)
    if video is not None:  # the survey folder `survey plot` leaves, SD card copied in
        v = jobs / "video-plot"
        v.mkdir(parents=True)
        for k in ("flight_log", "plot"):
            shutil.copy(video[k], v)
        shutil.copy(Path(video["flight_log"]).parent / "camera.json", v)
        media = v / "sd" / "DCIM" / "100MEDIA"
        media.mkdir(parents=True)
        shutil.copy(video["video"], media)
    if bad:  # a plot and a cloud that is not one
        b = jobs / "broken"
        shutil.copytree(clouds[0], b)
        (b / "cloud.ply").write_bytes(b"ply\nformat ascii 1.0\nelement vertex 9\n")
        plot = json.loads((b / "plot.geojson").read_text())
        plot["properties"]["name"] = "broken"
        (b / "plot.geojson").write_text(json.dumps(plot))
    return jobs


def _digests(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def _farm(farm: Path) -> list[dict]:
    with open(farm / "farm.csv", newline="") as f:
        return list(csv.DictReader(f))


def _locate_alone(cloud_dir: Path, out: Path) -> bytes:
    rc = main(
        [
            "locate",
            str(cloud_dir / "cloud.ply"),
            "--plot",
            str(cloud_dir / "plot.geojson"),
            "-o",
            str(out),
        ]
    )
    assert rc == 0
    return (out / "plants.csv").read_bytes()


def test_a_farm_of_clouds_and_a_video_with_a_bad_survey(
    tmp_path, clouds, orbit_survey, orbit_processed, capsys
):
    jobs = _jobs(tmp_path, clouds, video=orbit_survey)
    farm = tmp_path / "farm"
    rc = main(
        ["batch", str(jobs), "-o", str(farm), "--workers", "2", "--allow-unresolved"]
    )
    cap = capsys.readouterr()
    assert rc == EXIT_SOME_FAILED, cap.err
    assert "dask dashboard: http" in cap.err
    rows = {r["source"]: r for r in _farm(farm)}
    assert len(rows) == 4
    bad = rows[str(jobs / "broken")]
    assert bad["status"] == "failed" and "cloud.ply" in bad["error"]
    assert f"{jobs / 'broken'}: failed" in cap.err  # named on stderr
    done = [r for r in rows.values() if r["status"] == "done"]
    assert len(done) == 3
    for r in done:
        out = farm / r["survey_dir"]
        assert (out / "plants.csv").is_file() and (out / "manifest.json").is_file()
        assert int(r["stand_count"]) > 20 and float(r["plants_per_ha"]) > 10_000
        assert 0 < float(r["spacing_cv"]) < 2 and float(r["height_mean_m"]) > 0.1
        assert float(r["planted_per_ha"]) > float(r["plants_per_ha"]) * 0.5
        assert not list(out.glob(".*")), "no running marker or staging left"
    video = rows[str(jobs / "video-plot")]
    assert video["kind"] == "video" and video["date"] == "2026-06-20"  # the log's
    assert (farm / video["survey_dir"] / "cloud.las").is_file()
    # the farm's polygons are the plots', with the figures as properties
    gj = json.loads((farm / "farm.geojson").read_text())
    assert len(gj["features"]) == 4
    f0 = next(f for f in gj["features"] if f["properties"]["status"] == "done")
    assert f0["geometry"]["type"] == "Polygon"
    assert f0["properties"]["stand_count"] > 20
    assert (farm / "farm.png").stat().st_size > 20_000

    # the same map as `survey locate` on the cloud alone
    alone = _locate_alone(clouds[0], tmp_path / "alone")
    r0 = rows[str(jobs / clouds[0].name)]
    assert (farm / r0["survey_dir"] / "plants.csv").read_bytes() == alone

    # ... and the video's map is the one `survey process` gives on its own
    rc_alone, alone_dir, _ = orbit_processed
    assert rc_alone == 0
    vplants = (farm / video["survey_dir"] / "plants.csv").read_bytes()
    assert vplants == (alone_dir / "plants.csv").read_bytes()

    # a second run does no work and changes no file
    before = _digests(farm)
    rc = main(
        ["batch", str(jobs), "-o", str(farm), "--workers", "2", "--allow-unresolved"]
    )
    cap = capsys.readouterr()
    assert rc == EXIT_SOME_FAILED
    assert cap.err.count("done, unchanged") == 3, cap.err
    assert _digests(farm) == before


def test_a_worker_killed_mid_survey_and_the_batch_completes(tmp_path, clouds, capsys):
    jobs = _jobs(tmp_path, clouds, bad=False)
    farm = tmp_path / "farm"
    killed = []

    def killer():
        t0 = time.monotonic()
        while time.monotonic() - t0 < 60 and not killed:
            for m in farm.rglob(RUNNING):
                try:
                    pid = int(m.read_text().split()[1])
                except (OSError, IndexError, ValueError):
                    continue
                os.kill(pid, signal.SIGKILL)
                killed.append((m.parent, pid))
                return
            time.sleep(0.02)

    t = threading.Thread(target=killer)
    t.start()
    rc = main(["batch", str(jobs), "-o", str(farm), "--workers", "2"])
    t.join()
    cap = capsys.readouterr()
    assert killed, "no survey was seen running"
    assert rc == 0, cap.err
    assert all(r["status"] == "done" for r in _farm(farm))
    # the survey whose worker died was run again, to the same map as alone
    out, _ = killed[0]
    row = next(r for r in _farm(farm) if farm / r["survey_dir"] == out)
    alone = _locate_alone(Path(row["source"]), tmp_path / "alone")
    assert (out / "plants.csv").read_bytes() == alone
    assert not list(out.glob(".*"))


def test_ctrl_c_stops_cleanly_and_a_rerun_resumes(tmp_path, clouds):
    jobs = _jobs(tmp_path, clouds, bad=False)
    farm = tmp_path / "farm"
    cmd = [sys.executable, "-m", "mission", "batch", str(jobs), "-o", str(farm)]
    p = subprocess.Popen(
        [*cmd, "--workers", "1"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    t0 = time.monotonic()
    while not list(farm.rglob(RUNNING)) and time.monotonic() - t0 < 60:
        time.sleep(0.02)
    assert list(farm.rglob(RUNNING)), "no survey was seen running"
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert "run it again to resume" in err
    assert not (farm / "farm.csv").exists()  # no farm table of half a batch
    for d in farm.glob("*/*"):
        assert not list(d.rglob(".*")), f"{d}: temporary files left"
        if not (d / "manifest.json").is_file():
            assert not (d / "plants.csv").exists()
    rc = subprocess.run([*cmd, "--workers", "2"], capture_output=True, text=True)
    assert rc.returncode == 0, rc.stderr
    rows = _farm(farm)
    assert len(rows) == 2 and all(r["status"] == "done" for r in rows)
    alone = _locate_alone(clouds[1], tmp_path / "alone")
    row = next(r for r in rows if r["source"].endswith(clouds[1].name))
    assert (farm / row["survey_dir"] / "plants.csv").read_bytes() == alone


def test_a_real_scheduler_and_two_dask_workers(tmp_path, clouds, capsys):
    jobs = _jobs(tmp_path, clouds, bad=False)
    farm = tmp_path / "farm"
    sched_file = tmp_path / "scheduler.json"
    env = dict(os.environ, DASK_DISTRIBUTED__WORKER__DAEMON="False")
    bin_dir = Path(sys.executable).parent
    dask = str(bin_dir / "dask") if (bin_dir / "dask").exists() else "dask"
    procs = [
        subprocess.Popen(
            [
                dask,
                "scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--no-dashboard",
                "--scheduler-file",
                str(sched_file),
            ],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    ]
    try:
        t0 = time.monotonic()
        while not sched_file.exists() and time.monotonic() - t0 < 60:
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        for _ in range(2):
            procs.append(
                subprocess.Popen(
                    [
                        dask,
                        "worker",
                        address,
                        "--nworkers",
                        "1",
                        "--nthreads",
                        "1",
                        "--no-dashboard",
                        "--host",
                        "127.0.0.1",
                    ],
                    env=env,
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                )
            )
        from distributed import Client

        with Client(address, timeout="30s") as c:
            c.wait_for_workers(2, timeout=60)
        rc = main(
            [
                "batch",
                str(jobs),
                "-o",
                str(farm),
                "--scheduler",
                address,
            ]
        )
        cap = capsys.readouterr()
        assert rc == 0, cap.err
        rows = _farm(farm)
        assert len(rows) == 2 and all(r["status"] == "done" for r in rows)
        for r in rows:
            assert (farm / r["survey_dir"] / "plants.csv").is_file()
    finally:
        for p in procs[::-1]:
            p.terminate()
        for p in procs:
            try:
                p.wait(20)
            except subprocess.TimeoutExpired:
                p.kill()


@pytest.mark.parametrize(
    "setup, args, message",
    [
        (lambda d: None, [], "no such file or folder"),
        (lambda d: (d / "jobs").write_text("x"), [], "a folder of survey folders"),
        (
            lambda d: (d / "jobs.csv").write_text("plot,cloud\na,b\n"),
            [],
            "missing column(s) input",
        ),
        (
            lambda d: (d / "jobs.csv").write_text("plot,input,speed\na,b,3\n"),
            [],
            "unknown column(s) speed",
        ),
        (lambda d: (d / "jobs").mkdir(), [], "no surveys in it"),
        (lambda d: (d / "jobs").mkdir(), ["--workers", "0"], "--workers"),
        (
            lambda d: (d / "jobs").mkdir(),
            ["--memory-limit", "lots"],
            "--memory-limit",
        ),
        (
            lambda d: (d / "jobs").mkdir(),
            ["--scheduler", "tcp://127.0.0.1:1", "--workers", "2"],
            "not with --scheduler",
        ),
    ],
)
def test_bad_jobs_or_options_exit_2_with_one_line(
    tmp_path, capsys, setup, args, message
):
    setup(tmp_path)
    jobs = tmp_path / ("jobs.csv" if (tmp_path / "jobs.csv").exists() else "jobs")
    rc = main(["batch", str(jobs), "-o", str(tmp_path / "farm"), *args])
    err = capsys.readouterr().err
    assert rc == 2
    assert message in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_a_csv_of_surveys_with_per_row_options(tmp_path, clouds, capsys):
    d = tmp_path / "in"
    shutil.copytree(clouds[0], d / "a")
    (tmp_path / "jobs.csv").write_text(
        "plot,input,date,method\n"
        "in/a/plot.geojson,in/a/cloud.ply,2026-07-01,voting\n"
        "in/a/plot.geojson,in/a/cloud.ply,2026-07-15,density\n"
        "in/a/plot.geojson,in/a/nothing.ply,2026-07-20,voting\n"
        "in/a/plot.geojson,in/a/cloud.ply,2026-08-01,fastest\n"
    )
    farm = tmp_path / "farm"
    rc = main(
        [
            "batch",
            str(tmp_path / "jobs.csv"),
            "-o",
            str(farm),
            "--workers",
            "1",
        ]
    )
    capsys.readouterr()
    assert rc == EXIT_SOME_FAILED
    rows = {r["date"] or r["source"][-1]: r for r in _farm(farm)}
    assert rows["2026-07-01"]["status"] == "done"
    assert rows["2026-07-15"]["status"] == "done"
    s = json.loads(
        (farm / rows["2026-07-15"]["survey_dir"] / "summary.json").read_text()
    )
    assert s["method"] == "density"
    errors = [r["error"] for r in rows.values() if r["status"] == "failed"]
    assert any("nothing.ply: no such file" in e for e in errors)
    assert any("method must be one of" in e for e in errors)


def test_several_dates_of_one_plot_end_with_its_season(tmp_path, capsys):
    """A JOBS CSV with the same plot on three dates (sitl.season): the batch ends
    with the plot's season beside its dated surveys."""
    from sitl.season import grow, season_spec

    fld = make_field(
        season_spec(
            PRESETS["cloud1"].with_(
                seed=21,
                n_points=200_000,
                units_per_m=1.0,
                tilt_deg=0.0,
                offset=(0, 0, 0),
            )
        )
    )
    lines = ["plot,input,date"]
    for d, day in ((20, "2026-05-21"), (30, "2026-05-31"), (45, "2026-06-15")):
        g = grow(fld, d)
        write_field(tmp_path / f"d{d}", g, sample_cloud(g))
        lines.append(f"d{d}/plot.geojson,d{d}/cloud.ply,{day}")
    (tmp_path / "jobs.csv").write_text("\n".join(lines) + "\n")
    farm = tmp_path / "farm"
    rc = main(
        [
            "batch",
            str(tmp_path / "jobs.csv"),
            "-o",
            str(farm),
            "--workers",
            "2",
        ]
    )
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    rows = _farm(farm)
    assert len(rows) == 3 and all(r["status"] == "done" for r in rows)
    plot_dir = farm / rows[0]["survey_dir"].split("/")[0]
    s = json.loads((plot_dir / "season" / "season.json").read_text())
    assert s["dates"] == ["2026-05-21", "2026-05-31", "2026-06-15"]
    assert s["plants"] < 1.2 * max(int(r["stand_count"]) for r in rows)
    assert "season of" in cap.out
