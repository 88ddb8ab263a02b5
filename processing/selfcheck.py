"""The map held against the planter: does it look doubled, halved or off-row?

A pure function of the plant map and the planter's values. It warns in plain words
and never edits the map: a farmer's field may really be thin, or really doubled.
"""

from __future__ import annotations

import numpy as np

from processing.localization import rowdp
from processing.plants import PlantMap

# Neighbours in a row closer than this share of the seed spacing are doubles or
# two detections of one plant (the evaluation's double rule is half the spacing)
CLOSE = 0.4
# A planter doubles a few seeds in a hundred; a map with over a sixth of its
# neighbours that close has counted plants twice
CLOSE_SHARE_WARN = 0.15
# The stand against the seeds planted per metre: above 1.2 more plants stand than
# were sown (a planter's doubles add a few per cent); under 0.5 half the seeds
# are missing, which a farmer replants and a map that halved the rows also shows
STAND_HIGH, STAND_LOW = 1.2, 0.5
# A plant stands on its row within its seeding deviation and lean, a few cm; past a
# fifth of the row spacing it stands in the inter-row, where leaves are, not stems
OFF_ROW = 0.2
OFF_ROW_SHARE_WARN = 0.1
# A precision planter drops its seeds within 2-3 cm of the row's line (a lateral SD
# of 1-2.5 cm), and a stem's base is fitted to a centimetre: one plant in twenty at
# most stands over SCATTER_M from its own row's line. A fifth of them, four times
# that, stand where a planter puts no seeds: leaves (or leaning tops) taken for
# stems. Each row's own line, not the rows' common one: rows are not all parallel
SCATTER_M = 0.05
SCATTER_SHARE_WARN = 0.2


def row_angle_warning(
    map_azimuth_deg: float,
    planted_azimuth_deg: float,
    row_length_m: float,
    seed_spacing_m: float,
) -> str | None:
    """A warning where the map's rows run another way than the plot says they
    were planted: far enough that a row's ends lie half a seed spacing off the
    plants (past that, an end plant is nearer its neighbour's place than its own)."""
    diff = abs((map_azimuth_deg - planted_azimuth_deg + 90.0) % 180.0 - 90.0)
    shift = 0.5 * row_length_m * float(np.sin(np.radians(diff)))
    if shift <= 0.5 * seed_spacing_m:
        return None
    return (
        f"the rows run at {map_azimuth_deg:.1f} deg, the plot says "
        f"{planted_azimuth_deg:.1f} deg: over {row_length_m:.1f} m rows that puts "
        f"their ends {100 * shift:.0f} cm off, more than half a seed spacing; the "
        "rows may be misplaced (or the plot's row_azimuth_deg is wrong)"
    )


def check(pm: PlantMap, seed_spacing_m: float, row_spacing_m: float) -> dict:
    """Measures and warnings ({"warnings": [...], ...}) for ``pm``."""
    out: dict = {"warnings": []}
    if not pm.plants:
        out["warnings"].append("no plants in the map")
        return out
    xyz = np.array([[p.x, p.y, p.z] for p in pm.plants])
    al = pm.frame.to_aligned(xyz)
    row = np.array([p.row for p in pm.plants])
    offsets = {r.row: r.offset_m for r in pm.rows}
    gaps, length = [], 0.0
    for r in np.unique(row):
        xs = np.sort(al[row == r, 0])
        gaps += list(np.diff(xs))
        if len(xs):
            length += float(np.ptp(xs)) + seed_spacing_m
    gaps = np.array(gaps)
    close = float(np.mean(gaps < CLOSE * seed_spacing_m)) if len(gaps) else 0.0
    stand = len(pm.plants) * seed_spacing_m / length if length > 0 else 0.0
    lateral = np.abs(al[:, 1] - np.array([offsets.get(r, np.nan) for r in row]))
    off = float(np.mean(lateral > OFF_ROW * row_spacing_m))
    scatter = rowdp.from_own_lines(
        al[:, :2], row, np.ones(len(al), bool), np.zeros(len(al))
    )
    out.update(
        close_neighbour_share=round(close, 4),
        stand_per_seed=round(stand, 4),
        off_row_share=round(off, 4),
        lateral_median_cm=round(100 * float(np.nanmedian(lateral)), 2),
        scattered_share=round(float(np.mean(scatter > SCATTER_M)), 4),
    )
    w = out["warnings"]
    if close > CLOSE_SHARE_WARN:
        w.append(
            f"{100 * close:.0f} % of neighbours stand closer than {CLOSE:g} of the "
            "seed spacing: plants may be counted twice"
        )
    if stand > STAND_HIGH:
        w.append(
            f"the map holds {100 * stand:.0f} % of the seeds planted per metre: "
            "more plants than seeds, plants may be counted twice"
        )
    elif stand < STAND_LOW:
        w.append(
            f"the map holds {100 * stand:.0f} % of the seeds planted per metre: "
            "plants may be missed (or the stand is poor; check the seed spacing)"
        )
    if off > OFF_ROW_SHARE_WARN:
        w.append(
            f"{100 * off:.0f} % of the plants stand more than "
            f"{100 * OFF_ROW * row_spacing_m:.0f} cm from their row line: leaves "
            "may have been taken for plants"
        )
    if out["scattered_share"] > SCATTER_SHARE_WARN:
        w.append(
            f"{100 * out['scattered_share']:.0f} % of the plants stand more than "
            f"{100 * SCATTER_M:.0f} cm from their own row's line, where a planter "
            "drops its seeds within 2-3 cm: some may be leaves or leaning tops "
            "taken for stems"
        )
    # the stems the map placed by their row's line more than by the cloud
    # (lateral.onto_rows): past the same fifth as the scattered ones, the map's
    # positions there are the planter's, and such stems are often leaves
    across = pm.stats.get("stems_across_rows") or {}
    placed = across.get("placed", 0) / max(across.get("stems", 0), 1)
    out["placed_share"] = round(placed, 4)
    if placed > SCATTER_SHARE_WARN:
        w.append(
            f"{100 * placed:.0f} % of the stems were measured off their row's line "
            f"(by {across['wide_sd_cm']:.1f} cm, where the others stand within "
            f"{across['core_sd_cm']:.1f} cm) with no stalk seen from the soil up, "
            "and were placed toward the line: some may be leaves taken for stems"
        )
    return out


def disagreement(measures: dict) -> float:
    """How far a map stands from what the planter sowed, in one number (0: a stand
    of one plant per seed, no close neighbours, every plant on its row): the stand's
    log ratio to the seeds, plus the close-neighbour and off-row shares. Used to
    choose between two maps of one cloud; infinite for a map with no plants."""
    stand = measures.get("stand_per_seed")
    if not stand:
        return float("inf")
    return (
        abs(float(np.log(stand)))
        + float(measures.get("close_neighbour_share", 0.0))
        + float(measures.get("off_row_share", 0.0))
    )
