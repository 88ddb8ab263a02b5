"""A spawned worker (the painter, the reconstruction, the simulated camera) ends
when the process that started it is killed, instead of running on orphaned."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil

PARENT = """
import multiprocessing as mp, sys, time
from processing.report import Painter

if __name__ == "__main__":
    with Painter() as p:
        p._pool.submit(int).result()  # the painter process is up
        print(" ".join(str(c.pid) for c in mp.active_children()), flush=True)
        time.sleep(600)
"""


def _alive(pid: int) -> bool:
    try:
        return psutil.Process(pid).status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


def test_the_painter_ends_when_its_parent_is_killed(tmp_path):
    script = tmp_path / "parent.py"
    script.write_text(PARENT)
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[2]))
    parent = subprocess.Popen(
        [sys.executable, str(script)], stdout=subprocess.PIPE, text=True, env=env
    )
    line = parent.stdout.readline()
    children = [int(x) for x in line.split()]
    assert children, "no painter process was started"
    assert all(_alive(c) for c in children)
    parent.send_signal(signal.SIGKILL)  # as dask's nanny kills a stuck worker
    parent.wait(10)
    t0 = time.monotonic()
    while any(_alive(c) for c in children) and time.monotonic() - t0 < 10:
        time.sleep(0.05)
    left = [c for c in children if _alive(c)]
    for c in left:
        os.kill(c, signal.SIGKILL)
    assert not left, f"painter processes {left} outlived their parent"
    # and nothing held the parent's stdout open
    assert parent.stdout.read() == ""


CHILD_AT_EXIT = """
import atexit, multiprocessing as mp, sys
from pathlib import Path

OUT = Path(sys.argv[1])


class Teardown:
    def __del__(self):  # runs only in the interpreter's teardown of this module
        (OUT / "torn-down").write_text("yes")


def work():
    from processing.lifetime import skip_teardown_at_exit

    skip_teardown_at_exit()
    atexit.register(lambda: (OUT / "at-exit").write_text("ran"))
    globals()["kept"] = Teardown()
    print("unflushed", end="")  # the parent must still read it


if __name__ == "__main__":
    p = mp.get_context("spawn").Process(target=work)
    p.start()
    p.join(60)
    print(p.exitcode)
"""


def test_a_worker_skips_the_teardown_but_not_its_exit_handlers(tmp_path):
    """The painter ends without the interpreter's teardown (0.13-0.17 s with
    matplotlib loaded, which every survey waited for): handlers registered to run at exit
    still run, its output is flushed, and it ends with status 0."""
    script = tmp_path / "child.py"
    script.write_text(CHILD_AT_EXIT)
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[2]))
    out = subprocess.run(
        [sys.executable, str(script), str(tmp_path)],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert out.stdout == "unflushed0\n"  # the child's text, then its exit status
    assert (tmp_path / "at-exit").read_text() == "ran"
    assert not (tmp_path / "torn-down").exists()
