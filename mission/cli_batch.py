"""`survey batch`: many surveys on dask.distributed, a farm's plots in one report.
Parses, reads JOBS, shows progress across the surveys, writes the farm's files."""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
import time
from pathlib import Path

EXIT_SOME_FAILED = 4


def add_parser(sub) -> None:
    b = sub.add_parser(
        "batch",
        help="many surveys at once on dask.distributed, into one farm report",
        description="Run every survey of JOBS (a folder of survey folders, or a CSV "
        "with a survey a row) as a task on dask.distributed: a LocalCluster here, "
        "or the cluster of --scheduler. Finished surveys are skipped and "
        "unfinished ones resumed when it runs again.",
    )
    b.add_argument("jobs", metavar="JOBS", help="a folder of survey folders, or a CSV")
    b.add_argument("-o", "--out", required=True, metavar="FARM_DIR")
    b.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="a running dask scheduler (tcp://HOST:8786); default: a LocalCluster",
    )
    b.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="LocalCluster worker processes (default: the cores, at most one per "
        "4 GB of memory)",
    )
    b.add_argument(
        "--threads-per-worker",
        type=int,
        default=1,
        metavar="T",
        help="LocalCluster threads per worker (default 1: one survey a worker)",
    )
    b.add_argument(
        "--memory-limit",
        metavar="SIZE",
        help="LocalCluster memory per worker, as dask reads it (4GB, 3.5GiB; "
        "default: the machine's memory shared out)",
    )
    b.add_argument(
        "--retries",
        type=int,
        default=1,
        metavar="K",
        help="retries of a survey that fails unexpectedly (default 1); a survey "
        "whose input is bad is not retried",
    )
    from mission.cli_process import add_allow_unresolved

    add_allow_unresolved(b)
    b.set_defaults(run=cmd_batch)


def _options(args, user_error):
    from processing.batch import ClusterOptions

    if args.scheduler and (
        args.workers is not None or args.memory_limit or args.threads_per_worker != 1
    ):
        raise user_error(
            "--workers, --threads-per-worker and --memory-limit size a LocalCluster: "
            "not with --scheduler (the cluster's workers are sized where they start)"
        )
    if args.workers is not None and args.workers < 1:
        raise user_error(f"--workers must be at least 1, got {args.workers}")
    if args.threads_per_worker < 1:
        raise user_error(
            f"--threads-per-worker must be at least 1, got {args.threads_per_worker}"
        )
    if args.retries < 0:
        raise user_error(f"--retries must be 0 or more, got {args.retries}")
    if args.memory_limit:
        from dask.utils import parse_bytes

        try:
            if parse_bytes(args.memory_limit) < 256 * 2**20:
                raise ValueError("under 256 MiB")
        except ValueError as exc:
            raise user_error(
                f"--memory-limit {args.memory_limit!r}: not a size for a worker ({exc})"
            ) from None
    if args.scheduler and "://" not in args.scheduler:
        raise user_error(
            f"--scheduler {args.scheduler!r}: give the address as tcp://HOST:PORT"
        )
    return ClusterOptions(
        scheduler=args.scheduler,
        workers=args.workers,
        threads_per_worker=args.threads_per_worker,
        memory_limit=args.memory_limit,
        allowed_failures=max(3, args.retries),
    )


@contextlib.contextmanager
def _ctrl_c_kept():
    """While the batch runs, a Ctrl-C is remembered as well as raised: a
    KeyboardInterrupt that lands inside the dask client's own machinery can be
    lost there (seen in two full test runs of 2026-12-18, not found alone: the
    batch ran on to the end and exited 0); the batch then stops when the next
    survey ends, or at the end, as interrupted."""
    interrupted = threading.Event()

    def on_sigint(signum, frame):
        interrupted.set()
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGINT, on_sigint)
    try:
        yield interrupted
    finally:
        signal.signal(signal.SIGINT, old)


def cmd_batch(args, user_error) -> int:
    from rich.console import Console

    from mission.batch_jobs import read_jobs
    from processing.batch import (
        clean_unfinished,
        daemonic_workers,
        open_client,
        run_batch,
    )
    from processing.farm import write_farm

    opts = _options(args, user_error)
    farm = Path(args.out)
    jobs, unreadable = read_jobs(Path(args.jobs), farm)
    if args.allow_unresolved:
        from dataclasses import replace

        jobs = [replace(j, allow_unresolved=True) for j in jobs]
    con = Console(stderr=True)
    videos = sum(j.kind == "video" for j in jobs)
    con.print(
        f"batch: {len(jobs)} surveys ({videos} videos, {len(jobs) - videos} clouds)"
        + (f", {len(unreadable)} that cannot be read" if unreadable else "")
    )
    farm.mkdir(parents=True, exist_ok=True)
    done: dict[str, object] = {}
    t0 = time.monotonic()
    try:
        with _ctrl_c_kept() as interrupted, open_client(opts) as client:
            con.print(f"dask dashboard: {client.dashboard_link}")
            if videos and opts.scheduler:
                daemonic = daemonic_workers(client)
                if daemonic:
                    con.print(
                        f"[yellow]warning:[/] {len(daemonic)} workers are daemonic "
                        "and cannot run a video survey: start them with "
                        "DASK_DISTRIBUTED__WORKER__DAEMON=False"
                    )
            with _display(con, len(jobs)) as (on_done, on_progress):

                def finished(o):
                    done[o.job.folder] = o
                    on_done(o)
                    if interrupted.is_set():
                        raise KeyboardInterrupt

                outcomes = run_batch(
                    client, jobs, farm, args.retries, finished, on_progress
                )
                if interrupted.is_set():
                    raise KeyboardInterrupt
    except KeyboardInterrupt:
        for j in jobs:
            if j.folder not in done:
                clean_unfinished(farm / j.folder)
        con.print(
            f"batch: stopped with {len(done)} of {len(jobs)} surveys finished; "
            "run it again to resume the others"
        )
        raise
    everything = sorted(outcomes + unreadable, key=lambda o: (o.name, o.date, o.source))
    written = write_farm(farm, everything)
    _print_farm(everything, written, time.monotonic() - t0)
    failed = [o for o in everything if o.status != "done"]
    for o in failed:
        print(f"survey: {o.source}: failed: {o.error}", file=sys.stderr)
    season_failed = _seasons(farm, outcomes)
    return EXIT_SOME_FAILED if failed or season_failed else 0


def _seasons(farm: Path, outcomes) -> bool:
    """A plot surveyed on several dates ends with its season in
    FARM_DIR/<plot>/season/. Returns whether one could not be made."""
    from rich.console import Console

    from processing.errors import ProcessingError
    from processing.season import follow
    from processing.season_io import read_maps
    from processing.season_outputs import write_season

    by_plot: dict[str, list] = {}
    for o in outcomes:
        if o.status == "done":
            by_plot.setdefault(o.job.folder.split("/")[0], []).append(o)
    bad = False
    for plot, done in sorted(by_plot.items()):
        if len({o.date for o in done}) < 2:
            continue
        maps = [f"{farm / o.job.folder}@{o.date}" for o in done]
        try:
            dated, origin = read_maps(maps)
            season = follow(dated)
            written = write_season(farm / plot / "season", season, origin)
        except ProcessingError as exc:
            print(f"survey: season of {plot}: {exc}", file=sys.stderr)
            bad = True
            continue
        Console().print(
            f"season of {done[0].name}: {len(season.tracks)} plants over "
            f"{len(done)} dates: {written['season_json']}"
        )
    return bad


@contextlib.contextmanager
def _display(con, total: int):
    """Progress across the surveys: a bar of surveys done and the stage each
    running one is at (plain lines when not a terminal)."""
    if not con.is_terminal:

        def plain_done(o):
            took = f", {o.seconds:.0f} s" if o.ran else ""
            took += ", unchanged" if o.status == "done" and not o.ran else ""
            what = "done" if o.status == "done" else f"failed: {o.error}"
            print(f"batch: {o.job.folder}: {what}{took}", file=sys.stderr)

        yield plain_done, None
        return
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        console=con,
        transient=False,
    ) as bar:
        overall = bar.add_task("surveys", total=total)
        lines: dict[str, int] = {}

        def on_progress(msg):
            name = msg.get("survey", "?")
            step = (
                f" {msg['index'] + 1}/{msg['count']}"
                if msg.get("index", -1) >= 0 and msg.get("count")
                else ""
            )
            text = f"  {name}: {msg.get('stage', '')}{step}"
            if name not in lines:
                lines[name] = bar.add_task(text, total=None)
            bar.update(lines[name], description=text)

        def on_done(o):
            name = o.job.folder
            if name in lines:
                bar.remove_task(lines.pop(name))
            what = (
                "[green]done[/]" if o.status == "done" else f"[red]failed[/]: {o.error}"
            )
            same = o.status == "done" and not o.ran
            con.print(f"{name}: {what}" + (" (unchanged)" if same else ""))
            bar.advance(overall)

        yield on_done, on_progress


def _print_farm(outcomes, written, seconds: float) -> None:
    from rich.console import Console
    from rich.table import Table

    from processing.farm import farm_row

    t = Table(title=f"farm: {len(outcomes)} surveys in {seconds:.0f} s")
    for col in ("plot", "date", "status", "plants", "plants/ha", "% planted", "gaps"):
        t.add_column(col, justify="right" if col not in ("plot", "status") else "left")
    farm = Path(written["farm.csv"]).parent
    for o in outcomes:
        r = farm_row(o, farm)
        t.add_row(
            r.plot,
            r.date,
            r.status,
            *(
                "" if v is None else str(v)
                for v in (
                    r.stand_count,
                    r.plants_per_ha,
                    r.stand_pct_of_planted,
                    r.gaps,
                )
            ),
        )
    con = Console()
    con.print(t)
    for k, p in written.items():
        con.print(f"  {k}: {p}")
