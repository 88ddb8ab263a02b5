"""A family of maize fields, not three presets: every seed draws its own plot.

Morphology (leaf count, length, arch and azimuth, stalk visibility, seeding
deviations across and along the row, lean, plants from 5 cm to 3 m, rows 0.38-1.5 m
and seeds 0.08-0.9 m apart, misses and doubles, weeds, ridges, slope) and sensing
(SfM-like: stalks lost near the ground, floating blobs, holes, dimensionless and
rotated; ToF-like: range noise and flying pixels; TLS-like: clean, often with the
soil cut away; partial rows at the plot's edge; 100 k to 10 M points) are drawn per
seed. ``family_spec(seed, sensing)`` is the one entry point; the same seed and
sensing give the same field.

Seeds 0-999 are for development; 1000-1099 is the held-out range that accuracy is
reported on (benchmarks/accuracy_bench.py --family) and that no rule is tuned on.
"""

from __future__ import annotations

import numpy as np

from sitl.field import FieldSpec

SENSING = ("sfm", "tof", "tls")
HELD_OUT = range(1000, 1100)


def _log_uniform(rng, lo: float, hi: float) -> float:
    return float(np.exp(rng.uniform(np.log(lo), np.log(hi))))


def family_spec(
    seed: int, sensing: str | None = None, max_points: int = 10_000_000
) -> FieldSpec:
    """The field of ``seed``; ``sensing`` one of SENSING (drawn when None)."""
    rng = np.random.default_rng([seed, 7331])
    if sensing is None:
        sensing = SENSING[int(rng.integers(0, len(SENSING)))]
    if sensing not in SENSING:
        raise ValueError(f"sensing must be one of {', '.join(SENSING)}")
    # --- the crop as planted and grown ---
    height = _log_uniform(rng, 0.05, 3.0)  # V1 seedlings to tasselled maize
    row = float(rng.uniform(0.38, 1.5))
    seed_sp = _log_uniform(rng, 0.08, min(0.9, 0.8 * row))
    n_rows = int(rng.integers(3, 9))
    row_len = float(rng.uniform(2.0, 6.0))
    per_row = int(np.clip(round(row_len / seed_sp), 6, 60))
    # a stalk is about 1 % of the plant's height, from 4 mm seedlings to 3.5 cm
    d_hi = float(np.clip(0.012 * height, 0.004, 0.035) * rng.uniform(1.0, 1.3))
    along_sd = float(rng.uniform(0.0, 0.35) * seed_sp)
    leaves = int(np.clip(round(height / rng.uniform(0.05, 0.2)), 2, 16))
    spec = dict(
        name=f"family-{sensing}-{seed}",
        n_rows=n_rows,
        row_spacing_m=round(row, 3),
        seed_spacing_m=round(seed_sp, 3),
        plants_per_row=per_row,
        height_m=(round(0.7 * height, 3), round(height, 3)),
        stalk_diameter_m=(round(0.6 * d_hi, 4), round(d_hi, 4)),
        miss_rate=float(rng.uniform(0.0, 0.2)),
        double_rate=float(rng.uniform(0.0, 0.12)),
        spacing_sd_m=(round(along_sd, 4),),
        row_offset_sd_m=float(rng.uniform(0.0, 0.03)),
        row_angle_sd_deg=float(rng.uniform(0.0, 0.6)),
        lateral_sd_m=float(rng.uniform(0.0, min(0.03, 0.05 * row))),
        lean_deg_max=float(rng.uniform(0.0, 15.0)),
        leaf_length_factor=float(rng.uniform(0.45, 1.0)),
        leaf_count=(max(2, leaves - 2), leaves + 1),
        leaf_rise_deg=tuple(sorted(rng.uniform(15.0, 80.0, 2).round(1))),
        leaf_droop=(0.5, float(rng.uniform(0.8, 2.0))),
        leaf_azimuth=str(rng.choice(["across", "along", "fan"])),
        first_leaf_side="either",
        weeds_per_m2=float(rng.choice([0.0, rng.uniform(0.5, 8.0)])),
        ridge_amplitude_m=float(rng.uniform(0.0, 0.04)),
        roughness_m=float(rng.uniform(0.002, 0.015)),
        slope_deg=float(rng.uniform(0.0, 6.0)),
        margin_m=float(rng.uniform(0.15, 0.5)),
        edge_crop_m=float(rng.choice([0.0, rng.uniform(0.0, 0.5 * seed_sp)])),
        seed=int(seed),
    )
    # --- how it was sensed ---
    points = int(_log_uniform(rng, 1e5, 1e7))
    if sensing == "sfm":
        units = float(rng.choice([1.0, _log_uniform(rng, 2.0, 60.0)]))
        spec.update(
            soil_fraction=float(rng.uniform(0.5, 0.85)),
            stalk_visibility=float(rng.uniform(0.05, 0.35)),
            stalk_hidden_below_m=float(rng.uniform(0.0, 0.3) * height),
            stalk_patch_rate=float(rng.uniform(0.0, 0.4)),
            plant_hole_rate=float(rng.uniform(0.1, 0.5)),
            noise_m=float(rng.uniform(0.002, 0.008)),
            outlier_fraction=float(rng.uniform(0.0, 0.02)),
            blob_count=int(rng.integers(0, 25)),
            hole_radius_m=float(rng.choice([0.0, rng.uniform(0.1, 0.4)])),
            units_per_m=units,
            rotation_rad=float(rng.uniform(-np.pi, np.pi)),
            tilt_deg=float(rng.uniform(0.0, 10.0)),
            offset=tuple(rng.uniform(-50, 50, 3).round(2)),
        )
    elif sensing == "tof":
        spec.update(
            soil_fraction=float(rng.uniform(0.55, 0.8)),
            stalk_visibility=float(rng.uniform(0.25, 0.6)),
            stalk_patch_rate=float(rng.uniform(0.0, 0.2)),
            plant_hole_rate=float(rng.uniform(0.1, 0.4)),
            noise_m=float(rng.uniform(0.001, 0.003)),
            range_noise_m=float(rng.uniform(0.002, 0.01)),
            flying_pixel_fraction=float(rng.uniform(0.0, 0.04)),
            outlier_fraction=float(rng.uniform(0.0, 0.005)),
            blob_count=0,
            units_per_m=1.0,
            rotation_rad=float(rng.uniform(-0.2, 0.2)),
        )
    else:  # tls
        spec.update(
            soil_fraction=float(rng.uniform(0.4, 0.75)),
            stalk_visibility=float(rng.uniform(0.35, 0.8)),
            plant_hole_rate=float(rng.uniform(0.05, 0.3)),
            noise_m=float(rng.uniform(0.001, 0.004)),
            outlier_fraction=float(rng.uniform(0.0, 0.003)),
            blob_count=int(rng.integers(0, 4)),
            soil_cut_m=(
                float(rng.uniform(0.005, 0.03)) if rng.random() < 0.5 else None
            ),
            units_per_m=1.0,
            rotation_rad=float(rng.uniform(-np.pi, np.pi)),
            offset=tuple(rng.uniform(-500, 500, 3).round(2)),
        )
    spec["n_points"] = min(points, max_points)
    return FieldSpec(**spec)
