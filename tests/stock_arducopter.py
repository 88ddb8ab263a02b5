"""The stock ArduCopter SITL binary in ../shared/ardupilot-sitl/, run as a user runs
it: its own working folder, ports from ``-I``, ArduPilot's default copter
parameters plus a test's own parameter file, faults raised through its ``SIM_``
parameters over a second MAVLink link (SERIAL1), and a link that can be cut
between it and the ground station."""

from __future__ import annotations

import os
import socket
import subprocess
import threading
import time
from pathlib import Path

import pytest

SITL_DIR = Path(__file__).resolve().parents[2] / "shared" / "ardupilot-sitl"
BINARY = SITL_DIR / "arducopter"


def require_binary() -> Path:
    """The binary, or a plain skip where it is absent (a failure in CI, where
    shared/ is always beside the clone)."""
    if BINARY.exists():
        return BINARY
    why = f"stock ArduCopter SITL not found at {BINARY}"
    if os.environ.get("CI"):
        pytest.fail(why)
    pytest.skip(why)


def _tcp_free(port: int) -> bool:
    with socket.socket() as s:
        try:
            s.bind(("127.0.0.1", port))
            return True
        except OSError:
            return False


def free_instance() -> int:
    """An ``-I`` whose SERIAL0..2 ports (5760 + 10 I, +2, +3) are all free."""
    for i in range(1, 60):
        if all(_tcp_free(5760 + 10 * i + k) for k in (0, 2, 3)):
            return i
    raise RuntimeError("no free ArduPilot SITL instance ports")


class ArduCopter:
    """One `arducopter` process; ``url`` for `survey plot`, ``set_param`` for
    faults, ``stop()`` at the end."""

    def __init__(self, workdir: Path, home, params: dict | None = None, speedup=10):
        binary = require_binary()
        self.workdir = Path(workdir)
        self.workdir.mkdir(parents=True, exist_ok=True)
        self.instance = free_instance()
        defaults = [str(SITL_DIR / "copter.parm")]
        if params:
            extra = self.workdir / "test.parm"
            extra.write_text("".join(f"{k} {v}\n" for k, v in params.items()))
            defaults.append(str(extra))
        lat, lon, alt = home
        self._log = open(self.workdir / "arducopter.log", "w")
        self.proc = subprocess.Popen(
            [
                str(binary),
                "--model",
                "+",
                "--speedup",
                str(speedup),
                "--defaults",
                ",".join(defaults),
                f"-I{self.instance}",
                "-w",
                "--home",
                f"{lat:.7f},{lon:.7f},{alt:.1f},0",
            ],
            cwd=self.workdir,
            stdout=self._log,
            stderr=subprocess.STDOUT,
        )
        self.port = 5760 + 10 * self.instance
        self._fault = None
        t0 = time.monotonic()
        while _tcp_free(self.port):  # listening once its port is taken
            if self.proc.poll() is not None or time.monotonic() - t0 > 20:
                raise RuntimeError(f"arducopter did not start: {self.log()}")
            time.sleep(0.1)

    @property
    def url(self) -> str:
        return f"tcpout://127.0.0.1:{self.port}"

    def log(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return (self.workdir / "arducopter.log").read_text()

    def set_param(self, name: str, value: float, timeout_s: float = 10.0) -> float:
        """PARAM_SET over SERIAL1 (as a second ground station would); the value
        the vehicle then reports."""
        from pymavlink import mavutil

        if self._fault is None:
            self._fault = mavutil.mavlink_connection(
                f"tcp:127.0.0.1:{self.port + 2}", source_system=250
            )
            self._fault.wait_heartbeat(timeout=timeout_s)
        m = self._fault
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout_s:
            m.mav.param_set_send(
                1,
                1,
                name.encode(),
                float(value),
                mavutil.mavlink.MAV_PARAM_TYPE_REAL32,
            )
            r = m.recv_match(type="PARAM_VALUE", blocking=True, timeout=1.0)
            while r is not None and r.param_id != name:
                r = m.recv_match(type="PARAM_VALUE", blocking=True, timeout=1.0)
            if r is not None and abs(r.param_value - value) < 1e-3:
                return r.param_value
        raise AssertionError(f"ArduCopter did not take {name}={value}")

    def stop(self) -> None:
        if self._fault is not None:
            self._fault.close()
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(10)
        self._log.close()


class CuttableLink:
    """A TCP relay between the ground station and the vehicle whose traffic can be
    dropped both ways for a while, as a radio link fades: the connection stays up,
    the bytes are lost."""

    def __init__(self, upstream_port: int):
        self.upstream_port = upstream_port
        self._srv = socket.socket()
        self._srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._srv.bind(("127.0.0.1", 0))
        self._srv.listen(1)
        self.port = self._srv.getsockname()[1]
        self._cut_until = 0.0
        self._stop = False
        self._socks: list[socket.socket] = []
        threading.Thread(target=self._accept, daemon=True).start()

    @property
    def url(self) -> str:
        return f"tcpout://127.0.0.1:{self.port}"

    def cut(self, seconds: float) -> None:
        self._cut_until = time.monotonic() + seconds

    def _accept(self) -> None:
        try:
            down, _ = self._srv.accept()
        except OSError:
            return
        up = socket.create_connection(("127.0.0.1", self.upstream_port))
        self._socks += [down, up]
        for a, b in ((down, up), (up, down)):
            threading.Thread(target=self._pump, args=(a, b), daemon=True).start()

    def _pump(self, src: socket.socket, dst: socket.socket) -> None:
        while not self._stop:
            try:
                data = src.recv(65536)
            except OSError:
                return
            if not data:
                return
            if time.monotonic() < self._cut_until:
                continue  # lost on the air
            try:
                dst.sendall(data)
            except OSError:
                return

    def close(self) -> None:
        self._stop = True
        for s in (self._srv, *self._socks):
            try:
                s.close()
            except OSError:
                pass
