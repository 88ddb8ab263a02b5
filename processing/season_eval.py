"""A season scored against the truth of each date (the simulator's truth.csv files,
whose plant ids are the same plant on every date).

    score(season_dir, [(plants.csv, truth.csv), ...] in date order, seed_spacing_m)

- **self-matched**: of the true plants found on two dates, the share the season gives
  one season id (pairs of consecutive dates).
- **lost / late**: a true plant is lost when it is in a date's truth and in no later
  one, late when it is in no truth before some later date's; the season's lost and
  late plants are held against those (each season plant is the true plant its finds
  match most): recall and precision, over the true plants the maps found at least once.
- **lost sites**: the same for planting sites, as a map counts them: a double
  seeding (truth's double_of) is one site, lost when none of its plants stands on a
  later date; a map finds a double once, so one of its plants lost while its twin
  stands is no loss of a site.
- **growth rate**: the season's rate of each plant against the rate of its true
  heights over the same dates, mean absolute error (cm/day).
"""

from __future__ import annotations

import csv
from collections import Counter
from pathlib import Path

import numpy as np


def _table(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _match(
    det: list[dict], truth: list[dict], gate: float, offset_search_m: float = 0.0
) -> dict[int, int]:
    """The map's plant_id -> the true plant_id (one-to-one, nearer than gate),
    the map's common offset (a GPS error) removed first when searched for."""
    from scipy.optimize import linear_sum_assignment
    from scipy.spatial.distance import cdist

    from processing.evaluate import common_offset

    if not det or not truth:
        return {}
    a = np.array([[float(r["x"]), float(r["y"])] for r in det])
    b = np.array([[float(r["x"]), float(r["y"])] for r in truth])
    if offset_search_m > 0:
        a = a - common_offset(a, b, gate, offset_search_m)
    cost = cdist(a, b)
    cost[cost > gate] = 1e6
    ia, ib = linear_sum_assignment(cost)
    return {
        int(det[i]["plant_id"]): int(truth[j]["plant_id"])
        for i, j in zip(ia, ib)
        if cost[i, j] < 1e6
    }


def score(
    season_dir: Path,
    dated: list[tuple[Path, Path]],
    seed_spacing_m: float,
    offset_search_m: float = 0.0,
) -> dict:
    """``offset_search_m``: each map's common offset from its truth (a GPS error
    left in a survey's map) is searched up to this far and removed first."""
    gate = 0.5 * seed_spacing_m
    truth = [_table(t) for _, t in dated]
    maps = [_table(p) for p, _ in dated]
    to_true = [_match(m, t, gate, offset_search_m) for m, t in zip(maps, truth)]
    present = [{int(r["plant_id"]): float(r["height_m"]) for r in t} for t in truth]
    rows = _table(Path(season_dir) / "season.csv")
    dates = sorted({r["date"] for r in rows})
    k_of = {d: k for k, d in enumerate(dates)}
    # season id -> {date index: true plant id} from its finds
    finds: dict[int, dict[int, int]] = {}
    status: dict[int, set] = {}
    height: dict[int, dict[int, float]] = {}
    for r in rows:
        sid, k = int(r["season_id"]), k_of[r["date"]]
        status.setdefault(sid, set()).add(r["status"])
        if r["status"] == "found":
            tid = to_true[k].get(int(r["map_plant_id"]))
            if tid is not None:
                finds.setdefault(sid, {})[k] = tid
            height.setdefault(sid, {})[k] = float(r["height_m"])
    # self-matched: a true plant found on dates k and k+1 keeps its season id
    sid_of = [
        {tid: sid for sid, f in finds.items() for kk, tid in f.items() if kk == k}
        for k in range(len(dates))
    ]
    same = total = 0
    for k in range(len(dates) - 1):
        both = set(sid_of[k]) & set(sid_of[k + 1])
        total += len(both)
        same += sum(sid_of[k][t] == sid_of[k + 1][t] for t in both)
    ident = {sid: Counter(f.values()).most_common(1)[0][0] for sid, f in finds.items()}
    found_ever = set(ident.values())
    n = len(dates)
    true_lost = {
        t
        for k in range(n - 1)
        for t in present[k]
        if all(t not in present[j] for j in range(k + 1, n))
    } & found_ever
    true_late = {
        t for k in range(1, n) for t in present[k] if t not in present[0]
    } & found_ever

    def pr(reported: set, truth_set: set) -> dict:
        tp = len(reported & truth_set)
        return {
            "true": len(truth_set),
            "reported": len(reported),
            "recall": round(tp / len(truth_set), 4) if truth_set else None,
            "precision": round(tp / len(reported), 4) if reported else None,
        }

    rep_lost = {ident[s] for s, st in status.items() if "lost" in st and s in ident}
    site = _sites(truth)
    sites_at = [{site[t] for t in p} for p in present]
    true_lost_sites = {
        c
        for k in range(n - 1)
        for c in sites_at[k]
        if all(c not in sites_at[j] for j in range(k + 1, n))
    } & {site[t] for t in found_ever}
    rep_lost_sites = {site[t] for t in rep_lost}
    rep_late = {
        ident[s] for s, st in status.items() if "not_emerged" in st and s in ident
    }
    errs = []
    for sid, hk in height.items():
        if sid not in ident or len(hk) < 2:
            continue
        ks = sorted(hk)
        day = np.array([_day(dates[k]) for k in ks], float)
        if np.ptp(day) == 0:
            continue
        tid = ident[sid]
        th = [present[k].get(tid) for k in ks]
        if any(h is None for h in th):
            continue
        rate = np.polyfit(day, [hk[k] for k in ks], 1)[0]
        true_rate = np.polyfit(day, th, 1)[0]
        errs.append(abs(rate - true_rate) * 100)
    return {
        "dates": dates,
        "self_matched": round(same / total, 4) if total else None,
        "pairs": total,
        "lost": pr(rep_lost, true_lost),
        "lost_sites": pr(rep_lost_sites, true_lost_sites),
        "late": pr(rep_late, true_late),
        "growth_rate_mae_cm_per_day": round(float(np.mean(errs)), 3) if errs else None,
        "growth_rate_plants": len(errs),
    }


def _sites(truth: list[list[dict]]) -> dict[int, int]:
    """Each true plant's planting site: the plant a double's twin is a double of
    (processing.evaluate's groups, over every date's truth)."""
    from processing.evaluate import _groups

    twin = {}
    for t in truth:
        for r in t:
            twin[int(r["plant_id"])] = int(r.get("double_of") or -1)
    ids = np.array(sorted(twin))
    grp = _groups(np.array([twin[i] for i in ids]), ids)
    return {int(i): int(g) for i, g in zip(ids, grp)}


def _day(iso: str) -> int:
    import datetime as dt

    return dt.date.fromisoformat(iso).toordinal()
