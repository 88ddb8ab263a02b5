"""Child processes that end with the process that started them.

A worker started with multiprocessing's spawn (the picture painter, the
pycolmap reconstruction, the simulated camera) holds its own queue's pipe ends,
so it never reads an end-of-file on its queue when its parent dies: killed with
SIGKILL (as dask's nanny kills a worker that does not stop at Ctrl-C), the
parent leaves it running, holding the terminal's or the caller's stdout open.
Each such child calls ``exit_with_parent`` first thing.
"""

from __future__ import annotations

import multiprocessing
import os
import threading


def exit_with_parent() -> threading.Thread | None:
    """In a multiprocessing child: start a daemon thread that ends this process
    at once when its parent dies (multiprocessing's parent sentinel, a pipe only
    the parent holds open, reads end-of-file). None outside such a child."""
    parent = multiprocessing.parent_process()
    if parent is None:
        return None

    def watch() -> None:
        parent.join()
        os._exit(1)  # no clean-up: the parent that wanted the result is gone

    t = threading.Thread(target=watch, name="exit-with-parent", daemon=True)
    t.start()
    return t


def skip_teardown_at_exit() -> None:
    """In a worker whose results leave through its queue (the picture painter):
    end the process, once everything else registered to run at exit has run,
    without the interpreter's teardown, which frees every loaded module's objects
    one by one (0.13-0.17 s with matplotlib loaded, and the survey waits for it). The
    standard streams are flushed first; the files it wrote are closed already."""
    import atexit
    import sys

    def end() -> None:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):  # closed, or its reader is gone
                pass
        os._exit(0)

    atexit.register(end)  # registered first, so run last
