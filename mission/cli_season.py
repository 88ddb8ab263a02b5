"""`survey season`: one plot's maps of several dates, every plant followed across them."""

from __future__ import annotations

from pathlib import Path


def add_parser(sub) -> None:
    s = sub.add_parser(
        "season",
        help="follow every plant of one plot across the maps of several dates",
        description="Register the maps of one plot to each other, match the plants "
        "one-to-one across the dates and give each a season id: emergence, growth, "
        "losses and late emergers.",
    )
    s.add_argument(
        "maps",
        nargs="+",
        metavar="MAP[@YYYY-MM-DD]",
        help="a survey folder (plants.csv, summary.json) or a plants.geojson; its "
        "date after @ (default: the folder's name when it is a date, as `survey "
        "batch` writes, else the survey's flight.csv)",
    )
    s.add_argument(
        "--seed-spacing",
        type=float,
        metavar="M",
        help="the planter's seed spacing (default: the maps' summary.json)",
    )
    s.add_argument("-o", "--out", required=True, metavar="SEASON_DIR")
    s.set_defaults(run=cmd_season)


def cmd_season(args, user_error) -> int:

    from processing.season import follow
    from processing.season_io import read_maps
    from processing.season_outputs import write_season
    from processing.season_summary import summary

    if len(args.maps) < 2:
        raise user_error("a season needs the maps of at least two dates")
    if args.seed_spacing is not None and not 0.02 <= args.seed_spacing <= 2.0:
        raise user_error("--seed-spacing must be within 0.02..2 m")
    maps, origin = read_maps(args.maps, args.seed_spacing)
    season = follow(maps)
    written = write_season(Path(args.out), season, origin)
    print_season(summary(season), written)
    return 0


def print_season(s: dict, written: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    t = Table(title=f"season: {s['plants']} plants over {len(s['dates'])} dates")
    for col in ("date", "found", "mean height cm", "registered", "shift m"):
        t.add_column(col, justify="right")
    for d, reg in zip(s["dates"], s["registration"]):
        h = s["growth"]["height_mean_m"][d]
        t.add_row(
            d,
            str(s["stand"]["count"][d]),
            "" if h is None else f"{100 * h:.1f}",
            f"{reg['matched']}/{reg['plants']}",
            f"{reg['shift_m'][0]:+.2f}, {reg['shift_m'][1]:+.2f}",
        )
    con = Console()
    con.print(t)
    g, e, lo = s["growth"], s["emergence"], s["losses"]
    con.print(
        f"late emergers {e['late_emergers']}, lost {lo['lost']}, emergence spread "
        f"{e['spread_days_sd']:.1f} days (SD); growth "
        f"{g['rate_cm_per_day_mean'] or 0:.2f} ± {g['rate_cm_per_day_sd'] or 0:.2f} cm/day"
    )
    for k, p in written.items():
        con.print(f"  {k}: {p}")
