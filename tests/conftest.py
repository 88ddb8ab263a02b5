"""Shared fixtures: small generated fields (seeded), written once per session."""

from __future__ import annotations

import pytest

from sitl.field import PRESETS, make_field
from sitl.field_cloud import sample_cloud
from sitl.field_io import write_field


def small_field(preset: str, seed: int = 0, points: int = 250_000):
    fld = make_field(PRESETS[preset].with_(seed=seed, n_points=points))
    return fld, sample_cloud(fld)


@pytest.fixture(scope="session")
def cloud1_small():
    return small_field("cloud1")


@pytest.fixture(scope="session")
def tof_small():
    return small_field("tof", points=300_000)


@pytest.fixture(scope="session")
def field_dir(tmp_path_factory, cloud1_small):
    d = tmp_path_factory.mktemp("field")
    write_field(d, *cloud1_small)
    return d


ORBIT_GPS_OFFSET = (0.6, -1.3, 0.2)  # the GPS's common error, metres east, north, up


@pytest.fixture(scope="session")
def orbit_survey(tmp_path_factory):
    """A survey's files without a flight (sitl.orbit_video): a real MP4 of one lap
    of the stand-count plot at 960x540 and its flight log, with a common GPS error
    (no wander about it: what a wandering GPS costs is the end-to-end test's)."""
    from pathlib import Path

    from mission.plot import read_plot
    from sitl.orbit_video import OrbitVideo, make

    plot = (
        Path(__file__).resolve().parents[1] / "flightplans" / "stand_count_plot.geojson"
    )
    return make(
        read_plot(plot),
        tmp_path_factory.mktemp("orbit"),
        OrbitVideo(frame_size=(960, 540), seconds=12.0, gps_offset_m=ORBIT_GPS_OFFSET),
    )


# --- the simulated vehicle over a real UDP link ---------------------------------------


def wait_file(path, timeout_s: float = 90.0):
    """Wait for a file another process finishes (a video the camera finalizes)."""
    import time

    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        if path.exists():
            return path
        time.sleep(0.2)
    raise AssertionError(f"{path} never appeared")


def free_udp_port() -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Vehicle:
    """A `python -m sitl` process sending MAVLink to 127.0.0.1:port."""

    def __init__(self, args, log_path, speedup):
        import subprocess
        import sys

        self.port = free_udp_port()
        self.log_path = log_path
        self._log = open(log_path, "w")
        cmd = [
            sys.executable,
            "-m",
            "sitl",
            "--mavlink",
            f"udpout:127.0.0.1:{self.port}",
        ]
        self.proc = subprocess.Popen(
            [*cmd, "--speedup", str(speedup), *args],
            stdout=self._log,
            stderr=subprocess.STDOUT,
        )

    @property
    def url(self) -> str:
        return f"udpin://127.0.0.1:{self.port}"

    def log(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text()

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except Exception:
                self.proc.kill()
        self._log.close()


@pytest.fixture
def sitl_vehicle(tmp_path, request):
    """Start simulated vehicles: ``sitl_vehicle("--fault", "gps-loss@30")``; each
    stops at the end of the test, and its console log is printed when it failed."""
    started = []

    def start(*args, speedup=10):
        v = Vehicle(list(args), tmp_path / f"sitl{len(started)}.log", speedup)
        started.append(v)
        return v

    yield start
    for v in started:
        v.stop()
        rep = getattr(request.node, "rep_call", None)
        if rep is not None and rep.failed:
            print(f"--- sitl log ({' '.join(v.proc.args[3:])}) ---\n{v.log()}")


@pytest.hookimpl(tryfirst=True, hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    setattr(item, "rep_" + rep.when, rep)


@pytest.fixture(scope="session")
def orbit_processed(orbit_survey, tmp_path_factory):
    """`survey process` on orbit_survey, once: (exit status, survey folder, seconds)."""
    import time

    from mission.cli import main

    out = tmp_path_factory.mktemp("processed")
    t0 = time.perf_counter()
    rc = main(
        [
            "process",
            str(orbit_survey["video"]),
            "--flight-log",
            str(orbit_survey["flight_log"]),
            "--allow-unresolved",  # 960x540: its stalks span 1.3 px (2 needed)
            "-o",
            str(out),
        ]
    )
    return rc, out, time.perf_counter() - t0
