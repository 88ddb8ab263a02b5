"""The simulator's main loop: it owns the clock and the link, feeds the vehicle
what arrives, steps it, and sends what it says; the vehicle's messages to the
ground station are echoed to the console with their vehicle time.
"""

from __future__ import annotations

import os
import select
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from sitl.autopilot import Autopilot
from sitl.clock import SimClock
from sitl.link import UdpLink
from sitl.protocol import COMPID

DEBUG = bool(os.environ.get("SITL_DEBUG"))  # echo every command that arrives


@dataclass
class Simulator:
    autopilot: Autopilot
    link: UdpLink
    clock: SimClock
    components: list = field(default_factory=list)  # the camera, when it flies
    log: Callable[[str], None] | None = print
    errors: int = 0  # messages that raised in a handler (tests assert none)
    _mode: object = None
    _armed: bool = False

    def _send(self, msgs, compid: int = COMPID) -> None:
        for m in msgs:
            if m is None:
                continue
            if isinstance(m, tuple):  # a component speaking for another (the manager)
                self.link.send(m[1], m[0])
                continue
            self.link.send(m, compid)
            if self.log and m.get_type() == "STATUSTEXT":
                self._say(m.text)

    def _say(self, text: str) -> None:
        self.log(f"[{self.autopilot.time_s:8.2f} s] {text}")

    def _receive(self) -> None:
        wall = time.monotonic()
        for m in self.link.receive():
            if DEBUG and m.get_type() in ("COMMAND_LONG", "COMMAND_INT"):
                self._say(
                    f"<- {m.get_type()} {m.command} to {m.target_component} p1={m.param1}"
                )
            try:
                self._send(self.autopilot.handle(m, wall))
                for c in self.components:
                    self._send(c.handle(m, wall), c.compid)
            except (
                Exception
            ) as e:  # a message we cannot digest must not down the vehicle
                self.errors += 1
                if self.log:
                    self._say(f"could not handle {m.get_type()}: {e!r}")

    def step(self) -> None:
        ap = self.autopilot
        lost = ap.cfg.faults.active("link-loss", ap.time_s, ap.first_armed_s)
        self.link.down = lost is not None
        self._send(ap.step(time.monotonic()))
        for c in self.components:
            self._send(c.step(time.monotonic()), c.compid)
        self.clock.tick()
        if self.log and (ap.nav.mode != self._mode or ap.state.armed != self._armed):
            self._mode, self._armed = ap.nav.mode, ap.state.armed
            self._say(f"{'armed' if self._armed else 'disarmed'}, {self._mode.name}")

    def run(
        self, duration_s: float | None = None, stop: Callable[[], bool] = lambda: False
    ) -> None:
        """Until ``stop()`` says so, or ``duration_s`` of vehicle time."""
        self.clock.start()
        while not stop():
            if duration_s is not None and self.clock.time_s >= duration_s:
                return
            self._receive()
            wait = self.clock.wait_s()
            if wait > 0:
                select.select([self.link], [], [], wait)
                continue
            self.step()
