"""The simulator's clock: vehicle time advances in fixed steps of ``dt``; wall time
follows at ``1 / speedup`` of it. Everything the vehicle stamps is vehicle time.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

MAX_LAG_S = 0.5  # wall seconds behind before the clock stops trying to catch up


@dataclass
class SimClock:
    dt_s: float = 0.02
    speedup: float = 1.0  # math.inf: as fast as the CPU goes
    steps: int = 0
    _wall0: float = field(default=0.0, repr=False)
    _sim0: float = field(default=0.0, repr=False)
    slips: int = 0  # how often it fell MAX_LAG_S behind and let the lag go

    def __post_init__(self):
        if not self.dt_s > 0:
            raise ValueError("dt must be positive")
        if not self.speedup > 0:
            raise ValueError("speedup must be positive")

    @property
    def time_s(self) -> float:
        return self.steps * self.dt_s

    def start(self) -> None:
        self._wall0, self._sim0 = time.monotonic(), self.time_s

    def tick(self) -> None:
        self.steps += 1

    def wall_due(self) -> float:
        """The wall time (monotonic) at which the current vehicle time is due."""
        if math.isinf(self.speedup):
            return -math.inf
        return self._wall0 + (self.time_s - self._sim0) / self.speedup

    def wait_s(self) -> float:
        """Seconds to sleep before the next step; re-bases when far behind."""
        now = time.monotonic()
        due = self.wall_due()
        if now - due > MAX_LAG_S:
            self.slips += 1
            self._wall0, self._sim0 = now, self.time_s
            return 0.0
        return max(0.0, due - now)
