"""ROS 2 recordings: Imu and Temperature decoded in bulk, split bags as one recording, rosbag2's own
test bags. The writer and the reference decoder are mcap-ros2-support's."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from mcap_ros2.writer import Writer as Ros2Writer

from ingest import IngestError, McapSource, open_log
from ingest.ros2 import IMU_SCHEMA_TEXT, TEMPERATURE_SCHEMA_TEXT
from tests.conftest import TESTDATA, shared_data


def read_ros2_messages(path: str, topics=None):
    """mcap-ros2-support's decoder, message by message (the reference)."""
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        yield from (m for _, _, _, m in reader.iter_decoded_messages(topics=topics, log_time_order=False))


T0 = 1_700_000_000_000_000_000
RATE = 1000.0


def _imu(sec_ns: int, ax: float, ay: float, az: float, frame: str = "imu_link") -> dict:
    return {
        "header": {"stamp": {"sec": sec_ns // 1_000_000_000, "nanosec": sec_ns % 1_000_000_000}, "frame_id": frame},
        "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
        "orientation_covariance": [0.0] * 9,
        "angular_velocity": {"x": 0.1, "y": 0.2, "z": 0.3},
        "angular_velocity_covariance": [0.0] * 9,
        "linear_acceleration": {"x": ax, "y": ay, "z": az},
        "linear_acceleration_covariance": [0.0] * 9,
    }


def _write_imu(path, n: int, *, start: int = 0, skip: range = range(0), jitter_ns: int = 20_000, seed: int = 0):
    """`n` Imu samples at 1 kHz (x: 50 Hz sine, y: 0.5, z: 9.81) with jittered stamps, and a 10 Hz
    Temperature; samples in `skip` are not written (a gap)."""
    rng = np.random.default_rng(seed)
    with open(path, "wb") as f:
        w = Ros2Writer(f)
        imu = w.register_msgdef("sensor_msgs/msg/Imu", IMU_SCHEMA_TEXT)
        temp = w.register_msgdef("sensor_msgs/msg/Temperature", TEMPERATURE_SCHEMA_TEXT)
        for k in range(start, start + n):
            if k in skip:
                continue
            t = T0 + round(k * 1e9 / RATE)
            stamp = t + int(rng.integers(0, jitter_ns))
            w.write_message("/imu/data", imu, _imu(stamp, math.sin(2 * math.pi * 50 * k / RATE), 0.5, 9.81), log_time=stamp)
            if k % 100 == 0:
                msg = {
                    "header": {"stamp": {"sec": t // 10**9, "nanosec": t % 10**9}, "frame_id": "oil"},
                    "temperature": 40.0 + k / 1000,
                    "variance": 0.0,
                }
                w.write_message("/oil/temperature", temp, msg, log_time=t)
        w.finish()


def test_imu_axes_come_back_as_blocks_equal_to_the_reference_decoder(tmp_path):
    path = tmp_path / "imu.mcap"
    _write_imu(path, 3000)
    src = McapSource(path)
    items = list(src)
    blocks = {}
    for it in items:
        if hasattr(it, "samples"):
            blocks.setdefault(it.channel, []).append(it)
    assert set(blocks) == {f"/imu/data/linear_acceleration/{a}" for a in "xyz"}
    x = np.concatenate([b.samples for b in blocks["/imu/data/linear_acceleration/x"]])
    ref = [m.linear_acceleration.x for m in read_ros2_messages(str(path), topics=["/imu/data"])]
    assert np.array_equal(x, np.asarray(ref))  # bit for bit, the reference decoder's values
    assert np.all(np.concatenate([b.samples for b in blocks["/imu/data/linear_acceleration/z"]]) == 9.81)
    first = blocks["/imu/data/linear_acceleration/x"][0]
    assert first.rate_hz == 1000.0  # mean stamp step, 4 significant digits
    # contiguous blocks on one grid: each starts where the last one ended
    b = blocks["/imu/data/linear_acceleration/x"]
    for a, c in itertools.pairwise(b):
        assert c.start_ns - a.start_ns == len(a.samples) * 1_000_000
    q = src.quality
    assert not q.gaps_by_channel and not q.skipped_by_reason
    clock = q.clock_by_channel["/imu/data/linear_acceleration/x"]
    assert abs(clock["drift_ppm"]) < 5 and clock["jitter_us"] == pytest.approx(20 / math.sqrt(12), rel=0.2)  # U(0, 20 us)
    temps = [it for it in items if it.channel == "/oil/temperature"]
    assert len(temps) == 30 and temps[1].values[0] == pytest.approx(40.1) and temps[0].unit == "degC"


def test_a_gap_in_the_stamps_is_reported(tmp_path):
    path = tmp_path / "gap.mcap"
    _write_imu(path, 2000, skip=range(700, 750))
    src = McapSource(path, sample_rates_hz={"/imu/data": 1000.0})
    blocks = [b for b in src if getattr(b, "channel", "") == "/imu/data/linear_acceleration/x"]
    assert sum(len(b.samples) for b in blocks) == 1950
    assert src.quality.gaps_by_channel == {"/imu/data/linear_acceleration/x": 1}
    assert "about 50 sample(s) missing" in src.quality.errors[0]
    after = [b for b in blocks if b.start_ns >= T0 + 750 * 1_000_000]
    assert after and abs(after[0].start_ns - (T0 + 750 * 1_000_000)) < 20_000  # resumes at the stamp after the gap


def test_a_split_recording_reads_as_one(tmp_path):
    bag = tmp_path / "bag"
    bag.mkdir()
    _write_imu(bag / "bag_0.mcap", 1500, seed=1)
    _write_imu(bag / "bag_1.mcap", 1500, start=1500, seed=2)
    whole = tmp_path / "whole.mcap"
    _write_imu(whole, 3000, seed=3)
    src = open_log(bag)
    x = [b for b in src if getattr(b, "channel", "") == "/imu/data/linear_acceleration/x"]
    assert sum(len(b.samples) for b in x) == 3000 and not src.quality.gaps_by_channel
    ref = np.concatenate([b.samples for b in McapSource(whole) if getattr(b, "channel", "") == "/imu/data/linear_acceleration/x"])
    np.testing.assert_array_equal(np.concatenate([b.samples for b in x]), ref)


def test_metadata_yaml_orders_the_files_of_a_bag(tmp_path):
    # rosbag2 writes metadata.yaml; its relative_file_paths order wins over the file names' order.
    # A YAML flow list, quoted names and a block scalar elsewhere are read as a YAML parser reads them.
    bag = tmp_path / "bag"
    bag.mkdir()
    _write_imu(bag / "z_first.mcap", 1500, seed=1)
    _write_imu(bag / "a_second.mcap", 1500, start=1500, seed=2)
    (bag / "metadata.yaml").write_text(
        "rosbag2_bagfile_information:\n"
        "  version: 5\n"
        "  relative_file_paths: ['z_first.mcap', \"a_second.mcap\"]\n"
        "  custom_data: |\n    - not_a_file.mcap\n"
    )
    src = open_log(bag)
    assert [f.name for f in src.files] == ["z_first.mcap", "a_second.mcap"]
    x = [b for b in src if getattr(b, "channel", "") == "/imu/data/linear_acceleration/x"]
    assert sum(len(b.samples) for b in x) == 3000 and not src.quality.gaps_by_channel


def test_broken_metadata_yaml_is_named(tmp_path):
    bag = tmp_path / "bag"
    bag.mkdir()
    _write_imu(bag / "bag_0.mcap", 100, seed=1)
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: {relative_file_paths: [unclosed\n")
    with pytest.raises(IngestError, match=r"metadata.yaml: not valid YAML"):
        open_log(bag)
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information:\n  relative_file_paths: 7\n")
    with pytest.raises(IngestError, match="relative_file_paths = 7: expected a list"):
        open_log(bag)


ROSBAGS = (
    sorted({p.parent.relative_to(TESTDATA).as_posix() for p in (TESTDATA / "extra" / "rosbag2").rglob("*.mcap")})
    if TESTDATA.is_dir()
    else []
)


@pytest.mark.parametrize("folder", ROSBAGS or ["(no shared test data)"])
def test_rosbag2_test_bags_read(folder):
    # rosbag2's own bags: std_msgs/String, test_msgs, service events. Nothing of them is a gearwatch
    # channel; every message is counted as passed over, and the split bag reads as one recording.
    path = shared_data(*folder.split("/"))
    src = open_log(path)
    assert list(src) == []
    q = src.quality
    reference = 0
    for f in src.files:
        with open(f, "rb") as fh:
            reference += sum(1 for _ in make_reader(fh).iter_messages(log_time_order=False))  # the mcap library's count
    assert q.messages == reference > 0
    assert sum(q.skipped_by_reason.values()) == q.messages and not q.truncated
    if folder.endswith("multiple_files"):
        assert [f.name for f in src.files] == ["multiple_files_0.mcap", "multiple_files_1.mcap"]


def test_analyze_an_imu_recording(tmp_path, capsys):
    import json

    from monitor.cli import main
    from monitor.config import builtin_configs

    text = builtin_configs()["scuffing-rig"].read_text()
    text = text.replace('topic = "/rig/accel/pinion_housing"', 'topic = "/imu/data/linear_acceleration/x"')
    text = text.replace("rate_hz = 20000                    # paper b section 4: 20 kHz accelerometers", "rate_hz = 1000")
    text = text.replace("housing_mode_hz = 1000.0\n", "").replace("housing_damping_ratio = 0.01\n", "")
    text = text.replace("housing_mode_gain = 4.0\n", "")  # a 1 kHz IMU sees no 1 kHz housing mode
    text = text.replace("speed_range_rpm = [0, 1500]", "speed_range_rpm = [0, 300]").replace(
        "rated_speed_rpm = 1200", "rated_speed_rpm = 187.5"
    )
    text = text.replace("test_speeds_rpm = [400, 800, 1200]", "test_speeds_rpm = [187.5]")
    cfg = tmp_path / "imu.toml"
    cfg.write_text(text)
    path = tmp_path / "imu.mcap"
    _write_imu(path, 4000)
    assert (
        main(["analyze", str(path), "--gearbox", str(cfg), "--speed-rpm", "187.5", "--out", str(tmp_path / "o"), "--json"]) == 0
    )
    summary = json.loads(capsys.readouterr().out)
    ch = summary["channels"]["accel_pinion"]
    # the 50 Hz sine (amplitude 1, mean 0): RMS 1/sqrt 2; 16 teeth at 187.5 rpm mesh at 50 Hz
    assert ch["rms_mean"] == pytest.approx(1 / math.sqrt(2), rel=1e-3)
    assert ch["mesh_measured_hz"] == pytest.approx(50.0, abs=0.01)
