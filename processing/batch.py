"""`survey batch`: many surveys as tasks on dask.distributed.

A survey is one task, ``run_survey(job, farm_dir)``: a plain function of paths that
runs the same stages as `survey process` (a video) or `survey locate` (a point
cloud) into ``FARM_DIR/<plot>/<date>/`` with that survey's own manifest, and
returns a small summary. The data stays on disk (a shared file system when the
cluster spans machines); only the job and its summary pass through the scheduler.
Scheduling, retries of a failed task and of one whose worker died, and the workers
themselves are dask's.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import re
import shutil
import socket
import time
import uuid
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path

from processing.errors import ProcessingError

log = logging.getLogger("processing")

RUNNING = ".survey.running"  # in a survey's folder while a worker runs it
PROGRESS_TOPIC = "survey-progress"  # dask's structured events, read by the client
PROGRESS_EVERY_S = 0.5  # a survey's progress events, at most this often


class BatchError(ProcessingError):
    """JOBS or the cluster cannot be used (the CLI exits 2)."""


@dataclass(frozen=True)
class SurveyJob:
    """One survey of a batch: what to process, for which plot, with which options.

    kind "video": ``video`` + ``flight_log`` (+ ``camera``, a CameraModel's fields)
    through `survey process`; kind "cloud": ``cloud`` through `survey locate`."""

    name: str  # the plot's name
    date: str  # YYYY-MM-DD, the survey's (UTC) date
    source: str  # the folder or JOBS row it came from, for messages
    kind: str
    plot: object  # processing.survey_params.PlotInfo
    ring_lon_lat_deg: tuple[tuple[float, float], ...]  # closed, as in GeoJSON
    video: str | None = None
    flight_log: str | None = None
    camera: dict | None = None  # sensor_w_mm, sensor_h_mm, focal_mm, name
    cloud: str | None = None
    method: str = "auto"
    units: str = "auto"
    soil: str = "auto"
    key_frame_deg: float = 3.0
    allow_unresolved: bool = False  # videos: as survey process --allow-unresolved

    @property
    def folder(self) -> str:
        """Where its outputs go, under the farm folder."""
        return f"{safe_name(self.name)}/{self.date}"


@dataclass(frozen=True)
class Outcome:
    """What became of one survey."""

    job: SurveyJob | None  # None: the survey could not even be read
    name: str
    date: str
    source: str
    status: str  # "done" or "failed"
    error: str = ""
    ran: tuple[str, ...] = ()  # the stages that did work (none on a rerun)
    seconds: float = 0.0
    worker: str = ""
    extra: dict = field(default_factory=dict)


def safe_name(name: str) -> str:
    """A plot name as one folder name (no separators, no leading dot)."""
    s = re.sub(r"[^\w.+-]+", "_", name.strip()).strip("._")
    return s or "plot"


# --- the task ------------------------------------------------------------------


def run_survey(job: SurveyJob, farm_dir: str) -> dict:
    """The dask task: one survey's stages into ``farm_dir/job.folder``. A survey
    whose inputs cannot be used returns ``status: failed`` with the one-line error
    (a retry would fail the same way); anything else raises, and dask retries it."""
    out = Path(farm_dir) / job.folder
    out.mkdir(parents=True, exist_ok=True)
    marker = out / RUNNING
    marker.write_text(f"{socket.gethostname()} {os.getpid()}\n")
    t0 = time.perf_counter()
    emit = _emitter(job)
    # the map's self-check warnings go to farm.csv, by survey, not to the worker's
    # console where no survey is named
    logging.getLogger("processing.locate").setLevel(logging.ERROR)
    try:
        ran = _stages(job, out, emit)
        status, error = "done", ""
    except (ProcessingError, OSError, ValueError) as exc:
        status, error, ran = "failed", _one_line(exc), []
    finally:
        marker.unlink(missing_ok=True)
    return {
        "status": status,
        "error": error,
        "ran": ran,
        "seconds": round(time.perf_counter() - t0, 2),
        "worker": f"{socket.gethostname()}:{os.getpid()}",
    }


def _stages(job: SurveyJob, out: Path, emit) -> list[str]:
    from processing import pipeline
    from processing.survey_params import Lens, ProcessSettings

    if job.kind == "video":
        if multiprocessing.current_process().daemon:
            raise BatchError(
                "this dask worker is a daemonic process and cannot start the "
                "reconstruction worker: start workers with "
                "DASK_DISTRIBUTED__WORKER__DAEMON=False (or dask worker --no-nanny)"
            )
        base = ProcessSettings()
        settings = replace(
            base,
            spacing_deg=job.key_frame_deg,
            method=job.method,
            allow_unresolved=job.allow_unresolved,
            # the batch runs surveys side by side, a worker per core where the
            # memory allows: each survey's stereo keeps to one thread
            dense=replace(base.dense, threads=1),
        )
        cam = job.camera or {}
        lens = Lens(cam["sensor_w_mm"], cam["sensor_h_mm"], cam["focal_mm"])
        data = pipeline.process(
            job.video, job.flight_log, job.plot, out, lens, settings, progress=emit
        )
        return [k for k, v in data["survey"]["this_run_s"].items() if v > 0]
    if job.kind == "cloud":
        return pipeline.locate_cloud(job.cloud, cloud_config(job), out, progress=emit)
    raise BatchError(f"{job.source}: unknown kind of survey {job.kind!r}")


def cloud_config(job: SurveyJob):
    """The locate configuration `survey locate CLOUD --plot PLOT` would use: the
    survey's (pipeline.locate_config) in the cloud's own units and soil."""
    from processing.pipeline import locate_config

    return locate_config(job.plot, job.method).with_(units=job.units, soil=job.soil)


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def _emitter(job: SurveyJob):
    """Progress as dask events on PROGRESS_TOPIC (nothing outside a worker)."""
    try:
        from distributed import get_worker

        worker = get_worker()
    except (ImportError, ValueError):
        return None
    last = {"t": 0.0, "stage": None}

    def emit(stage, index=-1, count=0, note=""):
        now = time.monotonic()
        if stage == last["stage"] and now - last["t"] < PROGRESS_EVERY_S:
            return
        last.update(t=now, stage=stage)
        msg = {"survey": job.folder, "stage": stage, "index": index, "count": count}
        with contextlib.suppress(Exception):  # progress never fails a survey
            worker.log_event(PROGRESS_TOPIC, msg)

    return emit


# --- the cluster ---------------------------------------------------------------


@dataclass(frozen=True)
class ClusterOptions:
    scheduler: str | None = None  # tcp://HOST:8786, else a LocalCluster
    workers: int | None = None  # LocalCluster: default from the machine
    threads_per_worker: int = 1
    memory_limit: str | None = None  # per worker, dask's sizes ("4GB"); default
    # the machine's memory shared among the workers
    allowed_failures: int = 3  # a survey's workers lost before it fails


GB = 1 << 30
SURVEY_MEMORY = 4 * GB  # a 1080p survey's dense stage peaks near this (process_bench)


def default_workers() -> int:
    """As many workers as cores, but no more than the memory gives each a survey's
    peak."""
    import psutil

    cores = os.cpu_count() or 1
    return max(1, min(cores, psutil.virtual_memory().total // SURVEY_MEMORY))


@contextlib.contextmanager
def open_client(opts: ClusterOptions) -> Iterator:
    """A dask Client: to the scheduler named, or to a LocalCluster of worker
    processes started here (non-daemonic, so that a survey may start the
    reconstruction and picture workers), closed on the way out."""
    import dask
    from distributed import Client, LocalCluster

    if opts.scheduler:
        try:
            client = Client(opts.scheduler, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise BatchError(
                f"--scheduler {opts.scheduler}: no dask scheduler answers ({_one_line(exc)})"
            ) from None
        try:
            yield client
        finally:
            client.close()
        return
    n = opts.workers or default_workers()
    # the scheduler and nannies in this process log each step at INFO: the
    # batch's own lines say what a farmer needs (the dashboard shows the rest)
    if not log.isEnabledFor(logging.INFO):
        logging.getLogger("distributed").setLevel(logging.ERROR)
    with dask.config.set(
        {
            "distributed.worker.daemon": False,
            "distributed.scheduler.allowed-failures": opts.allowed_failures,
            "distributed.logging.distributed": "error",
        }
    ):
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=opts.threads_per_worker,
            processes=True,
            memory_limit=opts.memory_limit or "auto",
            silence_logs=logging.ERROR,
        )
        client = Client(cluster)
        try:
            yield client
        finally:
            procs = _worker_processes(cluster)
            try:
                client.close()
                cluster.close()
            finally:
                _end_processes(procs)


def _worker_processes(cluster) -> list:
    """The LocalCluster's worker processes and every process they started (a
    survey's painter, its reconstruction), as psutil handles."""
    import psutil

    procs = []
    for nanny in list(getattr(cluster, "workers", {}).values()):
        pid = getattr(nanny, "pid", None)
        with contextlib.suppress(psutil.Error):
            if pid:
                p = psutil.Process(pid)
                procs += [p, *p.children(recursive=True)]
    return procs


def _end_processes(procs: list, grace_s: float = 2.0) -> None:
    """Kill what is left of ``procs`` once the cluster has closed: a worker
    killed at Ctrl-C must not leave its children running (or holding the
    caller's stdout open). They exit by themselves within ``grace_s``."""
    import psutil

    _, alive = psutil.wait_procs(procs, timeout=grace_s)
    for p in alive:
        with contextlib.suppress(psutil.Error):
            p.kill()
    psutil.wait_procs(alive, timeout=grace_s)


def daemonic_workers(client) -> list[str]:
    """The workers that cannot start child processes (a video survey needs one)."""
    flags = client.run(lambda: multiprocessing.current_process().daemon)
    return sorted(addr for addr, daemon in flags.items() if daemon)


# --- the batch -----------------------------------------------------------------


def run_batch(
    client,
    jobs: list[SurveyJob],
    farm_dir: Path,
    retries: int = 1,
    on_done: Callable[[Outcome], None] | None = None,
    on_progress: Callable[[dict], None] | None = None,
) -> list[Outcome]:
    """Every job as a task; each one's outcome as it ends (a failure never stops
    the others). On KeyboardInterrupt the tasks are cancelled; once the cluster
    has stopped, ``clean_unfinished`` tidies the surveys that did not end."""
    from distributed import as_completed

    farm_dir = Path(farm_dir).resolve()
    token = uuid.uuid4().hex[:8]
    if on_progress is not None:
        client.subscribe_topic(PROGRESS_TOPIC, lambda event: on_progress(event[1]))
    futures = {
        client.submit(
            run_survey,
            job,
            str(farm_dir),
            key=f"survey-{job.folder}-{token}",
            retries=retries,
            pure=False,
        ): job
        for job in jobs
    }
    outcomes: dict[str, Outcome] = {}
    try:
        for fut in as_completed(futures):
            job = futures[fut]
            outcomes[job.folder] = _outcome(job, fut)
            if on_done is not None:
                on_done(outcomes[job.folder])
    except BaseException:  # Ctrl-C: the caller cleans up once the workers stop
        client.cancel(list(futures))
        raise
    finally:
        if on_progress is not None:
            with contextlib.suppress(Exception):
                client.unsubscribe_topic(PROGRESS_TOPIC)
    return [outcomes[j.folder] for j in jobs]


def _outcome(job: SurveyJob, fut) -> Outcome:
    exc = fut.exception()
    if exc is not None:
        from distributed import KilledWorker

        if isinstance(exc, KilledWorker):
            msg = "every worker that ran it was lost (killed, or out of memory)"
        else:
            msg = f"internal error: {type(exc).__name__}: {_one_line(exc)}"
        return Outcome(job, job.name, job.date, job.source, "failed", msg)
    r = fut.result()
    return Outcome(
        job,
        job.name,
        job.date,
        job.source,
        r["status"],
        r["error"],
        tuple(r["ran"]),
        r["seconds"],
        r["worker"],
    )


def clean_unfinished(out: Path) -> None:
    """Remove what an interrupted survey leaves that is not a finished stage: the
    running marker, staging folders and half-written files (every hidden entry:
    the stages write under hidden names and rename into place). The manifest and
    the stages it records stay, so the next run resumes from them."""
    if not out.is_dir():
        return
    for p in sorted(out.rglob(".*"), key=lambda p: -len(p.parts)):
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
        else:
            p.unlink(missing_ok=True)
