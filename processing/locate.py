"""The locate stage: a cloud file in, the plant map files out.

main(config, cloud_path, out_dir) -> {"plants_csv": ..., "summary": ..., ...}
"""

from __future__ import annotations

import contextlib
import logging
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from processing import plantmap_io, report, selfcheck
from processing.atomic import write_text
from processing.cloud import GeoReference
from processing.cloud_io import read_cloud
from processing.errors import LocateError
from processing.localization.config import LocateConfig
from processing.localization.density_method import locate as locate_density
from processing.localization.voting_method import locate as locate_voting
from processing.plants import PlantMap

log = logging.getLogger("processing.locate")
METHODS = {"voting": locate_voting, "density": locate_density}
AUTO_LOW_SHARE = 0.08  # of the plant points in the canopy's lowest quarter


def choose_method(cloud, cfg: LocateConfig) -> tuple[str, str]:
    """``--method auto``'s first look: cylinder votes need stalks in the cloud.
    Where the plant points reach down to the soil (a close-range or ToF cloud: at
    least AUTO_LOW_SHARE of them in the canopy's lowest quarter) the voting method
    is used; where the plants are seen as leaves from above (the video's dense
    cloud from altitude: a few per cent) density is tried beside it (locate_auto).
    Returns the method and why, on a sample of the cloud."""
    from processing.localization import field_frame as ff

    sample = cloud.xyz[:: max(1, len(cloud) // 300_000)]

    def low_share(_, c):
        rng = np.random.default_rng(c.seed)
        plane, rs, rot, upm = ff.find_frame(sample, c, rng, ff.StageTimer())
        al, _, row_y = ff.align(sample, plane, rs, rot, upm)
        sl = ff.separate_soil(al, c, rng, row_y)
        return float(np.mean(sl.plants_xyz[:, 2] < 0.25 * sl.canopy_m))

    low = ff.soil_fallback(low_share, None, cfg)
    if low >= AUTO_LOW_SHARE:
        return (
            "voting",
            f"auto: voting ({100 * low:.0f} % of the plant points low down: stalks resolved)",
        )
    return "density", (
        f"auto: density (only {100 * low:.1f} % of the plant points low down: "
        "stalks not resolved)"
    )


def locate_auto(cloud, cfg: LocateConfig, progress=None) -> tuple[PlantMap, str, str]:
    """``--method auto``: voting where the stalks are in the cloud (choose_method).
    Where they look unresolved, both methods map the cloud and the map that stands
    nearer to what the planter sowed is kept (selfcheck.disagreement): votes can
    still hold where few points lie low down, and density maxima double plants
    where a plant's leaves make several. Returns the map, its method and why."""
    method, why = choose_method(cloud, cfg)
    if method == "voting":
        return (
            METHODS["voting"](cloud, cfg.with_(method="voting"), progress),
            method,
            why,
        )
    maps, notes, failure = {}, [], None
    for m in ("voting", "density"):
        try:
            maps[m] = METHODS[m](cloud, cfg.with_(method=m), progress)
        except LocateError as exc:
            notes.append(f"{m} gave no map ({exc})")
            failure = exc
    if not maps:
        raise failure
    score = {
        m: selfcheck.disagreement(
            selfcheck.check(pm, cfg.seed_spacing_m, cfg.row_spacing_m)
        )
        for m, pm in maps.items()
    }
    best = min(score, key=score.get)
    notes += [f"{m} off the planter by {v:.2f}" for m, v in score.items()]
    return maps[best], best, f"{why}; both tried, {best} kept ({', '.join(notes)})"


def georeference(pm: PlantMap, ref: GeoReference) -> PlantMap:
    """Attach lat/lon to each plant and the rows' compass bearing."""
    if not pm.plants:
        return pm
    from processing import georef  # pyproj: only for georeferenced clouds

    xyz = np.array([[p.x, p.y, p.z] for p in pm.plants])
    ll = georef.to_lat_lon(xyz, ref)
    plants = tuple(
        replace(p, lat=float(a), lon=float(b)) for p, (a, b) in zip(pm.plants, ll)
    )
    d = pm.frame.rotation[0]  # row direction in the cloud frame: x east, y north
    azimuth = float(np.degrees(np.arctan2(d[0], d[1])) % 180.0)
    return replace(pm, plants=plants, row_azimuth_deg=azimuth)


def main(
    cfg: LocateConfig,
    cloud_path: Path,
    out_dir: Path,
    *,
    origin: tuple | None = None,
    drop_invalid: bool = False,
    picture: bool = True,
    progress=None,
) -> dict[str, Path]:
    """Locate the plants of ``cloud_path`` and write the plant map into ``out_dir``.

    The picture is drawn by a worker process that starts (and imports matplotlib) on
    the second core while this one reads the cloud and locates the plants.
    """
    cfg.validate()
    if cfg.method not in (*METHODS, "auto"):
        raise LocateError(
            f"--method must be one of {', '.join(METHODS)} or auto, got {cfg.method!r}"
        )
    log.info("locate %s with %s", cloud_path, cfg)
    with contextlib.ExitStack() as stack:
        painter = stack.enter_context(report.painter()) if picture else None
        return _run(
            cfg,
            Path(cloud_path),
            Path(out_dir),
            origin,
            drop_invalid,
            painter,
            progress,
        )


def _run(cfg, cloud_path: Path, out_dir: Path, origin, drop_invalid, painter, progress):
    t0 = time.perf_counter()
    if progress:
        progress("read", -1, 0)
    cloud = read_cloud(cloud_path, drop_invalid=drop_invalid)
    t_read = time.perf_counter() - t0
    if origin is not None:
        cloud = replace(cloud, georef=GeoReference(origin_lat_lon_alt=tuple(origin)))
    if cfg.units == "auto" and cloud.georef is not None:
        from processing import georef  # pyproj: only for georeferenced clouds

        if georef.is_metric(cloud.georef):
            # a georeferenced cloud's units are its CRS's: its rows, which stray
            # 1-3 % from the planter's spacing over a few rows, would rescale
            # every height by as much
            log.info("units: the cloud is georeferenced in metres; read in metres")
            cfg = replace(cfg, units="m")
    chosen = None
    if cfg.method == "auto":
        pm, method, chosen = locate_auto(cloud, cfg, progress)
        log.info("%s", chosen)
        cfg = replace(cfg, method=method)
    else:
        pm = METHODS[cfg.method](cloud, cfg, progress=progress)
    for note in pm.stats.get("rows_refitted", []):
        log.info(
            "rows refitted on the sure plants: turned %.2f deg, scale %+.1f %%",
            note["turned_deg"],
            100 * note["scale_change"],
        )
    pm.stats["self_check"] = selfcheck.check(pm, cfg.seed_spacing_m, cfg.row_spacing_m)
    for w in pm.stats["self_check"]["warnings"]:
        log.warning("self-check: %s", w)
    if chosen:
        pm.stats["method_choice"] = chosen
    if cloud.georef is not None:
        pm = georeference(pm, cloud.georef)
        if cfg.row_azimuth_deg is not None and pm.row_azimuth_deg is not None:
            longest = max((r.length_m for r in pm.rows), default=0.0)
            w = selfcheck.row_angle_warning(
                pm.row_azimuth_deg, cfg.row_azimuth_deg, longest, cfg.seed_spacing_m
            )
            if w:
                log.warning("self-check: %s", w)
                pm.stats["self_check"]["warnings"].append(w)
    pm.stats["timings_s"] = {"read": round(t_read, 4), **pm.stats["timings_s"]}
    final_dir = out_dir
    out_dir = _staging(final_dir)  # the map's files go into place together
    written = {}
    t1 = time.perf_counter()
    if progress:
        progress("write", -1, 0)
    pending = None
    if painter is not None:
        title = f"{cloud_path.name}: {len(pm.plants)} plants"
        pending = painter.paint(out_dir / "report.png", pm, title)
    if cloud.georef is not None:
        written["plants_geojson"] = write_text(
            out_dir / "plants.geojson", plantmap_io.plants_geojson(pm)
        )
    if pending is not None:
        written["report"] = pending.result()
    if pm.profile is not None:  # the height profile along each row
        written["height_profile"] = write_text(
            out_dir / "height_profile.csv", plantmap_io.height_profile_csv(pm)
        )
        if painter is not None:
            written["height_profile_png"] = painter.paint_profile(
                out_dir / "height_profile.png", pm
            ).result()
    if pm.labels is not None:  # which points belong to which plant
        written["segments"] = plantmap_io.write_segments(
            out_dir / "segments.ply", cloud, pm.labels
        )
    pm.stats["timings_s"]["write"] = round(time.perf_counter() - t1, 4)
    pm.stats["timings_s"]["total"] = round(time.perf_counter() - t0, 4)
    data = plantmap_io.summary(pm, asdict(cfg), str(cloud_path))
    written["summary"] = plantmap_io.write_summary(out_dir / "summary.json", data)
    written["plants_csv"] = write_text(
        out_dir / "plants.csv", plantmap_io.plants_csv(pm)
    )
    return _move_into_place(written, out_dir, final_dir)


STAGING = ".locate.tmp"


def _staging(out_dir: Path) -> Path:
    """A fresh hidden folder in ``out_dir`` where the map's files are written
    (one left by a run that was killed is removed first)."""
    import shutil

    stage = out_dir / STAGING
    if stage.exists():
        shutil.rmtree(stage)
    stage.mkdir(parents=True)
    return stage


def _move_into_place(written: dict, stage: Path, out_dir: Path) -> dict[str, Path]:
    """Each written file renamed from the staging folder into ``out_dir``,
    plants.csv last (a map with its plants.csv is complete), then the folder
    removed: an interrupted run leaves either the old map or the new one's files
    beside its staging folder, never a plants.csv of a map half written."""
    import os

    final = {}
    for key in sorted(written, key=lambda k: k == "plants_csv"):
        dst = out_dir / Path(written[key]).name
        os.replace(written[key], dst)
        final[key] = dst
    stage.rmdir()
    return final
