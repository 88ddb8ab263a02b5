"""The live flight display (rich): phase, waypoint, distance, altitude, battery,
elapsed and remaining time, mode and link, redrawn in place on a terminal; on a
pipe, only the messages go out (one line each)."""

from __future__ import annotations

import math
import sys

from rich.console import Console
from rich.live import Live
from rich.table import Table


def _n(v, unit: str, nd: int = 1) -> str:
    return "-" if v is None or not math.isfinite(v) else f"{v:.{nd}f} {unit}"


def _clock(s: float) -> str:
    m, sec = divmod(int(max(s, 0)), 60)
    return f"{m}:{sec:02d}"


class FlightDisplay:
    def __init__(self, console: Console | None = None):
        self.console = console or Console(stderr=False)
        self.live: Live | None = None
        if self.console.is_terminal:
            self.live = Live(
                console=self.console, refresh_per_second=4, transient=False
            )

    def __enter__(self):
        if self.live:
            self.live.__enter__()
        return self

    def __exit__(self, *exc):
        if self.live:
            self.live.__exit__(*exc)

    def say(self, text: str) -> None:
        self.console.print(text, highlight=False, soft_wrap=True)
        if not self.console.is_terminal:
            sys.stdout.flush()

    def update(self, st: dict) -> None:
        if not self.live:
            return
        t = Table(show_header=False, box=None, pad_edge=False)
        t.add_row("phase", st["phase"], "mode", st["mode"] or "-")
        t.add_row("waypoint", st["waypoint"], "to it", _n(st["distance_m"], "m"))
        t.add_row(
            "altitude", _n(st["alt_m"], "m"), "battery", _n(st["battery_pct"], "%", 0)
        )
        t.add_row(
            "elapsed", _clock(st["elapsed_s"]), "remaining", _clock(st["remaining_s"])
        )
        t.add_row("link", st["link"], "", "")
        self.live.update(t)
