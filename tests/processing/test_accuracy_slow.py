"""Full-size presets: the accuracy the product promises (slow; run in CI with -m slow)."""

import pytest

from benchmarks.accuracy_bench import VARIANTS, run_one

CASES = [(p, s) for p in ("cloud1", "cloud2", "tof") for s in (0, 1, 2)]


@pytest.mark.slow
@pytest.mark.parametrize("preset,seed", CASES)
def test_full_size_preset(preset, seed):
    """Found >= 97 %, precision >= 95 %, stem <= 2 cm, height <= 2.5 cm, scale within
    1 % of the planted rows' spacing."""
    r = run_one(preset, seed, "maize", None)
    assert "error" not in r, r
    assert r["found"] >= 0.97, r
    assert r["precision"] >= 0.95, r
    assert r["stem_cm"] <= 2.0, r
    assert r["height_cm"] <= 2.5, r
    assert r["scale_err_field_pct"] <= 1.0 and r["scale_err_pct"] <= 1.5, r


@pytest.mark.slow
@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_fields_the_presets_do_not_cover(variant):
    """Other rows, units, tilt, noise and plant sizes: rows and scale right, plants found."""
    r = run_one(variant, 5, "maize", None)
    assert "error" not in r, r
    assert r["scale_err_field_pct"] <= 1.5, r
    assert r["found"] >= 0.95 and r["precision"] >= 0.85, r
    assert r["stem_cm"] <= 2.0 and r["height_cm"] <= 5.0, r
