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


def test_family_fields_are_seeded_and_span_the_family(tmp_path):
    """The family draws each field from its seed (the same seed, the same field),
    its morphology and sensing apart; `sitl field --family` writes it."""
    import subprocess
    import sys

    from sitl.field_family import HELD_OUT, SENSING, family_spec

    a, b = family_spec(1003, "tof"), family_spec(1003, "tof")
    assert a == b and a != family_spec(1004, "tof")
    assert family_spec(7, "sfm").height_m == family_spec(7, "tls").height_m
    specs = [family_spec(s, f) for s in range(60) for f in SENSING]
    heights = [s.height_m[1] for s in specs]
    rows = [s.row_spacing_m for s in specs]
    assert min(heights) < 0.1 and max(heights) > 2.0
    assert min(rows) < 0.5 and max(rows) > 1.3
    assert {s.leaf_azimuth for s in specs} == {"across", "along", "fan"}
    assert any(s.soil_cut_m for s in specs) and any(
        s.flying_pixel_fraction for s in specs
    )
    assert 1000 in HELD_OUT and 999 not in HELD_OUT
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "sitl",
            "field",
            "--family",
            "tls",
            "--seed",
            "2",
            "--points",
            "50000",
            "-o",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "truth.csv").exists() and (tmp_path / "cloud.ply").exists()


def test_weeds_leave_the_crop_its_points_in_a_sparse_cloud():
    """Weeds take their share of a sparse cloud by size, as the plants do: tall corn
    among many small weeds keeps most of the non-soil points (a weed's own count
    of points once left 130 k-point clouds without any corn)."""
    spec = PRESETS["cloud1"].with_(n_points=120_000, weeds_per_m2=8.0, seed=3)
    fld = make_field(spec)
    sc = sample_cloud(fld)
    assert len(fld.weeds) > 100
    m = np.linalg.inv(sc.plot_to_cloud)
    p = np.c_[sc.xyz, np.ones(len(sc.xyz))] @ m.T
    over = p[:, 2] - fld.ground.height(p[:, 0], p[:, 1])
    # weeds stand under 16 cm; the corn (58-82 cm) holds the points above 0.3 m
    weed_area = sum(w.height_m**2 for w in fld.weeds)
    corn_area = sum(q.height_m**2 for q in fld.plants)
    crop = int(np.count_nonzero(over > 0.3))
    non_soil = int(np.count_nonzero(over > 0.03))
    assert crop > 0.5 * corn_area / (corn_area + weed_area) * non_soil


def test_a_familys_first_leaves_fall_on_either_side_of_the_row():
    """A seed falls in the furrow in any orientation: the family turns each plant's
    first leaf to one side of its row or the other, about half each, and drawing
    the side changes nothing else in the field. The presets keep one side."""
    from sitl.field_family import family_spec

    spec = family_spec(3, "sfm", 100_000)
    assert spec.first_leaf_side == "either"
    either, one = make_field(spec), make_field(spec.with_(first_leaf_side="one"))
    turned = np.array(
        [
            abs(np.angle(np.exp(1j * (a.leaf_azimuth_rad - b.leaf_azimuth_rad))))
            for a, b in zip(either.plants, one.plants)
        ]
    )
    # each plant's first leaf is its own or turned by half a circle
    assert np.all((turned < 1e-9) | (np.abs(turned - np.pi) < 1e-9))
    assert 0.35 < np.mean(turned > 1) < 0.65
    assert [p.base_xyz_m for p in either.plants] == [p.base_xyz_m for p in one.plants]
    assert either.weeds == one.weeds
    assert PRESETS["cloud1"].first_leaf_side == "one"
