"""The mission protocol, vehicle side: uploads, downloads, clears, set current."""

from pymavlink.dialects.v20 import common as mav

from sitl.missions import Item, MissionStore

GCS = (245, 190)
M, FENCE = mav.MAV_MISSION_TYPE_MISSION, mav.MAV_MISSION_TYPE_FENCE


def items(n, mtype=M):
    return [
        Item(
            i,
            mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            mav.MAV_CMD_NAV_WAYPOINT,
            0,
            1,
            0.0,
            2.0,
            0.0,
            float("nan"),
            389412000 + i * 100,
            -923190000 + i * 100,
            20.0,
            mtype,
        )
        for i in range(n)
    ]


def upload(store, plan, mtype=M):
    replies = store.handle(
        mav.MAVLink_mission_count_message(1, 1, len(plan), mtype), GCS
    )
    while replies and replies[0].get_type() == "MISSION_REQUEST_INT":
        seq = replies[0].seq
        replies = store.handle(plan[seq].to_message((1, 1)), GCS)
    return replies


def download(store, mtype=M):
    (count,) = store.handle(mav.MAVLink_mission_request_list_message(1, 1, mtype), GCS)
    got = []
    for seq in range(count.count):
        (item,) = store.handle(
            mav.MAVLink_mission_request_int_message(1, 1, seq, mtype), GCS
        )
        got.append(Item.from_message(item))
    return got


def test_upload_then_download_round_trip_identical():
    store, plan = MissionStore(), items(7)
    (ack,) = upload(store, plan)
    assert ack.get_type() == "MISSION_ACK" and ack.type == mav.MAV_MISSION_ACCEPTED
    assert ack.target_system == GCS[0]
    assert download(store) == plan


def test_fence_and_rally_are_kept_apart_from_the_mission():
    store = MissionStore()
    upload(store, items(3))
    upload(store, items(4, FENCE), FENCE)
    assert len(download(store)) == 3 and len(download(store, FENCE)) == 4


def test_out_of_order_item_is_asked_for_again():
    store, plan = MissionStore(), items(3)
    (req,) = store.handle(mav.MAVLink_mission_count_message(1, 1, 3, M), GCS)
    assert req.seq == 0
    (req,) = store.handle(plan[1].to_message((1, 1)), GCS)  # skipped item 0
    assert req.get_type() == "MISSION_REQUEST_INT" and req.seq == 0
    assert store.pending().seq == 0  # what the runner re-sends after a timeout


def test_clear_set_current_and_bad_requests():
    store = MissionStore()
    upload(store, items(5))
    (cur,) = store.handle(mav.MAVLink_mission_set_current_message(1, 1, 3), GCS)
    assert cur.get_type() == "MISSION_CURRENT" and cur.seq == 3 and cur.total == 5
    (ack,) = store.handle(mav.MAVLink_mission_request_int_message(1, 1, 9, M), GCS)
    assert ack.type == mav.MAV_MISSION_INVALID_SEQUENCE
    (ack,) = store.handle(mav.MAVLink_mission_clear_all_message(1, 1, M), GCS)
    assert ack.type == mav.MAV_MISSION_ACCEPTED and download(store) == []


def test_upload_fault_refuses_the_plan():
    store = MissionStore(fail_uploads=True)
    (ack,) = upload(store, items(2))
    assert ack.type == mav.MAV_MISSION_ERROR and download(store) == []


def test_ardupilot_check_refuses_a_nan_where_arducopter_does():
    """The ArduCopter personality's upload stops at the first item ArduPilot's
    mission check refuses, with its MAV_MISSION_INVALID_PARAMn, and keeps the plan
    on board; NaN yaw on a waypoint passes; PX4's store takes both."""
    from dataclasses import replace

    from sitl.missions import ardupilot_item_check

    good = items(3)
    store = MissionStore(item_check=ardupilot_item_check)
    assert upload(store, good)[0].type == mav.MAV_MISSION_ACCEPTED
    nan = float("nan")
    bad = [*good[:2], replace(good[2], command=1000, param2=nan, param3=nan)]
    r = upload(store, bad)
    assert r[0].get_type() == "MISSION_ACK"
    assert r[0].type == mav.MAV_MISSION_INVALID_PARAM2
    assert store.mission == good  # the plan on board stays as it was
    inf = [*good[:2], replace(good[2], param1=float("inf"))]
    assert upload(store, inf)[0].type == mav.MAV_MISSION_INVALID_PARAM1
    assert upload(MissionStore(), bad)[0].type == mav.MAV_MISSION_ACCEPTED
