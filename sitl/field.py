"""The simulated field: where every plant stands, how tall it is, and the soil under it.

This is the world's ground truth. Everything here is metric and in the *plot frame*:
x along the rows, y across them, z up, metres, origin at the plot centre on the soil.
`sitl.field_cloud` samples a point cloud from it; later the camera renders it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np


@dataclass(frozen=True)
class FieldSpec:
    """A maize plot to simulate. Lengths in metres, angles in degrees unless named."""

    name: str
    n_rows: int
    row_spacing_m: float
    seed_spacing_m: float
    plants_per_row: int  # seed positions per row
    height_m: tuple[float, float]  # plant height range (ground to top)
    stalk_diameter_m: tuple[float, float]
    miss_rate: float = 0.0  # fraction of seed positions with no plant
    double_rate: float = 0.0  # fraction of seed positions with a second seed
    spacing_sd_m: tuple[float, ...] = (0.02,)  # sd of seed-to-seed distance, per row
    row_offset_sd_m: float = 0.015  # a row's lateral deviation from its nominal line
    row_angle_sd_deg: float = 0.3  # a row's deviation from parallel
    lateral_sd_m: float = 0.008  # a plant's deviation from its row line
    lean_deg_max: float = 8.0
    leaf_length_factor: float = 0.75  # leaf length / plant height
    leaf_count: tuple[int, int] | None = None  # None: one leaf per 6.5 cm of height
    leaf_rise_deg: tuple[float, float] = (35.0, 65.0)  # leaf angle over the horizon
    leaf_droop: tuple[float, float] = (0.8, 1.5)  # how hard a leaf arches back down
    # where leaves point: "across" the row (maize's two ranks turned to the light),
    # "along" it, or "fan" (every leaf its own azimuth)
    leaf_azimuth: str = "across"
    # which side of the row each plant's first leaf is on: "one" (every plant the same,
    # the presets as they were measured) or "either" (drawn per plant: a seed falls in
    # the furrow in any orientation, and its first leaf follows it)
    first_leaf_side: str = "one"
    weeds_per_m2: float = 0.0
    ridge_amplitude_m: float = 0.015  # tillage ridges along the rows
    roughness_m: float = 0.008
    slope_deg: float = 1.5
    hole_radius_m: float = 0.0  # a patch of mismatched points below the soil
    margin_m: float = 0.35  # bare soil around the planted area
    # --- how a reconstruction sees it ---
    n_points: int = 1_000_000
    soil_fraction: float = 0.7
    stalk_visibility: float = 0.25  # fraction of the stalk surface reconstructed
    stalk_hidden_below_m: float = (
        0.0  # stalk lost below this height (SfM, canopy shade)
    )
    stalk_patch_rate: float = 0.0  # chance per plant that its stalk shows only patches
    plant_hole_rate: float = 0.3  # chance per plant part of a missing patch
    noise_m: float = 0.004
    outlier_fraction: float = 0.005
    blob_count: int = 6  # floating clusters of outliers
    # ToF-like sensing: noise along the view ray and flying pixels at edges, from a
    # sensor looking down at 45 degrees across the rows
    range_noise_m: float = 0.0
    flying_pixel_fraction: float = 0.0
    soil_cut_m: float | None = (
        None  # every point below this height over the soil removed
    )
    edge_crop_m: float = (
        0.0  # the cloud cut this far into the rows' ends (partial rows)
    )
    # --- the cloud's own frame ---
    units_per_m: float = 1.0  # 1 for metric, else SfM scale
    rotation_rad: float = 0.0  # about the up axis
    tilt_deg: float = 0.0  # up axis tilted off the cloud's z
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)  # in cloud units
    seed: int = 0

    def with_(self, **changes) -> FieldSpec:
        return replace(self, **changes)


PRESETS: dict[str, FieldSpec] = {
    # Drone paper, Cloud 1: tall corn, a hole, dimensionless SfM units, rotated.
    "cloud1": FieldSpec(
        name="cloud1",
        n_rows=5,
        row_spacing_m=0.762,
        seed_spacing_m=0.18,
        plants_per_row=19,
        height_m=(0.58, 0.82),
        stalk_diameter_m=(0.02, 0.035),
        miss_rate=0.17,
        double_rate=0.13,
        spacing_sd_m=(0.02,),
        lean_deg_max=9.0,
        ridge_amplitude_m=0.015,
        roughness_m=0.008,
        slope_deg=2.0,
        hole_radius_m=0.3,
        n_points=3_300_000,
        soil_fraction=0.72,
        stalk_visibility=0.2,
        noise_m=0.005,
        units_per_m=100.0 / 4.306,
        rotation_rad=0.806,
        tilt_deg=4.0,
        offset=(3.1, -2.4, 7.9),
    ),
    # Drone paper, Cloud 2: small plants, weeds between rows, uneven till.
    "cloud2": FieldSpec(
        name="cloud2",
        n_rows=5,
        row_spacing_m=0.762,
        seed_spacing_m=0.18,
        plants_per_row=23,
        height_m=(0.25, 0.37),
        stalk_diameter_m=(0.015, 0.025),
        miss_rate=0.08,
        double_rate=0.06,
        spacing_sd_m=(0.025,),
        lean_deg_max=10.0,
        weeds_per_m2=6.0,
        ridge_amplitude_m=0.035,
        roughness_m=0.015,
        slope_deg=3.0,
        n_points=4_340_000,
        soil_fraction=0.8,
        stalk_visibility=0.25,
        noise_m=0.005,
        units_per_m=17.3,
        rotation_rad=-0.35,
        tilt_deg=6.0,
        offset=(-12.0, 40.0, 3.0),
    ),
    # ToF greenhouse paper: 5 rows at 75 cm, 13 cm spacing, V1-V4 plants, metric.
    "tof": FieldSpec(
        name="tof",
        n_rows=5,
        row_spacing_m=0.75,
        seed_spacing_m=0.13,
        plants_per_row=41,
        height_m=(0.08, 0.35),
        stalk_diameter_m=(0.006, 0.016),
        miss_rate=0.0,
        double_rate=0.0,
        spacing_sd_m=(0.006, 0.0165, 0.027, 0.0375, 0.048),
        row_offset_sd_m=0.01,
        lateral_sd_m=0.006,
        lean_deg_max=6.0,
        leaf_length_factor=0.9,
        ridge_amplitude_m=0.0,
        roughness_m=0.004,
        slope_deg=0.3,
        margin_m=0.25,
        n_points=2_000_000,
        soil_fraction=0.75,
        stalk_visibility=0.4,
        noise_m=0.003,
        outlier_fraction=0.003,
        units_per_m=1.0,
        rotation_rad=0.03,
        tilt_deg=0.0,
        offset=(0.0, 0.0, 0.0),
    ),
}


@dataclass(frozen=True)
class Plant:
    """One plant. Positions in the plot frame (m); angles in radians."""

    plant_id: int
    row: int
    base_xyz_m: tuple[float, float, float]  # stem base on the soil
    height_m: float
    stalk_diameter_m: float
    lean_xy: tuple[float, float]  # horizontal drift of the axis per metre of height
    leaf_azimuth_rad: float  # direction of the first leaf
    double_of: int = -1


@dataclass(frozen=True)
class Weed:
    xyz_m: tuple[float, float, float]
    height_m: float


@dataclass(frozen=True)
class Ground:
    """Soil height z(x, y) in metres: slope, tillage ridges along the rows, roughness."""

    slope_xy: tuple[float, float]
    ridge_amplitude_m: float
    row_spacing_m: float
    row0_y_m: float
    waves: tuple[tuple[float, float, float, float], ...]  # (amp, kx, ky, phase)
    hole_xy_m: tuple[float, float] | None
    hole_radius_m: float

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        z = self.slope_xy[0] * x + self.slope_xy[1] * y
        if self.ridge_amplitude_m:
            phase = 2 * np.pi * (y - self.row0_y_m) / self.row_spacing_m
            z = z + self.ridge_amplitude_m * np.cos(phase)
        for amp, kx, ky, ph in self.waves:
            z = z + amp * np.sin(kx * x + ky * y + ph)
        return z

    def in_hole(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        if self.hole_xy_m is None:
            return np.zeros(np.shape(x), dtype=bool)
        dx, dy = x - self.hole_xy_m[0], y - self.hole_xy_m[1]
        return dx * dx + dy * dy < self.hole_radius_m**2


@dataclass(frozen=True)
class Field:
    spec: FieldSpec
    plants: tuple[Plant, ...]
    weeds: tuple[Weed, ...]
    ground: Ground
    row_y_m: tuple[float, ...]  # nominal y of each row at x = 0
    extent_m: tuple[float, float, float, float]  # xmin, xmax, ymin, ymax of the soil


def _row_positions(spec: FieldSpec, rng: np.random.Generator, row: int) -> np.ndarray:
    sd = spec.spacing_sd_m[row % len(spec.spacing_sd_m)]
    gaps = spec.seed_spacing_m + rng.normal(0.0, sd, spec.plants_per_row - 1)
    gaps = np.clip(gaps, 0.25 * spec.seed_spacing_m, None)
    xs = np.concatenate([[0.0], np.cumsum(gaps)])
    return xs - xs.mean()


def _other_side(spec: FieldSpec, rng) -> int:
    """1 where a plant's first leaf is turned to the row's other side."""
    if spec.first_leaf_side == "one":
        return 0
    if spec.first_leaf_side == "either":
        return int(rng.integers(0, 2))
    raise ValueError(
        f"first_leaf_side must be 'one' or 'either', not {spec.first_leaf_side!r}"
    )


def _mark_doubles(plants: list[dict], half_spacing_m: float) -> None:
    """The paper's definition: plants of a row closer than half the seed spacing."""
    by_row: dict[int, list[dict]] = {}
    for p in plants:
        by_row.setdefault(p["row"], []).append(p)
    for row_plants in by_row.values():
        row_plants.sort(key=lambda p: p["x"])
        for a, b in zip(row_plants, row_plants[1:]):
            d = np.hypot(a["x"] - b["x"], a["y"] - b["y"])
            if d < half_spacing_m:
                b["double_of"] = a["double_of"] if a["double_of"] >= 0 else a["id"]


def make_field(spec: FieldSpec) -> Field:
    """Lay out the plot: rows, seeds (misses, doubles), plants, weeds, soil."""
    rng = np.random.default_rng(spec.seed)
    row_y = (np.arange(spec.n_rows) - (spec.n_rows - 1) / 2) * spec.row_spacing_m
    row_y = row_y + rng.normal(0, spec.row_offset_sd_m, spec.n_rows)
    row_tan = np.tan(np.radians(rng.normal(0, spec.row_angle_sd_deg, spec.n_rows)))
    raw: list[dict] = []
    for r in range(spec.n_rows):
        for x in _row_positions(spec, rng, r):
            if rng.random() < spec.miss_rate:
                continue
            seeds = [x]
            if rng.random() < spec.double_rate:
                seeds.append(
                    x
                    + rng.choice([-1, 1])
                    * rng.uniform(0.03, 0.42)
                    * spec.seed_spacing_m
                )
            for xs in seeds:
                y = row_y[r] + row_tan[r] * xs + rng.normal(0, spec.lateral_sd_m)
                raw.append({"row": r, "x": xs, "y": y, "id": -1, "double_of": -1})
    raw.sort(key=lambda p: (p["row"], p["x"]))
    for i, p in enumerate(raw):
        p["id"] = i
    _mark_doubles(raw, spec.seed_spacing_m / 2)

    xs_all = np.array([p["x"] for p in raw])
    half_len = (xs_all.max() - xs_all.min()) / 2 + spec.margin_m
    half_wid = (row_y.max() - row_y.min()) / 2 + spec.row_spacing_m / 2 + spec.margin_m
    extent = (-half_len, half_len, -half_wid, half_wid)

    slope = np.tan(np.radians(spec.slope_deg))
    slope_dir = rng.uniform(0, 2 * np.pi)
    waves = tuple(
        (
            spec.roughness_m * rng.uniform(0.4, 1.0),
            rng.uniform(1.0, 6.0) * rng.choice([-1, 1]),
            rng.uniform(1.0, 6.0) * rng.choice([-1, 1]),
            rng.uniform(0, 2 * np.pi),
        )
        for _ in range(4)
    )
    hole = None
    if spec.hole_radius_m > 0:
        # between two rows, away from the plot's edge
        gap = int(rng.integers(0, spec.n_rows - 1))
        hole = (rng.uniform(-0.5, 0.5) * half_len, (row_y[gap] + row_y[gap + 1]) / 2)
    ground = Ground(
        slope_xy=(slope * np.cos(slope_dir), slope * np.sin(slope_dir)),
        ridge_amplitude_m=spec.ridge_amplitude_m,
        row_spacing_m=spec.row_spacing_m,
        row0_y_m=float(row_y[0]),
        waves=waves,
        hole_xy_m=hole,
        hole_radius_m=spec.hole_radius_m,
    )

    lo, hi = spec.height_m
    # a stream of its own, so that drawing the side leaves the rest of the field as it was
    side_rng = np.random.default_rng([spec.seed, 0x1EAF])
    # heights vary smoothly along a row (soil, emergence) plus per-plant noise
    plants = []
    for p in raw:
        trend = 0.5 + 0.35 * np.sin(1.3 * p["x"] + 2.1 * p["row"] + spec.seed)
        h = lo + (hi - lo) * np.clip(trend + rng.normal(0, 0.2), 0, 1)
        lean = np.radians(rng.uniform(0, spec.lean_deg_max))
        lean_dir = rng.uniform(0, 2 * np.pi)
        z0 = float(ground.height(np.array(p["x"]), np.array(p["y"])))
        plants.append(
            Plant(
                plant_id=p["id"],
                row=p["row"],
                base_xyz_m=(float(p["x"]), float(p["y"]), z0),
                height_m=float(h),
                stalk_diameter_m=float(rng.uniform(*spec.stalk_diameter_m)),
                lean_xy=(
                    np.tan(lean) * np.cos(lean_dir),
                    np.tan(lean) * np.sin(lean_dir),
                ),
                leaf_azimuth_rad=float(
                    {"across": np.pi / 2, "along": 0.0}.get(spec.leaf_azimuth, 0.0)
                    + rng.normal(0, 0.6)
                    + np.pi * _other_side(spec, side_rng)
                ),
                double_of=p["double_of"],
            )
        )

    weeds = []
    n_weeds = rng.poisson(spec.weeds_per_m2 * (2 * half_len) * (2 * half_wid))
    while len(weeds) < n_weeds:
        x, y = rng.uniform(-half_len, half_len), rng.uniform(-half_wid, half_wid)
        if np.min(np.abs(row_y - y)) < 0.15:  # weeds grow between the rows
            continue
        z = float(ground.height(np.array(x), np.array(y)))
        weeds.append(Weed((x, y, z), float(rng.uniform(0.04, 0.16))))
    return Field(spec, tuple(plants), tuple(weeds), ground, tuple(row_y), extent)
