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
