"""A point cloud of a simulated field, as hard as a real SfM reconstruction.

Thin stalks barely reconstructed and with gaps, arching leaves that overlap the
neighbours and the next row, leaning stalks, holes in plants, measurement noise,
floating outliers and blobs, slope and tillage ridges, a patch of mismatched points,
colours as a camera sees them. Seeded: the same spec gives the same cloud.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sitl.field import Field, Plant

SOIL_RGB = np.array([112.0, 88.0, 64.0])
LEAF_RGB = np.array([58.0, 122.0, 44.0])
STALK_RGB = np.array([128.0, 150.0, 72.0])
WEED_RGB = np.array([84.0, 140.0, 36.0])


@dataclass(frozen=True)
class SampledCloud:
    """The cloud in its own frame and units, and its truth in the same frame."""

    xyz: np.ndarray  # (N, 3) float64, cloud units
    rgb: np.ndarray  # (N, 3) uint8
    truth: list[dict]  # truth.csv rows: x, y, z in cloud units, height_m in metres
    plot_to_cloud: np.ndarray  # 4x4: plot-frame metres -> cloud units


def plot_to_cloud_matrix(fld: Field) -> np.ndarray:
    s = fld.spec
    c, sn = np.cos(s.rotation_rad), np.sin(s.rotation_rad)
    rz = np.array([[c, -sn, 0], [sn, c, 0], [0, 0, 1.0]])
    t = np.radians(s.tilt_deg)
    rx = np.array([[1, 0, 0], [0, np.cos(t), -np.sin(t)], [0, np.sin(t), np.cos(t)]])
    m = np.eye(4)
    m[:3, :3] = s.units_per_m * (rx @ rz)
    m[:3, 3] = s.offset
    return m


def _shade(
    base: np.ndarray, n: int, rng, spread: float, light: np.ndarray | None = None
):
    f = rng.uniform(1 - spread, 1 + spread, (n, 1))
    if light is not None:
        f = f * light[:, None]
    return np.clip(base * f + rng.normal(0, 6, (n, 3)), 0, 255)


def _keep_with_gaps(u: np.ndarray, rng, rate: float) -> np.ndarray:
    """Drop a random patch of a part's parameter range (holes in plants)."""
    keep = np.ones(u.shape, dtype=bool)
    if rng.random() < rate:
        a = rng.uniform(0, 0.8)
        keep &= ~((u > a) & (u < a + rng.uniform(0.1, 0.3)))
    return keep


def _sample_plant(p: Plant, n: int, fld: Field, rng) -> tuple[np.ndarray, np.ndarray]:
    spec = fld.spec
    h = p.height_m
    base = np.array(p.base_xyz_m)
    lean = np.array([p.lean_xy[0], p.lean_xy[1], 0.0])
    parts_xyz, parts_rgb = [], []
    occl = 0.3 if h > 0.45 else 0.6  # lower parts of tall plants are seen less

    # stalk: a leaning, tapering cylinder, barely reconstructed
    n_stalk = int(n * 0.12 * spec.stalk_visibility / 0.25)
    u = rng.random(n_stalk)
    keep = (rng.random(n_stalk) < occl + (1 - occl) * u) & _keep_with_gaps(
        u, rng, spec.plant_hole_rate
    )
    keep &= u * 0.92 * h >= spec.stalk_hidden_below_m
    if spec.stalk_patch_rate and rng.random() < spec.stalk_patch_rate:
        # only a few short stretches of this stalk were reconstructed
        starts = rng.uniform(0, 1, 3)
        keep &= np.any(np.abs(u[:, None] - starts[None, :]) < 0.06, axis=1)
    u = u[keep]
    z = u * 0.92 * h
    th = rng.uniform(0, 2 * np.pi, u.size)
    r = p.stalk_diameter_m / 2 * (1 - 0.4 * u)
    pts = base + lean * z[:, None]
    pts[:, 0] += r * np.cos(th)
    pts[:, 1] += r * np.sin(th)
    pts[:, 2] += z
    parts_xyz.append(pts)
    parts_rgb.append(_shade(STALK_RGB, u.size, rng, 0.15, 0.7 + 0.4 * u))

    # whorl at the top: narrow upright young leaves reaching the plant's height
    n_top = int(n * 0.08)
    u = np.sqrt(rng.random(n_top))
    z = h * (0.82 + 0.18 * u)
    rad = (1 - u) * (0.015 + 0.03 * h) * np.sqrt(rng.random(n_top))
    th = rng.uniform(0, 2 * np.pi, n_top)
    pts = base + lean * z[:, None]
    pts[:, 0] += rad * np.cos(th)
    pts[:, 1] += rad * np.sin(th)
    pts[:, 2] = base[2] + z
    parts_xyz.append(pts)
    parts_rgb.append(_shade(LEAF_RGB * 1.1, n_top, rng, 0.12))

    # leaves: alternate sides, rise from their node then arch and droop
    if spec.leaf_count is None:
        n_leaves = int(np.clip(round(h / 0.065), 3, 13))
    else:
        n_leaves = int(rng.integers(spec.leaf_count[0], spec.leaf_count[1] + 1))
    n_leaf_pts = max(n - n_stalk - n_top, 0)
    weights = np.sin(np.pi * (np.arange(n_leaves) + 1) / (n_leaves + 1)) + 0.3
    counts = rng.multinomial(n_leaf_pts, weights / weights.sum())
    width_max = float(np.clip(0.07 * np.sqrt(h / 0.8), 0.015, 0.08))
    for i, m in enumerate(counts):
        node = h * (0.08 + 0.72 * i / max(n_leaves - 1, 1))
        if spec.leaf_azimuth == "fan":
            az = rng.uniform(0, 2 * np.pi)
        else:
            az = p.leaf_azimuth_rad + i * np.pi + rng.normal(0, 0.35)
        length = (
            spec.leaf_length_factor * h * (0.55 + 0.45 * weights[i] / weights.max())
        )
        rise = np.radians(rng.uniform(*spec.leaf_rise_deg))
        droop = np.sin(rise) * rng.uniform(*spec.leaf_droop)
        peak = length * np.sin(rise) ** 2 / (4 * droop)
        if node + peak > h - 0.02:  # a leaf never overtops its plant
            length *= max(h - 0.02 - node, 0.01) / peak
        s = rng.random(m)
        s = s[
            (rng.random(m) < occl + (1 - occl) * (node / h))
            & _keep_with_gaps(s, rng, spec.plant_hole_rate)
        ]
        t = (
            rng.uniform(-0.5, 0.5, s.size)
            * width_max
            * np.sin(np.pi * np.clip(s, 0.05, 1)) ** 0.6
        )
        reach = length * np.cos(rise) * s + 0.35 * length * s**2
        zl = node + length * (np.sin(rise) * s - droop * s * s)
        d = np.array([np.cos(az), np.sin(az)])
        e = np.array([-d[1], d[0]])
        axis = base + lean * node
        pts = np.empty((s.size, 3))
        pts[:, 0] = axis[0] + reach * d[0] + t * e[0]
        pts[:, 1] = axis[1] + reach * d[1] + t * e[1]
        # a drooping tip rests on the soil, never under it
        floor = fld.ground.height(pts[:, 0], pts[:, 1]) + 0.005
        pts[:, 2] = np.maximum(base[2] + zl, floor)
        parts_xyz.append(pts)
        light = 0.65 + 0.5 * np.clip(zl / h, 0, 1)
        parts_rgb.append(_shade(LEAF_RGB, s.size, rng, 0.12, light))
    return np.concatenate(parts_xyz), np.concatenate(parts_rgb)


def _sample_soil(fld: Field, n: int, rng) -> tuple[np.ndarray, np.ndarray]:
    spec = fld.spec
    x0, x1, y0, y1 = fld.extent_m
    xs, ys = [], []
    canopy = np.clip(np.mean(spec.height_m) / 0.8, 0.2, 1.0)
    while sum(len(a) for a in xs) < n:
        m = int((n - sum(len(a) for a in xs)) * 1.8) + 100
        x, y = rng.uniform(x0, x1, m), rng.uniform(y0, y1, m)
        # canopy occludes the soil along the rows; the hole holds few points
        dy = np.min(np.abs(np.asarray(fld.row_y_m)[:, None] - y[None, :]), axis=0)
        keep = rng.random(m) > 0.6 * canopy * np.exp(-((dy / 0.18) ** 2))
        keep &= ~fld.ground.in_hole(x, y) | (rng.random(m) < 0.3)
        xs.append(x[keep])
        ys.append(y[keep])
    x, y = np.concatenate(xs)[:n], np.concatenate(ys)[:n]
    hole = fld.ground.in_hole(x, y)
    z = fld.ground.height(x, y) + rng.normal(0, spec.noise_m * 0.8, x.size)
    z[hole] -= rng.uniform(0.04, 0.2, hole.sum())  # mismatched points, a 'hole'
    rgb = _shade(SOIL_RGB, x.size, rng, 0.18)
    rgb[hole] *= 0.6
    return np.column_stack([x, y, z]), rgb


def _sample_weeds(fld: Field, rng) -> tuple[np.ndarray, np.ndarray]:
    pts = []
    for w in fld.weeds:
        k = int(rng.integers(80, 600))
        r = w.height_m * 0.8 * np.sqrt(rng.random(k))
        th = rng.uniform(0, 2 * np.pi, k)
        z = w.height_m * (1 - (r / (w.height_m * 0.8)) ** 2) * rng.uniform(0.3, 1.0, k)
        pts.append(
            np.column_stack(
                [
                    w.xyz_m[0] + r * np.cos(th),
                    w.xyz_m[1] + r * np.sin(th),
                    w.xyz_m[2] + z,
                ]
            )
        )
    if not pts:
        return np.empty((0, 3)), np.empty((0, 3))
    xyz = np.concatenate(pts)
    return xyz, _shade(WEED_RGB, len(xyz), rng, 0.2)


def _sample_outliers(fld: Field, n: int, rng) -> tuple[np.ndarray, np.ndarray]:
    x0, x1, y0, y1 = fld.extent_m
    hmax = fld.spec.height_m[1]
    xyz = np.column_stack(
        [
            rng.uniform(x0, x1, n),
            rng.uniform(y0, y1, n),
            rng.uniform(-0.3, 1.6 * hmax + 0.2, n),
        ]
    )
    blobs = []
    for _ in range(fld.spec.blob_count):
        c = [
            rng.uniform(x0, x1),
            rng.uniform(y0, y1),
            rng.uniform(0.1, 1.5 * hmax + 0.2),
        ]
        blobs.append(c + rng.normal(0, 0.02, (int(rng.integers(50, 300)), 3)))
    if blobs:
        xyz = np.concatenate([*blobs, xyz])[: max(n, 0)]
    rgb = np.repeat(rng.uniform(90, 230, (len(xyz), 1)), 3, axis=1) + rng.normal(
        0, 10, (len(xyz), 3)
    )
    return xyz, np.clip(rgb, 0, 255)


def _crop_x(fld: Field) -> tuple[float, float]:
    """The cloud's extent along the rows: all of it, or cut into the rows' ends."""
    if fld.spec.edge_crop_m <= 0:
        return -np.inf, np.inf
    xs = np.array([p.base_xyz_m[0] for p in fld.plants])
    c = fld.spec.edge_crop_m
    return float(xs.min() + c), float(xs.max() - c)


def _tof_effects(fld: Field, xyz, rgb, n_plant: int, rng):
    """Range noise along the view ray, and flying pixels: points smeared from a
    plant's edge towards the background behind it along the ray."""
    spec = fld.spec
    if not (spec.range_noise_m or spec.flying_pixel_fraction):
        return xyz, rgb
    # the sensor looks down at 45 degrees across the rows (+y), as a robot's
    # camera between two rows does
    ray = np.array([0.0, np.sqrt(0.5), -np.sqrt(0.5)])
    if spec.range_noise_m:
        xyz = xyz + rng.normal(0, spec.range_noise_m, (len(xyz), 1)) * ray
    k = int(spec.flying_pixel_fraction * len(xyz))
    if k and n_plant:
        src = rng.integers(0, n_plant, k)
        p = xyz[src]
        depth = np.maximum(p[:, 2] - fld.ground.height(p[:, 0], p[:, 1]), 0.0)
        t = rng.random(k) * depth / np.sqrt(0.5)  # anywhere down to the soil behind
        fly = p + t[:, None] * ray
        xyz = np.concatenate([xyz, fly])
        rgb = np.concatenate([rgb, rgb[src]])
    return xyz, rgb


def _thin_weeds(xyz, rgb, fld: Field, budget: int, plant_area: float, rng):
    """Weeds take at most their share of the non-soil points, by the same
    height-squared measure the plants' points are shared by: a sparse cloud
    thins every plant alike, where a weed's fixed count of points would leave the
    crop without any (a cloud of 100 k points with 7 weeds per square metre)."""
    area = sum(w.height_m**2 for w in fld.weeds)
    cap = int(max(budget, 0) * area / max(area + plant_area, 1e-12))
    if len(xyz) <= cap:
        return xyz, rgb
    keep = rng.choice(len(xyz), cap, replace=False)
    return xyz[keep], rgb[keep]


def sample_cloud(fld: Field) -> SampledCloud:
    """Sample the field's cloud, transform it into the cloud frame, shuffle it."""
    spec = fld.spec
    rng = np.random.default_rng(spec.seed + 1)
    n_out = int(spec.n_points * spec.outlier_fraction)
    n_soil = int(spec.n_points * spec.soil_fraction)  # the plants' share is the rest
    weeds_xyz, weeds_rgb = _sample_weeds(fld, rng)
    area = np.array([p.height_m**2 for p in fld.plants])
    weeds_xyz, weeds_rgb = _thin_weeds(
        weeds_xyz, weeds_rgb, fld, spec.n_points - n_soil - n_out, area.sum(), rng
    )
    n_plants = max(spec.n_points - n_soil - n_out - len(weeds_xyz), 0)
    per_plant = rng.multinomial(n_plants, area / area.sum()) if len(area) else []
    xyz_parts, rgb_parts = [], []
    for p, k in zip(fld.plants, per_plant):
        xyz, rgb = _sample_plant(p, int(k), fld, rng)
        xyz_parts.append(xyz + rng.normal(0, spec.noise_m, xyz.shape))
        rgb_parts.append(rgb)
    if len(weeds_xyz):
        xyz_parts.append(weeds_xyz + rng.normal(0, spec.noise_m, weeds_xyz.shape))
        rgb_parts.append(weeds_rgb)
    # the soil makes up the rest, so the cloud has the points asked for
    n_soil = max(spec.n_points - n_out - sum(len(x) for x in xyz_parts), 0)
    for sampler, n in ((_sample_soil, n_soil), (_sample_outliers, n_out)):
        xyz, rgb = sampler(fld, n, rng)
        xyz_parts.append(xyz)
        rgb_parts.append(rgb)
    n_plant_pts = sum(len(x) for x in xyz_parts[: len(fld.plants)])
    xyz = np.concatenate(xyz_parts)
    rgb = np.concatenate(rgb_parts).astype(np.uint8)
    xyz, rgb = _tof_effects(fld, xyz, rgb, n_plant_pts, rng)
    keep = np.ones(len(xyz), dtype=bool)
    if spec.soil_cut_m is not None:  # a cropped or TLS cloud: the soil taken away
        keep &= xyz[:, 2] - fld.ground.height(xyz[:, 0], xyz[:, 1]) > spec.soil_cut_m
    x_lo, x_hi = _crop_x(fld)
    keep &= (xyz[:, 0] >= x_lo) & (xyz[:, 0] <= x_hi)
    xyz, rgb = xyz[keep], rgb[keep]
    order = rng.permutation(len(xyz))
    m = plot_to_cloud_matrix(fld)
    xyz = xyz[order] @ m[:3, :3].T + m[:3, 3]
    truth = []
    for p in fld.plants:
        if not x_lo <= p.base_xyz_m[0] <= x_hi:
            continue  # cut off with the plot's edge
        b = m[:3, :3] @ np.array(p.base_xyz_m) + m[:3, 3]
        truth.append(
            {
                "plant_id": p.plant_id,
                "row": p.row,
                "x": b[0],
                "y": b[1],
                "z": b[2],
                "height_m": p.height_m,
                "double_of": p.double_of,
            }
        )
    return SampledCloud(xyz=xyz, rgb=rgb[order], truth=truth, plot_to_cloud=m)
