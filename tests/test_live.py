"""Live sources against the offline readers: a python-can bus (virtual; a lossy link on it),
a growing MCAP file, a paced replay. Each must yield what the offline reader of the same data yields."""

from __future__ import annotations

import threading
import time

import can
import numpy as np
import pytest

from ingest import McapLogWriter, McapSource, SampleBlock
from ingest.can_source import CanSource
from ingest.live import CanBusSource, follow_mcap, replay, send_log
from monitor.cli import main

# paced live sources (a replay at a speed, a bus, a growing file) shed what a starved worker cannot
# take: these run on their own after the parallel part of the suite (pyproject's serial marker)
pytestmark = pytest.mark.serial


def _dbc():
    from monitor.config import builtin_configs, load_config

    return load_config(builtin_configs()["scuffing-rig"]).dbc


@pytest.fixture(scope="module")
def rig_blf(tmp_path_factory):
    path = tmp_path_factory.mktemp("live") / "run.blf"
    sim = ["--speed-rpm", "1200", "--torque-nm", "20", "--oil-temp-c", "50", "--duration-s", "1.5"]
    assert main(["simulate", "--gearbox", "scuffing-rig", *sim, "--out", str(path)]) == 0
    return path


def _by_channel(items):
    blocks, series = {}, {}
    for it in items:
        if isinstance(it, SampleBlock):
            blocks.setdefault(it.channel, []).append(it)
        else:
            series.setdefault(it.channel, []).append(it)
    return blocks, series


def test_virtual_bus_yields_the_offline_blocks(rig_blf):
    offline_blocks, offline_series = _by_channel(CanSource(rig_blf, _dbc()))
    channel = f"gearwatch-test-{time.monotonic_ns()}"
    live = CanBusSource({"interface": "virtual", "channel": channel}, _dbc(), idle_timeout_s=0.5)
    sender = can.Bus(interface="virtual", channel=channel, preserve_timestamps=True)
    thread = threading.Thread(target=send_log, args=(rig_blf, sender), kwargs={"speed": None})
    thread.start()
    blocks, series = _by_channel(live)
    thread.join()
    sender.shutdown()
    got = np.concatenate([b.samples for b in blocks["RigAccel"]])
    want = np.concatenate([b.samples for b in offline_blocks["RigAccel"]])
    assert np.array_equal(got, want) and len(got) == 30000
    assert blocks["RigAccel"][0].start_ns == offline_blocks["RigAccel"][0].start_ns  # the same counter clock
    for name in offline_series:
        assert np.array_equal(
            np.concatenate([s.values for s in series[name]]), np.concatenate([s.values for s in offline_series[name]])
        )
    assert live.quality.clean and live.frames_seen == 1000 + 15 + 15


class _LossyBus:
    """A sender that loses every `every`-th accelerometer frame on the way (as a loaded bus or a
    UDP link does); python-can's virtual bus itself never loses one."""

    def __init__(self, bus, every: int, arbitration_id: int) -> None:
        self.bus, self.every, self.arbitration_id = bus, every, arbitration_id
        self.seen = self.lost = 0

    def send(self, msg, timeout=None):
        if msg.arbitration_id == self.arbitration_id:
            self.seen += 1
            if self.seen % self.every == 0:
                self.lost += 1
                return
        self.bus.send(msg, timeout)


def test_frames_lost_on_a_live_bus_are_counted(rig_blf):
    # every 7th RigAccel frame (0x100, 30 samples each) never arrives: the sample counter must
    # account for each one, and what arrived plus what is missing must be the whole run
    channel = f"gearwatch-lossy-{time.monotonic_ns()}"
    live = CanBusSource({"interface": "virtual", "channel": channel}, _dbc(), idle_timeout_s=0.5)
    sender = can.Bus(interface="virtual", channel=channel, preserve_timestamps=True)
    lossy = _LossyBus(sender, 7, 0x100)
    thread = threading.Thread(target=send_log, args=(rig_blf, lossy), kwargs={"speed": None})
    thread.start()
    blocks, _ = _by_channel(live)
    thread.join()
    sender.shutdown()
    received = sum(len(b.samples) for b in blocks.get("RigAccel", []))
    dropped = live.quality.dropped_frames_by_channel.get("RigAccel", 0)
    assert lossy.seen == 1000 and lossy.lost == 142  # 1000 frames, every 7th lost
    assert dropped == lossy.lost  # 1000 = 7 * 142 + 6: the last frame arrives, so every loss is seen
    assert received == 30 * (1000 - 142)


def test_a_bus_source_is_a_context_manager():
    channel = f"gearwatch-ctx-{time.monotonic_ns()}"
    with CanBusSource({"interface": "virtual", "channel": channel}, _dbc(), idle_timeout_s=0.05) as live:
        assert list(live) == []  # nothing on the bus: the idle timeout ends the stream
        assert live._closed  # the bus it opened is shut down when the stream ends
    assert live.stop.is_set()


def test_a_growing_mcap_is_read_while_it_is_written(tmp_path):
    path = tmp_path / "growing.mcap"
    block = np.sin(np.arange(2000) * 0.1).astype(np.float32)
    started = threading.Event()

    def write():
        with McapLogWriter(path, atomic=False, chunk_size=16 << 10, compression="none") as w:
            started.set()
            for i in range(30):
                w.write_block(SampleBlock("/a", i * 100_000_000, 20000.0, block + i, i, "m/s^2"))
                w.flush()
                time.sleep(0.02)

    thread = threading.Thread(target=write)
    thread.start()
    started.wait()
    got = [b for b in follow_mcap(path, idle_timeout_s=1.0) if isinstance(b, SampleBlock)]
    thread.join()
    offline = [b for b in McapSource(path) if isinstance(b, SampleBlock)]
    assert len(got) == len(offline) == 30
    assert all(np.array_equal(a.samples, b.samples) and a.start_ns == b.start_ns for a, b in zip(got, offline, strict=True))


def test_replay_paces_items_by_their_time(tmp_path):
    path = tmp_path / "r.mcap"
    with McapLogWriter(path) as w:
        for i in range(10):  # 1 s of data
            w.write_block(SampleBlock("/a", i * 100_000_000, 20000.0, np.zeros(2000, np.float32), i, "m/s^2"))
    t0 = time.monotonic()
    items = list(replay(McapSource(path), speed=10.0))
    elapsed = time.monotonic() - t0
    assert len(items) == 10 and 0.085 <= elapsed < 0.6  # 0.9 s of block ends at 10x: 0.09 s
    assert [b.start_ns for b in items] == [i * 100_000_000 for i in range(10)]


def test_socketcan_when_the_host_has_a_vcan(rig_blf):
    try:
        bus = can.Bus(interface="socketcan", channel="vcan0", fd=True)
    except (OSError, can.CanError, ValueError) as exc:
        pytest.skip(f"no SocketCAN vcan0 on this host ({exc}); 'ip link add vcan0 type vcan' needs root and the vcan module")
    live = CanBusSource(bus, _dbc(), idle_timeout_s=0.5)
    sender = can.Bus(interface="socketcan", channel="vcan0", fd=True)
    thread = threading.Thread(target=send_log, args=(rig_blf, sender), kwargs={"speed": 1.0})
    thread.start()
    blocks, _ = _by_channel(live)
    thread.join()
    sender.shutdown()
    bus.shutdown()
    received = sum(len(b.samples) for b in blocks.get("RigAccel", []))
    assert received + 30 * live.quality.dropped_frames_by_channel.get("RigAccel", 0) == 30000
