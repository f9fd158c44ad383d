"""gearwatch's own CAN layout (configs/gearwatch-rig.dbc): simulate to BLF and candump, read back on the
counter clock, and hold the features to the MCAP path of the same run."""

from __future__ import annotations

import json

import can
import numpy as np
import pandas as pd
import pytest

from ingest import IngestError, open_log
from ingest.can_io import write_can_log
from monitor.cli import main

SIM = [
    "--speed-rpm",
    "1200",
    "--torque-nm",
    "20",
    "--oil-temp-c",
    "40:80",
    "--duration-s",
    "3",
]  # 60000 samples: 2000 whole frames


@pytest.fixture(scope="module")
def three_logs(tmp_path_factory):
    """One simulated run written as MCAP, BLF and candump."""
    d = tmp_path_factory.mktemp("can-rig")
    for suffix in ("mcap", "blf", "log"):
        assert main(["simulate", "--gearbox", "scuffing-rig", *SIM, "--out", str(d / f"run.{suffix}")]) == 0
    return d


def _analyze(log, out, capsys) -> tuple[pd.DataFrame, dict]:
    assert main(["analyze", str(log), "--gearbox", "scuffing-rig", "--out", str(out), "--json", "--no-report"]) == 0
    summary = json.loads(capsys.readouterr().out)
    return pd.read_parquet(out / "features.parquet"), summary


@pytest.mark.parametrize("suffix", ["blf", "log"])
def test_can_logs_give_the_features_of_the_mcap_path(three_logs, tmp_path, capsys, suffix):
    ref, _ = _analyze(three_logs / "run.mcap", tmp_path / "m", capsys)
    got, summary = _analyze(three_logs / f"run.{suffix}", tmp_path / suffix, capsys)
    assert got.shape == ref.shape and len(got) == 5  # 3 s: 1 s windows, 50 % overlap
    q = summary["logs"][0]["quality"]
    assert q["clean"] and q["messages_by_channel"] == {"0x100": 2000, "0x200": 30, "0x201": 30}  # 60000 / 30 frames; 10 Hz
    assert q["clock_by_channel"]["RigAccel"]["anchor_ns"] == 1_739_404_800_000_000_000  # RUN_EPOCH_NS exactly
    for col in ref.columns:
        if col == "log":
            continue
        a, b = ref[col].to_numpy(dtype=float), got[col].to_numpy(dtype=float)
        if col in ("window", "start_ns", "end_ns", "time_s"):
            assert np.array_equal(a, b), col  # the same windows, on the same clock
        else:
            # MCAP holds float32 samples; the CAN path the int16 * 0.01 values they round from.
            # The twin's residuals are differences of logs in sigma units, and a bearing line's
            # prominence a log ratio in dB (2e-6 of an amplitude is 1.7e-5 dB): absolute tolerances
            atol = 1e-6 if col.startswith("twin.residual") else 1e-4 if col.endswith("_db") else 1e-9
            np.testing.assert_allclose(b, a, rtol=2e-6, atol=atol, err_msg=col)


def _frames(path):
    return list(can.LogReader(str(path)))


def test_dropped_frames_are_reported_exactly(three_logs, tmp_path, capsys):
    msgs = _frames(three_logs / "run.blf")
    accel = [i for i, m in enumerate(msgs) if m.arbitration_id == 0x100]
    drop = {accel[100], accel[101], accel[102], accel[700]}  # counters 3000-3060 and 21000
    cut = tmp_path / "dropped.blf"
    write_can_log(cut, (m for i, m in enumerate(msgs) if i not in drop))
    source = open_log(cut, dbc=_dbc())
    blocks = [b for b in source if b.channel == "RigAccel"]
    q = source.quality
    assert q.dropped_frames_by_channel == {"RigAccel": 4} and q.gaps_by_channel == {"RigAccel": 2}
    assert any("2970 -> 3090" in e and "3 frame(s) (90 samples) missing" in e for e in q.errors)
    assert any("20970 -> 21030" in e and "1 frame(s) (30 samples) missing" in e for e in q.errors)
    # samples resume after each gap on the counter clock: never interpolated, never shifted
    assert sum(len(b.samples) for b in blocks) == (2000 - 4) * 30
    starts = {b.start_ns for b in blocks}
    assert 1_739_404_800_000_000_000 + 3090 * 50_000 in starts
    _, summary = _analyze(cut, tmp_path / "o", capsys)
    assert summary["logs"][0]["quality"]["dropped_frames_by_channel"] == {"RigAccel": 4}


def test_repeated_and_reordered_frames_are_counted(three_logs, tmp_path):
    msgs = _frames(three_logs / "run.log")
    accel = [i for i, m in enumerate(msgs) if m.arbitration_id == 0x100]
    a, b = accel[10], accel[11]
    msgs[a], msgs[b] = msgs[b], msgs[a]  # two frames swapped in the file
    msgs.insert(accel[50], msgs[accel[50]])  # one frame twice
    path = tmp_path / "messy.log"
    write_can_log(path, msgs)
    source = open_log(path, dbc=_dbc())
    total = sum(len(blk.samples) for blk in source if blk.channel == "RigAccel")
    q = source.quality
    assert total == 2000 * 30 and not q.gaps_by_channel
    assert q.skipped_by_reason["repeated frame (same sample counter)"] == 1
    assert q.skipped_by_reason["frame out of counter order (put in order)"] == 2


def test_counter_clock_drift_and_jitter_are_measured(three_logs, tmp_path):
    # the log clock runs 50 ppm fast against the counter, and each frame leaves 0-40 us late
    rng = np.random.default_rng(5)
    msgs = _frames(three_logs / "run.blf")
    t0 = msgs[0].timestamp
    for m in msgs:
        if m.arbitration_id == 0x100:
            m.timestamp = t0 + (m.timestamp - t0) * (1 + 50e-6) + rng.uniform(0, 40e-6)
    path = tmp_path / "drift.blf"
    write_can_log(path, sorted(msgs, key=lambda m: m.timestamp))
    source = open_log(path, dbc=_dbc())
    list(source)
    clock = source.quality.clock_by_channel["RigAccel"]
    assert clock["drift_ppm"] == pytest.approx(50.0, abs=1.0)
    assert clock["jitter_us"] == pytest.approx(40 / np.sqrt(12), rel=0.15)  # sd of U(0, 40 us)


def _dbc():
    from monitor.config import builtin_configs, load_config

    return load_config(builtin_configs()["scuffing-rig"]).dbc


def test_a_can_log_needs_a_dbc(three_logs):
    with pytest.raises(IngestError, match="needs a DBC"):
        open_log(three_logs / "run.blf")


def test_config_can_signals_are_checked(tmp_path):
    from monitor.config import ConfigError, builtin_configs, load_config

    text = builtin_configs()["scuffing-rig"].read_text().replace('"RigTemperatures.OilTemp"', '"RigTemperatures.OilTmp"')
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    with pytest.raises(ConfigError, match=r"\[sensors.oil_temp\] can_signal.*RigTemperatures.OilTemp"):
        load_config(bad)
    bad.write_text(text.replace('dbc = "gearwatch-rig.dbc"', 'dbc = "nope.dbc"'))
    with pytest.raises(ConfigError, match=r"\[gearbox\] dbc.*gearwatch-rig.dbc"):
        load_config(bad)


def test_samples_short_of_a_whole_frame_are_left_off_with_a_warning(tmp_path):
    with pytest.warns(UserWarning, match="20 samples"):
        assert main(["simulate", "--gearbox", "scuffing-rig", *SIM[:-1], "4", "--out", str(tmp_path / "x.log")]) == 0


def test_a_cut_blf_keeps_the_frames_before_the_cut(three_logs, tmp_path, capsys):
    raw = (three_logs / "run.blf").read_bytes()
    cut = tmp_path / "cut.blf"
    cut.write_bytes(raw[: len(raw) * 2 // 3])
    source = open_log(cut, dbc=_dbc())
    samples = sum(len(b.samples) for b in source if b.channel == "RigAccel")
    assert source.quality.truncated
    # containers are deflated in order, so about 2/3 of the frames come back, each one whole
    assert 0.6 * 60000 < samples < 0.72 * 60000 and samples % 30 == 0
    assert main(["analyze", str(cut), "--gearbox", "scuffing-rig", "--out", str(tmp_path / "o"), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["logs"][0]["quality"]["truncated"] and summary["logs"][0]["frames"] >= 2
