"""`survey plot --process` waits for the camera to finish its video on the SD card:
as long as the hidden .part file grows, not a fixed time; a stalled one gives up."""

from __future__ import annotations

import threading
import time

from mission.cli_flight import newest_video


def test_waits_while_the_video_grows_then_takes_it(tmp_path):
    d = tmp_path / "DCIM" / "100MEDIA"
    d.mkdir(parents=True)
    part, final = d / ".VID_0001.part.MP4", d / "VID_0001.MP4"
    started = time.time()

    def camera():
        with open(part, "wb") as f:
            for _ in range(12):  # 2.4 s of writing: longer than stall_s
                f.write(b"\0" * 1000)
                f.flush()
                time.sleep(0.2)
        part.rename(final)

    t = threading.Thread(target=camera)
    t.start()
    time.sleep(0.1)
    assert newest_video(tmp_path, started, stall_s=1.0) == final
    t.join()


def test_a_stalled_part_file_is_given_up(tmp_path):
    d = tmp_path / "DCIM" / "100MEDIA"
    d.mkdir(parents=True)
    (d / ".VID_0001.part.MP4").write_bytes(b"\0" * 10)
    t0 = time.monotonic()
    assert newest_video(tmp_path, time.time() - 5, stall_s=1.0) is None
    assert time.monotonic() - t0 < 5
