"""The parameter protocol: list, read by name or index, set; INT32 bit-for-bit."""

import pytest
from pymavlink.dialects.v20 import common as mav

from sitl.params import INT32, REAL32, Parameters, _to_float


def test_list_sends_every_parameter_with_count_and_index():
    p = Parameters.px4()
    msgs = p.request_list()
    assert len(msgs) == len(p.values)
    assert [m.param_index for m in msgs] == list(range(len(msgs)))
    assert all(m.param_count == len(msgs) for m in msgs)
    names = [
        m.param_id.decode() if isinstance(m.param_id, bytes) else m.param_id
        for m in msgs
    ]
    assert "MIS_TAKEOFF_ALT" in names and "COM_DL_LOSS_T" in names


def test_read_by_name_and_by_index():
    p = Parameters.px4()
    (m,) = p.request_read("RTL_RETURN_ALT", -1)
    assert m.param_value == pytest.approx(60.0) and m.param_type == REAL32
    (m2,) = p.request_read("", m.param_index)
    assert m2.param_id == m.param_id
    assert p.request_read("NO_SUCH_PARAM", -1) == []
    assert p.request_read("", 10_000) == []


def test_set_real_and_int_parameters():
    p = Parameters.px4()
    (m,) = p.set("MIS_TAKEOFF_ALT", 12.5, REAL32)
    assert m.param_value == pytest.approx(12.5) and p["MIS_TAKEOFF_ALT"] == 12.5
    (m,) = p.set("COM_DL_LOSS_T", _to_float(5, INT32), INT32)  # as MAVSDK sends an int
    assert p["COM_DL_LOSS_T"] == 5.0 and m.param_type == INT32
    assert p.set("NO_SUCH_PARAM", 1.0, REAL32) == []


def test_int_values_survive_the_wire():
    p = Parameters.px4(COM_DL_LOSS_T=7)
    (m,) = p.request_read("COM_DL_LOSS_T", -1)

    class Sink:
        def write(self, b):
            pass

    buf = m.pack(mav.MAVLink(Sink(), srcSystem=1, srcComponent=1))
    (back,) = mav.MAVLink(Sink()).parse_buffer(buf)
    import struct

    assert struct.unpack("<i", struct.pack("<f", back.param_value))[0] == 7
