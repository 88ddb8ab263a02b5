"""Child processes that end with the process that started them.

A worker started with multiprocessing's spawn (the picture painter, the
pycolmap reconstruction, the simulated camera) holds its own queue's pipe ends,
so it never reads an end-of-file when its parent dies: killed with SIGKILL (as
dask's nanny kills a worker that does not stop at Ctrl-C), the parent leaves it
running, holding the terminal's or the caller's stdout open. Each such child
calls ``exit_with_parent`` first thing.
"""

from __future__ import annotations

import os
import threading

# how often the child looks for its parent: a person's Ctrl-C, or a lost dask
# worker, is answered within a second
PARENT_POLL_S = 0.5


def exit_with_parent(
    parent_pid: int, poll_s: float = PARENT_POLL_S
) -> threading.Thread:
    """Start a daemon thread that ends this process at once when ``parent_pid``
    is no longer its parent (the parent died and the child was re-parented)."""

    def watch() -> None:
        ev = threading.Event()
        while os.getppid() == parent_pid:
            ev.wait(poll_s)
        os._exit(1)  # no clean-up: the parent that wanted the result is gone

    t = threading.Thread(target=watch, name="exit-with-parent", daemon=True)
    t.start()
    return t
