"""The vehicle's end of a real MAVLink 2 link over UDP.

``udpout:HOST:PORT`` sends to HOST:PORT from a port of its own and hears the answers
there, as PX4's SITL does towards 14540 (MAVSDK listens with ``udpin://0.0.0.0:14540``);
``udpin:HOST:PORT`` listens and answers whoever spoke last (a client that connects
with ``udpout://``). Each component (autopilot 1, camera 100) sends with its own
MAVLink sequence. A link-loss fault drops everything both ways while it lasts.
"""

from __future__ import annotations

import ipaddress
import socket

from pymavlink.dialects.v20 import common as mav

from sitl.protocol import SYSID


class LinkError(ValueError):
    """An address this link cannot use; the message says why."""


def parse_address(address: str) -> tuple[str, str, int]:
    kind, _, rest = address.partition(":")
    host, _, port = rest.rpartition(":")
    if kind not in ("udpin", "udpout") or not host or not port.isdigit():
        raise LinkError(
            f"--mavlink {address!r}: expected udpout:HOST:PORT or udpin:HOST:PORT"
        )
    if not 0 < int(port) < 65536:
        raise LinkError(f"--mavlink {address!r}: port out of range")
    return kind, host, int(port)


class _Encoder:
    """pymavlink's MAVLink writes through this to the link."""

    def __init__(self, link: UdpLink):
        self.link = link

    def write(self, buf: bytes) -> None:
        self.link.write(buf)


class UdpLink:
    def __init__(self, address: str):
        self.address = address
        kind, host, port = parse_address(address)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        try:
            if kind == "udpin":
                self.sock.bind((host, port))
                self.peer = None
            else:
                loop = ipaddress.ip_address(socket.gethostbyname(host)).is_loopback
                self.sock.bind(("127.0.0.1" if loop else "0.0.0.0", 0))
                self.peer = (host, port)
        except OSError as e:
            self.sock.close()
            raise LinkError(f"--mavlink {address!r}: {e.strerror or e}") from None
        self._encoders: dict[int, mav.MAVLink] = {}
        self._parser = mav.MAVLink(None)
        self._parser.robust_parsing = True
        self.down = False
        self.sent = self.received = 0

    def fileno(self) -> int:
        return self.sock.fileno()

    def send(self, msg, compid: int = 1) -> None:
        enc = self._encoders.get(compid)
        if enc is None:
            enc = mav.MAVLink(_Encoder(self), srcSystem=SYSID, srcComponent=compid)
            self._encoders[compid] = enc
        enc.send(msg)

    def write(self, buf: bytes) -> None:
        if self.down or self.peer is None:
            return
        try:
            self.sock.sendto(buf, self.peer)
            self.sent += 1
        except OSError:  # nobody listening yet (ICMP port unreachable): as a radio
            pass

    def receive(self) -> list:
        out = []
        while True:
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return out
            except OSError:  # ICMP errors from an earlier send
                continue
            if self.down:
                continue
            if self.address.startswith("udpin"):
                self.peer = addr
            msgs = self._parser.parse_buffer(data) or []
            self.received += len(msgs)
            out += [m for m in msgs if m.get_type() != "BAD_DATA"]

    def close(self) -> None:
        self.sock.close()
