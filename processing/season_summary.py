"""What a season says: each plant's growth rate, whether it came late or was lost,
and the season's summary (stand, emergence, growth, losses, uniformity) that
season.json carries. Pure functions over processing.season's Season."""

from __future__ import annotations

import datetime as dt

import numpy as np

from processing.season import Season, Track


def days(d: dt.date, d0: dt.date) -> int:
    return (d - d0).days


def growth_rate_cm_per_day(tr: Track, dates) -> float | None:
    """The slope of the plant's height over the dates it was found (least squares)."""
    if len(tr.found) < 2:
        return None
    t = np.array([days(dates[k], dates[0]) for k in sorted(tr.found)], float)
    h = np.array([tr.found[k][2] for k in sorted(tr.found)], float)
    if np.ptp(t) == 0:
        return None
    return float(np.polyfit(t, h, 1)[0] * 100.0)


def late(season: Season, tr: Track) -> bool:
    return any(
        season.status[tr.season_id, k] == "not_emerged"
        for k in range(len(season.dates))
    )


def lost(season: Season, tr: Track) -> bool:
    return any(
        season.status[tr.season_id, k] == "lost" for k in range(len(season.dates))
    )


def summary(season: Season) -> dict:
    dates = season.dates
    n = len(dates)
    st = season.status
    stand = [
        sum(st[t.season_id, k] == "found" for t in season.tracks) for k in range(n)
    ]
    heights = [[t.found[k][2] for t in season.tracks if k in t.found] for k in range(n)]
    first_seen = [min(t.found) for t in season.tracks]
    emerged_by = [sum(f == k for f in first_seen) for k in range(n)]
    lates = [t for t in season.tracks if late(season, t)]
    losts = [t for t in season.tracks if lost(season, t)]
    rates = [growth_rate_cm_per_day(t, dates) for t in season.tracks]
    rates = [r for r in rates if r is not None]
    # the spread of emergence: days from the first date to a plant's first find
    emergence_days = [days(dates[min(t.found)], dates[0]) for t in season.tracks]

    def lost_between(k):
        return sum(
            1
            for t in losts
            if st[t.season_id, k] != "lost"
            and k + 1 < n
            and st[t.season_id, k + 1] == "lost"
        )

    return {
        "dates": [d.isoformat() for d in dates],
        "maps": list(season.sources),
        "plants": len(season.tracks),
        "registration": [
            {
                "date": d.isoformat(),
                "rotation_deg": r.rotation_deg,
                "shift_m": list(r.shift_m),
                "matched": r.matched,
                "plants": r.plants,
            }
            for d, r in zip(dates, season.registrations)
        ],
        "stand": {
            "count": dict(zip((d.isoformat() for d in dates), stand)),
        },
        "emergence": {
            "first_found_by_date": dict(
                zip((d.isoformat() for d in dates), emerged_by)
            ),
            "spread_days_sd": round(float(np.std(emergence_days)), 2),
            "late_emergers": len(lates),
            "late_ids": [t.season_id for t in lates],
        },
        "growth": {
            "height_mean_m": {
                d.isoformat(): round(float(np.mean(h)), 4) if h else None
                for d, h in zip(dates, heights)
            },
            "height_cv": {
                d.isoformat(): round(float(np.std(h) / np.mean(h)), 4)
                if len(h) > 1 and np.mean(h) > 0
                else None
                for d, h in zip(dates, heights)
            },
            "rate_cm_per_day_mean": round(float(np.mean(rates)), 3) if rates else None,
            "rate_cm_per_day_sd": round(float(np.std(rates)), 3) if rates else None,
        },
        "losses": {
            # missing from the last map(s) only, where its cloud cannot tell a
            # loss from the map's miss: fly again to know
            "missing_unconfirmed": sum(
                any(st[t.season_id, k] == "missing" for k in range(n))
                for t in season.tracks
            ),
            "lost": len(losts),
            "lost_ids": [t.season_id for t in losts],
            "between_dates": {
                f"{dates[k].isoformat()}..{dates[k + 1].isoformat()}": lost_between(k)
                for k in range(n - 1)
            },
        },
        "uniformity": {
            "emergence_sd_days": round(float(np.std(emergence_days)), 2),
            "height_cv_last": (
                round(float(np.std(heights[-1]) / np.mean(heights[-1])), 4)
                if len(heights[-1]) > 1
                else None
            ),
        },
    }
