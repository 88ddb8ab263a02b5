"""The camera clock offset: found when the video holds the straight lead-in, and
said to be unobservable on the circle alone."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from processing.clock_offset import estimate_offset, umeyama


def _path(t):
    """A lead-in of 8 s at 5 m/s straight into a 15.7 m circle flown at 5 m/s."""
    t = np.asarray(t, float)
    r, v = 15.7, 5.0
    out = np.empty((len(t), 3))
    lead = t < 8.0
    out[lead] = np.column_stack(
        [np.zeros(lead.sum()), -r - v * (8.0 - t[lead]), np.full(lead.sum(), 17.0)]
    )
    a = -math.pi / 2 + v * (t[~lead] - 8.0) / r
    out[~lead] = np.column_stack(
        [r * np.cos(a), r * np.sin(a), np.full((~lead).sum(), 17.0)]
    )
    return out


def _model(times, rng):
    """What SfM gives: the true centres in a frame of its own, with a little noise."""
    rot = Rotation.from_euler("zyx", [40, 10, -5], degrees=True).as_matrix()
    true = _path(times)
    return (
        0.37 * (rot @ true.T).T
        + np.array([3.0, -1.0, 2.0])
        + rng.normal(0, 0.01, true.shape)
    )


def test_umeyama_recovers_a_similarity():
    rng = np.random.default_rng(0)
    src = rng.normal(size=(50, 3))
    rot = Rotation.from_euler("z", 33, degrees=True).as_matrix()
    s, r, t, rms = umeyama(src, 2.5 * (rot @ src.T).T + [1, 2, 3])
    assert s == pytest.approx(2.5) and np.allclose(r, rot) and rms < 1e-9


def test_offset_found_with_the_lead_in():
    rng = np.random.default_rng(1)
    true_times = np.arange(0.0, 28.0, 0.4)  # 8 s of lead-in, then the ring
    centres = _model(true_times, rng)
    nominal = true_times - 0.27  # the camera started 0.27 s after the log says
    est = estimate_offset(centres, nominal, _path)
    assert est.observable
    assert est.offset_s == pytest.approx(0.27, abs=0.02)


def test_on_the_circle_alone_the_offset_is_not_observable():
    rng = np.random.default_rng(2)
    true_times = np.arange(9.0, 28.0, 0.4)  # the ring only
    est = estimate_offset(_model(true_times, rng), true_times - 0.27, _path)
    assert not est.observable
