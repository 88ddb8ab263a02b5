"""The simulator's clock: fixed steps of vehicle time, wall time at 1/speedup."""

import math
import time

import pytest

from sitl.clock import SimClock


def test_vehicle_time_is_steps_times_dt_without_drift():
    c = SimClock(dt_s=0.02, speedup=10)
    for _ in range(50_000):
        c.tick()
    assert c.time_s == pytest.approx(1000.0, abs=1e-9)


def test_wall_follows_at_one_over_speedup():
    c = SimClock(dt_s=0.02, speedup=10)
    c.start()
    t0 = time.monotonic()
    for _ in range(5):  # 0.1 s of vehicle time: due 0.01 s of wall after start
        c.tick()
    assert c.wall_due() - t0 == pytest.approx(0.01, abs=0.005)
    assert 0 < c.wait_s() <= 0.011


def test_unlimited_speed_never_waits_and_bad_values_refused():
    c = SimClock(speedup=math.inf)
    c.start()
    c.tick()
    assert c.wait_s() == 0.0
    with pytest.raises(ValueError):
        SimClock(speedup=0)
    with pytest.raises(ValueError):
        SimClock(dt_s=-1)
