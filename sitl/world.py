"""The world a camera can see: a maize field filling a plot polygon, as meshes.

`field_for_plot` lays out the plants from the plot's own crop values (rows along
``row_azimuth_deg``, the row and seed spacing, misses and doubles, heights up to
``crop_height_m``, the stalk diameter) with `sitl.field`; `World` turns them into
triangles (a leaning, tapering stalk, arching ribbon leaves, the whorl, weeds, the
tilled soil, the grass around the plot) in ENU metres about the plot centre, and
knows each triangle's material. The same plot and seed give the same world.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mission.orbit import LocalFrame
from mission.plot import Plot
from sitl.field import Field, FieldSpec, Plant, make_field
from sitl.plot_family import FieldDay

SOIL, GRASS, STALK, LEAF, WEED, RESIDUE = 0, 1, 2, 3, 4, 5
KINDS = ("soil", "grass", "stalk", "leaf", "weed", "residue")
PLANT_KINDS = (STALK, LEAF)


def field_for_plot(
    plot: Plot, seed: int = 0, day: FieldDay | None = None
) -> tuple[Field, float]:
    """The field inside the plot, and the rows' azimuth (degrees from north)."""
    scene = day or FieldDay()
    lat0, lon0 = plot.centre_lat_lon_deg
    frame = LocalFrame(lat0, lon0)
    ring = np.array(
        [frame.to_local(lat, lon) for lon, lat in plot.boundary_lon_lat_deg[:-1]]
    )
    az = plot.row_azimuth_deg
    if az is None:  # rows along the polygon's longest edge
        edges = np.diff(np.vstack([ring, ring[:1]]), axis=0)
        e = edges[np.argmax(np.hypot(edges[:, 0], edges[:, 1]))]
        az = math.degrees(math.atan2(e[0], e[1])) % 180.0
    u, v = _axes(az)
    along, across = ring @ u, ring @ v
    length = float(along.max() - along.min())
    width = float(across.max() - across.min())
    n_rows = plot.rows or max(1, int(round(width / plot.row_spacing_m)))
    h = plot.crop_height_m or 2.2
    d = plot.stalk_diameter_m
    spec = FieldSpec(
        name=plot.name,
        n_rows=n_rows,
        row_spacing_m=plot.row_spacing_m,
        seed_spacing_m=plot.seed_spacing_m,
        plants_per_row=max(2, int((length - 0.4) / plot.seed_spacing_m)),
        height_m=(0.75 * h, h),
        stalk_diameter_m=(0.6 * d, d),
        miss_rate=scene.miss_rate,
        double_rate=scene.double_rate,
        spacing_sd_m=(0.15 * plot.seed_spacing_m,),
        lean_deg_max=6.0,
        weeds_per_m2=scene.weeds_per_m2,
        ridge_amplitude_m=0.02,
        slope_deg=0.8,
        margin_m=0.3,
        seed=seed,
    )
    return make_field(spec), float(az)


def _axes(az_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors (east, north) along the rows and across them (to their right)."""
    a = math.radians(az_deg)
    return np.array([math.sin(a), math.cos(a)]), np.array([math.cos(a), -math.sin(a)])


def _stalk(p: Plant, seg: int = 6, rings: int = 8):
    h, r0 = p.height_m * 0.92, p.stalk_diameter_m / 2
    z = np.linspace(0.0, h, rings)
    th = np.linspace(0, 2 * np.pi, seg, endpoint=False)
    r = r0 * (1 - 0.4 * z / h)
    base = np.array(p.base_xyz_m)
    c = base[None, :] + np.outer(z, [p.lean_xy[0], p.lean_xy[1], 1.0])
    verts = c[:, None, :] + np.stack(
        [r[:, None] * np.cos(th), r[:, None] * np.sin(th), np.zeros((rings, seg))],
        axis=-1,
    )
    return verts.reshape(-1, 3), _strip_faces(rings, seg, closed=True)


def _strip_faces(n_along: int, n_across: int, closed: bool) -> np.ndarray:
    faces = []
    cols = n_across if closed else n_across - 1
    for i in range(n_along - 1):
        for j in range(cols):
            a, b = i * n_across + j, i * n_across + (j + 1) % n_across
            c, d = a + n_across, b + n_across
            faces += [(a, b, d), (a, d, c)]
    return np.array(faces, dtype=np.int32)


def _leaves(p: Plant, fld: Field, rng, steps: int = 10):
    """Ribbons that rise from their node, arch and droop (as sitl.field_cloud)."""
    h = p.height_m
    base = np.array(p.base_xyz_m)
    lean = np.array([p.lean_xy[0], p.lean_xy[1], 0.0])
    n_leaves = int(np.clip(round(h / 0.12), 4, 14))
    weights = np.sin(np.pi * (np.arange(n_leaves) + 1) / (n_leaves + 1)) + 0.3
    width_max = float(np.clip(0.08 * np.sqrt(h / 0.8), 0.02, 0.1))
    verts, faces = [], []
    s = np.linspace(0.0, 1.0, steps)
    for i in range(n_leaves):
        node = h * (0.1 + 0.7 * i / max(n_leaves - 1, 1))
        az = p.leaf_azimuth_rad + i * np.pi + rng.normal(0, 0.35)
        length = (
            fld.spec.leaf_length_factor * h * (0.55 + 0.45 * weights[i] / weights.max())
        )
        rise = np.radians(rng.uniform(35, 65))
        droop = np.sin(rise) * rng.uniform(0.8, 1.5)
        peak = length * np.sin(rise) ** 2 / (4 * droop)
        if node + peak > h - 0.02:
            length *= max(h - 0.02 - node, 0.01) / peak
        half = 0.5 * width_max * np.sin(np.pi * np.clip(s, 0.05, 1)) ** 0.6
        reach = length * np.cos(rise) * s + 0.35 * length * s**2
        zl = node + length * (np.sin(rise) * s - droop * s * s)
        d = np.array([np.cos(az), np.sin(az), 0.0])
        e = np.array([-d[1], d[0], 0.0])
        axis = base + lean * node
        mid = axis + reach[:, None] * d
        mid[:, 2] = base[2] + zl
        floor = fld.ground.height(mid[:, 0], mid[:, 1]) + 0.005
        mid[:, 2] = np.maximum(mid[:, 2], floor)
        ribbon = np.stack([mid - half[:, None] * e, mid + half[:, None] * e], axis=1)
        faces.append(_strip_faces(steps, 2, closed=False) + sum(len(v) for v in verts))
        verts.append(ribbon.reshape(-1, 3))
    # the whorl: a narrow upright cone at the top
    top = base + lean * h * 0.82 + np.array([0, 0, h * 0.82])
    th = np.linspace(0, 2 * np.pi, 6, endpoint=False)
    rr = 0.015 + 0.03 * h
    ring = top + np.stack([rr * np.cos(th), rr * np.sin(th), np.zeros(6)], axis=1)
    apex = base + lean * h + np.array([0, 0, h])
    k0 = sum(len(v) for v in verts)
    verts.append(np.vstack([ring, apex]))
    faces.append(np.array([(k0 + j, k0 + (j + 1) % 6, k0 + 6) for j in range(6)]))
    return np.vstack(verts), np.vstack(faces).astype(np.int32)


def _soil(fld: Field):
    """The tilled soil as a height grid. Its finest relief is the tillage ridge,
    one period per row spacing; twelve samples a period keep the grid within 3.5 %
    of the ridge's amplitude (under a millimetre for a 2 cm ridge)."""
    step_m = min(0.06, fld.spec.row_spacing_m / 12)
    x0, x1, y0, y1 = fld.extent_m
    xs = np.arange(x0 - 0.6, x1 + 0.6 + 1e-9, step_m)
    ys = np.arange(y0 - 0.6, y1 + 0.6 + 1e-9, step_m)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    gz = fld.ground.height(gx, gy)
    verts = np.stack([gx, gy, gz], axis=-1).reshape(-1, 3)
    return verts, _strip_faces(len(xs), len(ys), closed=False)


def _residue(fld: Field, cover: float, rng):
    """Last season's crop on the soil: flat straws 1-2.5 cm wide and 8-30 cm long,
    lying any way, enough of them to cover ``cover`` of the soil."""
    if cover <= 0:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int32)
    x0, x1, y0, y1 = fld.extent_m
    w = rng.uniform(0.01, 0.025, 100_000)
    ln = rng.uniform(0.08, 0.30, 100_000)
    n = int(np.searchsorted(np.cumsum(w * ln), cover * (x1 - x0) * (y1 - y0)))
    w, ln = w[: n + 1], ln[: n + 1]
    cx, cy = rng.uniform(x0, x1, len(w)), rng.uniform(y0, y1, len(w))
    th = rng.uniform(0, np.pi, len(w))
    d = np.stack([np.cos(th), np.sin(th)], axis=1)
    e = np.stack([-d[:, 1], d[:, 0]], axis=1)
    c = np.stack([cx, cy], axis=1)
    corners = [
        c + s * ln[:, None] / 2 * d + t * w[:, None] / 2 * e
        for s, t in ((-1, -1), (1, -1), (1, 1), (-1, 1))
    ]
    xy = np.stack(corners, axis=1).reshape(-1, 2)
    z = fld.ground.height(xy[:, 0], xy[:, 1]) + 0.003  # lying on the clods
    k = 4 * np.arange(len(w))[:, None]
    faces = np.concatenate([k + [0, 1, 2], k + [0, 2, 3]]).astype(np.int32)
    return np.column_stack([xy, z]), faces


def _weeds(fld: Field):
    verts, faces = [], []
    for w in fld.weeds:
        c = np.array(w.xyz_m)
        th = np.linspace(0, 2 * np.pi, 5, endpoint=False)
        r = 0.6 * w.height_m
        ring = c + np.stack([r * np.cos(th), r * np.sin(th), np.full(5, 0.01)], axis=1)
        apex = c + np.array([0, 0, w.height_m])
        k0 = sum(len(v) for v in verts)
        verts.append(np.vstack([ring, apex]))
        faces.append(np.array([(k0 + j, k0 + (j + 1) % 5, k0 + 5) for j in range(5)]))
    if not verts:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int32)
    return np.vstack(verts), np.vstack(faces).astype(np.int32)


@dataclass
class Mesh:
    vertices_enu_m: np.ndarray  # (N, 3) float32
    triangles: np.ndarray  # (M, 3) int32
    kind: int
    tint: np.ndarray  # (M,) per-triangle brightness (plants vary)
    # per vertex: metres above its plant's base (how far the wind moves it, in
    # units of the scene's sway) and the plant's phase in a gust; 0 off the plants
    sway_m: np.ndarray | None = None
    phase: np.ndarray | None = None


class World:
    """The field's meshes in ENU metres about the plot centre, and the ray caster."""

    def __init__(
        self,
        plot: Plot,
        seed: int = 0,
        days_after_planting: float | None = None,
        day: FieldDay | None = None,
    ):
        self.plot, self.seed = plot, seed
        self.day = day or FieldDay()
        self.field, self.azimuth_deg = field_for_plot(plot, seed, self.day)
        if days_after_planting is not None:  # the same plot on that day
            from sitl.season import grow, season_spec

            self.field = grow(
                make_field(season_spec(self.field.spec)), days_after_planting
            )
        self.frame = LocalFrame(*plot.centre_lat_lon_deg)
        u, v = _axes(self.azimuth_deg)
        self._m = np.array([[u[0], v[0], 0], [u[1], v[1], 0], [0, 0, 1]])  # plot -> ENU
        self.meshes = self._build(np.random.default_rng(seed + 101))
        self._scene = None

    def to_enu(self, xyz_plot) -> np.ndarray:
        return np.asarray(xyz_plot, float) @ self._m.T

    def _build(self, rng) -> list[Mesh]:
        fld = self.field
        out = []
        stalks = [_stalk(p) for p in fld.plants]
        leaves = [_leaves(p, fld, rng) for p in fld.plants]
        phases = rng.uniform(0, 2 * np.pi, len(fld.plants))
        for parts, kind in ((stalks, STALK), (leaves, LEAF)):
            m = self._merge(parts, kind, rng)
            m.sway_m = np.concatenate(
                [v[:, 2] - p.base_xyz_m[2] for (v, _), p in zip(parts, fld.plants)]
            ).astype(np.float32)
            m.phase = np.concatenate(
                [np.full(len(v), ph) for (v, _), ph in zip(parts, phases)]
            ).astype(np.float32)
            out.append(m)
        out.append(self._merge([_soil(fld)], SOIL, rng, vary=0.0))
        out.append(self._merge([_weeds(fld)], WEED, rng))
        res = _residue(
            fld, self.day.residue_cover, np.random.default_rng(self.seed + 7)
        )
        out.append(self._merge([res], RESIDUE, rng))
        sx, sy = fld.ground.slope_xy
        g = 150.0
        corners = np.array([[-g, -g], [g, -g], [g, g], [-g, g]], float)
        z = corners @ np.array([sx, sy]) - 0.03
        grass = (
            np.column_stack([corners, z]),
            np.array([[0, 1, 2], [0, 2, 3]], np.int32),
        )
        out.append(self._merge([grass], GRASS, rng, vary=0.0, in_plot_frame=True))
        return out

    def _merge(self, parts, kind, rng, vary=0.15, in_plot_frame=True) -> Mesh:
        verts, faces, tints, k = [], [], [], 0
        for v, f in parts:
            if len(f) == 0:
                continue
            verts.append(v)
            faces.append(f + k)
            tints.append(
                np.full(len(f), 1.0 + rng.normal(0, vary)) if vary else np.ones(len(f))
            )
            k += len(v)
        if not verts:
            return Mesh(
                np.zeros((0, 3), np.float32),
                np.zeros((0, 3), np.int32),
                kind,
                np.ones(0),
            )
        v = np.vstack(verts)
        if in_plot_frame:
            v = self.to_enu(v)
        return Mesh(
            v.astype(np.float32),
            np.vstack(faces).astype(np.int32),
            kind,
            np.concatenate(tints).astype(np.float32),
        )

    @property
    def scene(self):
        """open3d's RaycastingScene (built on first use; geometry id = mesh index)."""
        if self._scene is None:
            import open3d as o3d

            sc = o3d.t.geometry.RaycastingScene()
            for m in self.meshes:
                if len(m.triangles):
                    sc.add_triangles(
                        o3d.core.Tensor(m.vertices_enu_m),
                        o3d.core.Tensor(m.triangles.astype(np.uint32)),
                    )
            self._scene = sc
            self._geom_index = [
                i for i, m in enumerate(self.meshes) if len(m.triangles)
            ]
        return self._scene

    def mesh_of_geometry(self, geometry_id: int) -> Mesh:
        _ = self.scene  # builds the index of geometries
        return self.meshes[self._geom_index[geometry_id]]

    def truth_rows(self) -> list[dict]:
        """truth.csv's rows: stem bases in ENU metres about the plot centre."""
        rows = []
        for p in self.field.plants:
            e, n, z = self.to_enu(p.base_xyz_m)
            rows.append(
                {
                    "plant_id": p.plant_id,
                    "row": p.row,
                    "x": e,
                    "y": n,
                    "z": z,
                    "height_m": p.height_m,
                    "double_of": p.double_of,
                }
            )
        return rows


def write_truth(world: World, sd_card) -> dict:
    """The world's truth on the simulated SD card, in `truth/`: truth.csv (ENU
    metres about the plot centre, DESIGN's columns) and truth.geojson (WGS84 Points
    with plant_id, row, height_m, double_of). Not camera data: the simulator's."""
    import json
    from pathlib import Path

    from processing.atomic import write_text
    from sitl.field_io import truth_csv

    out = Path(sd_card) / "truth"
    rows = world.truth_rows()
    feats = []
    for r in rows:
        lat, lon = world.frame.to_geo(r["x"], r["y"])
        feats.append(
            {
                "type": "Feature",
                "geometry": {
                    "type": "Point",
                    "coordinates": [round(lon, 9), round(lat, 9)],
                },
                "properties": {
                    "plant_id": r["plant_id"],
                    "row": r["row"],
                    "height_m": round(r["height_m"], 4),
                    "double_of": r["double_of"],
                },
            }
        )
    doc = {
        "type": "FeatureCollection",
        "name": f"{world.plot.name} truth",
        "features": feats,
    }
    return {
        "truth_csv": write_text(out / "truth.csv", truth_csv(rows)),
        "truth_geojson": write_text(out / "truth.geojson", json.dumps(doc) + "\n"),
    }
