"""The simulated field and its cloud: deterministic, and true to its spec."""

import numpy as np

from sitl.field import PRESETS, make_field
from sitl.field_cloud import sample_cloud


def test_same_seed_same_field_other_seed_other_field():
    """A seed fixes the plants and the cloud; another seed changes them."""
    spec = PRESETS["cloud1"].with_(n_points=40_000)
    a, b = sample_cloud(make_field(spec)), sample_cloud(make_field(spec))
    assert np.array_equal(a.xyz, b.xyz)
    c = sample_cloud(make_field(spec.with_(seed=5)))
    assert len(c.truth) != len(a.truth) or not np.allclose(
        [t["x"] for t in c.truth], [t["x"] for t in a.truth]
    )


def test_layout_follows_the_spec():
    """Rows at the spacing, plants about the seed spacing apart, doubles closer than half."""
    fld = make_field(PRESETS["cloud1"])
    rows = np.diff(fld.row_y_m)
    assert np.allclose(rows, 0.762, atol=0.06)
    for p in fld.plants:
        if p.double_of >= 0:
            twin = fld.plants[p.double_of]
            assert (
                np.hypot(
                    p.base_xyz_m[0] - twin.base_xyz_m[0],
                    p.base_xyz_m[1] - twin.base_xyz_m[1],
                )
                < 0.09
            )
    heights = [p.height_m for p in fld.plants]
    assert 0.58 <= min(heights) and max(heights) <= 0.82
    groups = sum(p.double_of < 0 for p in fld.plants)
    assert 65 <= groups <= 90 and len(fld.plants) - groups >= 5


def test_cloud_is_in_its_own_frame_and_units():
    """Cloud 1 is dimensionless (~23 units per metre) and rotated by ~0.8 rad."""
    fld = make_field(PRESETS["cloud1"].with_(n_points=60_000))
    sc = sample_cloud(fld)
    assert 40_000 < len(sc.xyz) <= 60_000 and sc.rgb.dtype == np.uint8
    m = sc.plot_to_cloud
    assert np.isclose(np.linalg.norm(m[:3, 0]), 100 / 4.306)
    assert np.isclose(np.arctan2(m[1, 0], m[0, 0]), 0.806, atol=0.01)
    t = sc.truth[0]
    p = fld.plants[0].base_xyz_m
    assert np.allclose(m[:3, :3] @ p + m[:3, 3], [t["x"], t["y"], t["z"]])


def test_tof_preset_spacing_deviations_per_row():
    """ToF greenhouse: 41 plants per row, 13 cm spacing, deviations growing 6 to 48 mm."""
    fld = make_field(PRESETS["tof"])
    sds = []
    for r in range(5):
        xs = np.sort([p.base_xyz_m[0] for p in fld.plants if p.row == r])
        assert len(xs) == 41
        assert abs(np.mean(np.diff(xs)) - 0.13) < 0.02
        sds.append(np.std(np.diff(xs)))
    assert sds[0] < 0.012 and sds[-1] > 0.025
