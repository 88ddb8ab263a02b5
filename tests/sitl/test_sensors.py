"""Wind gusts and GPS noise: seeded, stepped in simulated time, with the right size."""

import numpy as np
import pytest

from sitl.sensors import GPS_FIX_3D, GPS_FIX_NONE, Gps, Wind


def test_wind_from_the_west_blows_east():
    w = Wind.from_speed(5.0, from_deg=270.0)
    n, e, d = w.step(0.1)
    assert n == pytest.approx(0.0, abs=1e-9) and e == pytest.approx(5.0) and d == 0.0


def test_gusts_have_their_size_and_repeat_for_a_seed():
    a = Wind((3.0, 0, 0), gust_ms=1.5, seed=4)
    b = Wind((3.0, 0, 0), gust_ms=1.5, seed=4)
    sa = np.array([a.step(0.1) for _ in range(20_000)])
    sb = np.array([b.step(0.1) for _ in range(20_000)])
    assert np.array_equal(sa, sb)
    assert sa[:, 0].mean() == pytest.approx(3.0, abs=0.4)
    assert sa[:, 0].std() == pytest.approx(1.5, rel=0.3)


def test_gps_error_wanders_slowly_with_its_sigma():
    g = Gps(sigma_m=0.6, walk_time_s=60.0, seed=1)
    r = np.array([g.step((0.0, 0.0, 0.0), 0.2).position_ned_m for _ in range(60_000)])
    assert r[:, 0].std() == pytest.approx(0.6, rel=0.35)
    step = np.abs(np.diff(r[:, 0]))
    assert step.mean() < 0.05  # slow: centimetres between fixes, not metres


def test_gps_loss_reports_no_fix():
    g = Gps(seed=2)
    assert g.step((1, 2, -3), 0.2).fix_type == GPS_FIX_3D
    g.lost = True
    reading = g.step((1, 2, -3), 0.2)
    assert reading.fix_type == GPS_FIX_NONE and reading.satellites == 0
