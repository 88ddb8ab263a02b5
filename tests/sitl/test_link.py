"""The vehicle's UDP link: real sockets on loopback, both address forms, link loss."""

import socket
import time

import pytest
from pymavlink.dialects.v20 import common as mav

from sitl.link import LinkError, UdpLink, parse_address


def _gcs_socket():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(2.0)
    return s


def _recv(sock) -> list:
    data, addr = sock.recvfrom(65535)
    return mav.MAVLink(None).parse_buffer(data), addr


def test_udpout_sends_to_the_client_and_hears_its_answers():
    gcs = _gcs_socket()
    link = UdpLink(f"udpout:127.0.0.1:{gcs.getsockname()[1]}")
    try:
        link.send(mav.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3))
        link.send(mav.MAVLink_heartbeat_message(30, 8, 0, 0, 3, 3), compid=100)
        (hb,), addr = _recv(gcs)
        assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
        (cam,), _ = _recv(gcs)
        assert cam.get_srcComponent() == 100 and cam.type == 30
        enc = mav.MAVLink(None, srcSystem=245, srcComponent=190)
        gcs.sendto(mav.MAVLink_param_request_list_message(1, 1).pack(enc), addr)
        got = []
        for _ in range(100):
            got += link.receive()
            if got:
                break
            time.sleep(0.01)
        assert [m.get_type() for m in got] == ["PARAM_REQUEST_LIST"]
        link.down = True  # a link-loss fault: nothing out, nothing in
        link.send(mav.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3))
        gcs.sendto(mav.MAVLink_param_request_list_message(1, 1).pack(enc), addr)
        time.sleep(0.05)
        assert link.receive() == []
        with pytest.raises(socket.timeout):
            gcs.settimeout(0.2)
            gcs.recvfrom(65535)
    finally:
        link.close()
        gcs.close()


def test_udpin_answers_whoever_spoke():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    link = UdpLink(f"udpin:127.0.0.1:{port}")
    gcs = _gcs_socket()
    try:
        link.send(mav.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3))  # nobody yet
        enc = mav.MAVLink(None, srcSystem=245, srcComponent=190)
        gcs.sendto(
            mav.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(enc),
            ("127.0.0.1", port),
        )
        for _ in range(100):
            if link.receive():
                break
            time.sleep(0.01)
        link.send(mav.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3))
        (hb,), _ = _recv(gcs)
        assert hb.type == 2
    finally:
        link.close()
        gcs.close()


@pytest.mark.parametrize(
    "addr", ["tcp:1.2.3.4:5", "udpout:14540", "udpin:host:port", "udpout:h:70000"]
)
def test_bad_addresses_are_refused(addr):
    with pytest.raises(LinkError, match="--mavlink"):
        parse_address(addr)
