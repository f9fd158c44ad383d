"""Plain arrays (CSV, WAV, .mat, .npy) through `gearwatch analyze`, with the rate and unit given by
the user or the config; closed-form signals, so every expected number is exact."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.io import savemat, wavfile

from ingest import IngestError, open_log
from ingest.arrays import ArraySource
from monitor.cli import main

FS = 20000
T = np.arange(3 * FS) / FS
SINE = 2.0 * np.sin(2 * np.pi * 320.0 * T)  # the 16-tooth mesh at 1200 rpm; RMS sqrt 2


def _analyze(path, tmp_path, capsys, *extra, report=False) -> dict:
    # the numbers are the summary's; the report is drawn once, from the .npy (the figures take the
    # same table from every reader)
    argv = [
        "analyze",
        str(path),
        "--gearbox",
        "scuffing-rig",
        "--speed-rpm",
        "1200",
        "--out",
        str(tmp_path / "o"),
        "--json",
        *extra,
    ]
    assert main(argv + ([] if report else ["--no-report"])) == 0
    return json.loads(capsys.readouterr().out)


def test_npy_with_the_rate_on_the_command_line(tmp_path, capsys):
    path = tmp_path / "rec.npy"
    np.save(path, SINE)
    summary = _analyze(path, tmp_path, capsys, "--rate-hz", "20000", report=True)
    assert (tmp_path / "o" / "report.html").stat().st_size > 0
    ch = summary["channels"]["accel_pinion"]
    assert ch["rms_mean"] == pytest.approx(math.sqrt(2), rel=1e-9)  # whole periods per window
    assert ch["mesh_measured_hz"] == pytest.approx(320.0, abs=1e-6)
    assert summary["logs"][0]["frames"] == 5
    assert any("taken as sensor accel_pinion" in n for n in summary["logs"][0]["notes"])


def test_csv_with_a_time_column_and_the_rate_from_the_config(tmp_path, capsys):
    path = tmp_path / "rec.csv"
    np.savetxt(path, np.column_stack([T, SINE]), delimiter=",", header="time_s,vib", comments="", fmt="%.10g")
    src = ArraySource(path)
    assert src.channels == ["vib"] and src.rates["vib"] == pytest.approx(20000.0, rel=1e-9)
    ch = _analyze(path, tmp_path, capsys)["channels"]["accel_pinion"]
    assert ch["rms_mean"] == pytest.approx(math.sqrt(2), rel=1e-8)
    # no time column, no --rate-hz: the config's accelerometer rate (20 kHz) is used
    bare = tmp_path / "bare.csv"
    np.savetxt(bare, SINE[:, None], fmt="%.10g")
    assert _analyze(bare, tmp_path, capsys)["channels"]["accel_pinion"]["rms_mean"] == pytest.approx(math.sqrt(2), rel=1e-8)


def test_wav_int16_scaled_to_g(tmp_path, capsys):
    # a half-scale int16 sine: 0.5 of full scale, full scale = 2 g -> amplitude 1 g = 9.80665 m/s^2
    path = tmp_path / "rec.wav"
    wavfile.write(path, FS, np.round(0.5 * 32768 * np.sin(2 * np.pi * 320.0 * T)).astype(np.int16))
    src = ArraySource(path, scale=2.0, unit="g")
    assert src.rates == {"ch0": 20000.0} and np.max(src.data) == pytest.approx(1.0, abs=1e-4)
    # on the command line: full scale 2 g, so 1 g amplitude, RMS 9.80665 / sqrt 2 m/s^2 (int16 rounding: 1e-4)
    ch = _analyze(path, tmp_path, capsys, "--unit", "g", "--scale", "2")["channels"]["accel_pinion"]
    assert ch["rms_mean"] == pytest.approx(9.80665 / math.sqrt(2), rel=1e-4)


def test_mat_with_its_rate_and_two_channels(tmp_path):
    path = tmp_path / "rec.mat"
    savemat(path, {"fs": 20000.0, "accel": np.column_stack([SINE, 0.5 * SINE]), "label": "rig 3"})
    src = ArraySource(path)
    assert src.channels == ["accel_0", "accel_1"] and src.rates["accel_1"] == 20000.0
    blocks = [b for b in src if b.channel == "accel_1"]
    assert sum(len(b.samples) for b in blocks) == 3 * FS and blocks[1].start_ns == 1_000_000_000


def test_python_can_csv_goes_to_the_can_reader(tmp_path):
    import can

    path = tmp_path / "frames.csv"
    with can.Logger(str(path)) as log:
        for k in range(5):
            log.on_message_received(
                can.Message(timestamp=k * 0.1, arbitration_id=0x200, is_extended_id=False, data=bytes([k, 0, 0, 0]))
            )
    from monitor.config import builtin_configs, load_config

    src = open_log(path, dbc=load_config(builtin_configs()["scuffing-rig"]).dbc)
    series = [s for s in src if s.channel == "RigTemperatures.OilTemp"]
    assert [float(v) for s in series for v in s.values] == pytest.approx([0.0, 0.01, 0.02, 0.03, 0.04])


def test_array_errors_name_the_file_and_channel(tmp_path):
    p = tmp_path / "x.npy"
    np.save(p, SINE)
    with pytest.raises(IngestError, match=r"x\.npy: channel 'ch0' has no sampling rate"):
        ArraySource(p)
    bad = tmp_path / "jitter.csv"
    t = T[:100].copy()
    t[50] += 0.3 / FS
    np.savetxt(bad, np.column_stack([t, SINE[:100]]), delimiter=",", header="t,a", comments="")
    with pytest.raises(IngestError, match="not uniform"):
        ArraySource(bad)
    text = tmp_path / "words.npy"
    np.save(text, np.array(["a", "b"]))
    with pytest.raises(IngestError, match="numeric vector"):
        ArraySource(text, rate_hz=10)
    broken = tmp_path / "broken.wav"
    broken.write_bytes(b"RIFF\x00\x00")
    with pytest.raises(IngestError, match=r"broken\.wav"):
        ArraySource(broken)
