"""Text CAN logs cut mid-line (ASC, TRC, candump): a frame that lost data bytes is left out and
counted (the file damaged); a last line without its end and a missing ASC 'End TriggerBlock' are
noted in the data-quality report (complete real logs end so too), never silent."""

from __future__ import annotations

import can

from ingest.can_io import read_can_log
from tests.conftest import shared_data


def _cut(tmp_path, name, raw, at):
    path = tmp_path / name
    path.write_bytes(raw[:at])
    return path


def test_an_asc_cut_inside_a_frames_data(tmp_path):
    raw = shared_data("can", "python-can", "test_CanMessage.asc").read_bytes()
    at = raw.index(b"09 08 07") + 5  # the first frame's data: "09 08" of its 8 bytes
    frames = read_can_log(_cut(tmp_path, "cut.asc", raw, at))
    q = frames.quality
    assert len(list(can.LogReader(str(tmp_path / "cut.asc")))) == 1  # python-can keeps a 2-byte frame of DLC 8
    assert len(frames) == 0  # gearwatch leaves the damaged frame out, and says so
    assert q.truncated
    assert q.skipped_by_reason == {"frame cut at the end of the file": 1}
    assert any("no 'End TriggerBlock'" in n for n in q.notes)


def test_an_asc_without_its_end_block(tmp_path):
    raw = shared_data("can", "python-can", "test_CanMessage.asc").read_bytes()
    at = raw.index(b"End TriggerBlock")  # complete lines, the closing line gone
    frames = read_can_log(_cut(tmp_path, "noend.asc", raw, at))
    assert len(frames) == 2 and not frames.quality.truncated
    assert frames.quality.notes == [
        f"{tmp_path / 'noend.asc'}: no 'End TriggerBlock' at its end: the log may have been cut short"
    ]


def test_a_trc_cut_inside_its_last_frame(tmp_path):
    raw = shared_data("can", "python-can", "test_CanMessage.trc").read_bytes()
    at = raw.rindex(b"05 0C 00") + 5
    frames = read_can_log(_cut(tmp_path, "cut.trc", raw, at))
    assert len(frames) == 1 and frames.quality.truncated
    assert frames.quality.skipped_by_reason["frame cut at the end of the file"] == 1


def test_a_candump_cut_mid_line(tmp_path):
    path = tmp_path / "cut.log"
    path.write_bytes(b"(1436509052.249713) vcan0 123#DEADBEEF\n(1436509052.249714) vcan0 123#DEAD")
    frames = read_can_log(path)
    # candump writes no length: "DEAD" reads as a 2-byte frame, and the report says the line may be cut
    assert len(frames) == 2
    assert any("no line end ('(1436509052.249714) vcan0 123#DEAD')" in n for n in frames.quality.notes)


def test_a_candump_cut_inside_its_id_is_a_bad_line(tmp_path):
    path = tmp_path / "cut2.log"
    path.write_bytes(b"(1436509052.249713) vcan0 123#DEADBEEF\n(1436509052.249714) vca")
    frames = read_can_log(path)
    assert len(frames) == 1 and frames.quality.skipped_by_reason == {"candump line that does not parse": 1}
