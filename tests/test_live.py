"""Live sources against the offline readers: a python-can bus (virtual, udp_multicast on this host),
a growing MCAP file, a paced replay. Each must yield what the offline reader of the same data yields."""

from __future__ import annotations

import threading
import time

import can
import numpy as np
import pytest
from can.interfaces.udp_multicast import UdpMulticastBus

from ingest import McapLogWriter, McapSource, SampleBlock
from ingest.can_source import CanSource
from ingest.live import CanBusSource, follow_mcap, replay, send_log
from monitor.cli import main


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
        assert np.array_equal(np.concatenate([s.values for s in series[name]]), np.concatenate([s.values for s in offline_series[name]]))
    assert live.quality.clean and live.frames_seen == 1000 + 15 + 15


def test_frames_lost_on_a_udp_multicast_bus_are_counted(rig_blf):
    # python-can's UDP multicast bus with TTL 0 (this host only); UDP may drop frames under load:
    # whatever arrives plus what the counter says is missing must be the whole run
    port = 43000 + time.monotonic_ns() % 1000
    opts = {"interface": "udp_multicast", "channel": UdpMulticastBus.DEFAULT_GROUP_IPv4, "port": port, "hop_limit": 0}
    live = CanBusSource(opts, _dbc(), idle_timeout_s=0.7)
    sender = can.Bus(**opts)
    thread = threading.Thread(target=send_log, args=(rig_blf, sender), kwargs={"speed": 1.0})
    thread.start()
    blocks, _ = _by_channel(live)
    thread.join()
    sender.shutdown()
    received = sum(len(b.samples) for b in blocks.get("RigAccel", []))
    dropped = live.quality.dropped_frames_by_channel.get("RigAccel", 0)
    assert received > 0 and received + 30 * dropped <= 30000
    assert received + 30 * dropped >= 30000 - 30 * 20  # only the last frames can vanish unseen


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
