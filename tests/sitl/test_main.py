"""`python -m sitl`: the vehicle's command line, good and bad."""

import subprocess
import sys

import pytest


def run(*args, timeout=60):
    return subprocess.run(
        [sys.executable, "-m", "sitl", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def test_runs_for_a_duration_as_fast_as_asked():
    """At --speedup max, 120 s of vehicle time go by in a few wall seconds."""
    r = run("--duration", "120", "--speedup", "max", "--mavlink", "udpout:127.0.0.1:9")
    assert r.returncode == 0, r.stderr
    assert "PX4-like quadcopter" in r.stdout


@pytest.mark.parametrize(
    "args, words",
    [
        (["--fault", "gps-loss"], "unknown fault"),
        (["--home", "95,0,0"], "out of range"),
        (["--speedup", "0"], "must be positive"),
        (["--wind", "fast"], "not numbers"),
        (["--mavlink", "tcp:x:1"], "expected udpout"),
        (["--param", "NOPE=1"], "no parameter"),
    ],
)
def test_bad_options_exit_2_with_one_clear_line(args, words):
    r = run(*args, "--duration", "1")
    assert r.returncode == 2
    assert words in r.stderr and "Traceback" not in r.stderr
