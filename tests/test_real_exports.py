"""Array files shaped as rig engineers' exports are: MATLAB files with the signal beside scalars and a
header struct, v7.3 (HDF5), a variable written in segments, variable names that differ per file;
compressed, one-column, semicolon and tab CSVs. Closed-form signals, so every number is exact."""

from __future__ import annotations

import gzip
import json

import numpy as np
import pytest
from scipy.io import savemat

from ingest.arrays import ArraySource
from monitor.cli import main

FS_FILE = 12000.0  # the file's own rate, not the config's 20 kHz
RPM = 1797.0  # a speed scalar as the CWRU bearing files carry it
MESH_HZ = 16 * RPM / 60.0  # the 16-tooth pinion: 479.2 Hz (z n / 60)
T = np.arange(int(3 * FS_FILE)) / FS_FILE
SIGNAL = 2.0 * np.sin(2 * np.pi * MESH_HZ * T)

GLOB_CONFIG = """
[gearbox]
id = "drive-end"

[geometry]
pinion_teeth = 16
gear_teeth = 27

[sensors.de]
kind = "accelerometer"
topic = "*_DE_time"
unit = "m/s^2"
rate_hz = 12000
"""


def _analyze(path, tmp_path, capsys, gearbox="scuffing-rig", *extra, report=False):
    # the reader's numbers are in the summary; the report is drawn from the matlab export's (the
    # figures take the same table from every reader)
    out = tmp_path / f"out-{path.name}"
    args = ["analyze", str(path), "--gearbox", str(gearbox), "--out", str(out), "--json", *extra]
    assert main(args + ([] if report else ["--no-report"])) == 0
    return json.loads(capsys.readouterr().out)


def _mesh(summary, channel="accel_pinion"):
    return summary["channels"][channel]["mesh_measured_hz"]


def test_a_matlab_export_with_scalars_and_a_header_struct(tmp_path, capsys):
    path = tmp_path / "X097.mat"
    header = {"SamplingFrequency": FS_FILE, "Units": "m/s^2", "Channels": 1.0}
    savemat(path, {"X097_DE_time": SIGNAL[:, None], "X097RPM": RPM, "counter": 7.0, "info": header, "label": "drive end"})
    src = ArraySource(path)
    assert src.channels == ["X097_DE_time"] and src.rates["X097_DE_time"] == FS_FILE
    assert src.speed_rpm == RPM
    summary = _analyze(path, tmp_path, capsys, report=True)  # no --rate-hz, no --speed-rpm
    assert (tmp_path / "out-X097.mat" / "report.html").stat().st_size > 0
    assert summary["logs"][0]["frames"] == 5  # 3 s in 1 s windows at 50 % overlap
    assert _mesh(summary) == pytest.approx(MESH_HZ, abs=0.02)
    notes = " | ".join(summary["logs"][0]["notes"])
    assert "12000 Hz from struct field 'info.SamplingFrequency'" in notes
    assert "constant speed of 1797 rpm from variable 'X097RPM'" in notes


def test_a_rate_variable_beside_the_signal(tmp_path):
    path = tmp_path / "rec.mat"
    savemat(path, {"vib": SIGNAL, "Fs": FS_FILE, "short": np.arange(10.0)})
    src = ArraySource(path)
    assert src.channels == ["vib"] and src.rates["vib"] == FS_FILE  # not cut to the 10-value array
    assert len(src.data) == len(SIGNAL)
    assert any("'short' (10 values) left out" in n for n in src.quality.notes)


def test_a_variable_written_in_segments_is_read_whole(tmp_path):
    # some DAQ exporters append the same variable segment after segment; scipy's loadmat keeps the last
    first, second = tmp_path / "a.mat", tmp_path / "b.mat"
    savemat(first, {"fs": FS_FILE, "vib": SIGNAL[: len(SIGNAL) // 2, None]})
    savemat(second, {"vib": SIGNAL[len(SIGNAL) // 2 :, None]})
    path = tmp_path / "segments.mat"
    path.write_bytes(first.read_bytes() + second.read_bytes()[128:])  # the second file's data elements
    src = ArraySource(path)
    np.testing.assert_array_equal(src.data[:, 0], SIGNAL)
    assert any("'vib' is written 2 times; its segments joined in order" in n for n in src.quality.notes)


def test_a_matlab_v73_file(tmp_path, capsys):
    h5py = pytest.importorskip("h5py", reason="h5py reads MATLAB v7.3 files")
    path = tmp_path / "v73.mat"
    with h5py.File(path, "w", userblock_size=512) as f:
        f.create_dataset("vib", data=SIGNAL[None, :])  # MATLAB writes an N x 1 column as 1 x N
        f["vib"].attrs["MATLAB_class"] = np.bytes_("double")
        f.create_dataset("fs", data=np.array([[FS_FILE]]))
        f.create_dataset("X097RPM", data=np.array([[RPM]]))
    with open(path, "r+b") as f:
        f.write(b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Wed Dec 16 2026 HDF5 schema 1.00 .")
    summary = _analyze(path, tmp_path, capsys)
    assert summary["logs"][0]["frames"] == 5
    assert _mesh(summary) == pytest.approx(MESH_HZ, abs=0.02)


def test_one_config_for_files_whose_variable_names_differ(tmp_path, capsys):
    cfg = tmp_path / "de.toml"
    cfg.write_text(GLOB_CONFIG)
    for name in ("X097", "X105"):
        path = tmp_path / f"{name}.mat"
        savemat(path, {f"{name}_DE_time": SIGNAL[:, None], f"{name}RPM": RPM, "fs": FS_FILE})
        summary = _analyze(path, tmp_path, capsys, cfg)
        assert summary["logs"][0]["frames"] == 5
        assert _mesh(summary, "de") == pytest.approx(MESH_HZ, abs=0.02)
        assert any(f"'{name}_DE_time' taken as sensor de" in n for n in summary["logs"][0]["notes"])


def _csv_text(sep=",", decimal=".", header=True, time=True):
    rows = []
    if header:
        rows.append(sep.join((["time_s"] if time else []) + ["vib"]))
    for t, x in zip(T, SIGNAL, strict=True):
        cells = ([f"{t:.9f}"] if time else []) + [f"{x:.12f}"]
        rows.append(sep.join(c.replace(".", decimal) for c in cells))
    return "\n".join(rows) + "\n"


@pytest.mark.parametrize(
    ("name", "text"),
    [
        ("rec.csv.gz", _csv_text()),
        ("semicolon-decimal-comma.csv", _csv_text(sep=";", decimal=",")),
        ("tabs.csv", _csv_text(sep="\t")),
    ],
)
def test_csv_shapes_with_a_time_column(name, text, tmp_path, capsys):
    path = tmp_path / name
    if name.endswith(".gz"):
        path.write_bytes(gzip.compress(text.encode()))
    else:
        path.write_text(text)
    summary = _analyze(path, tmp_path, capsys, "scuffing-rig", "--speed-rpm", str(RPM))
    assert summary["logs"][0]["frames"] == 5  # the rate (12 kHz) from the time column
    assert _mesh(summary) == pytest.approx(MESH_HZ, abs=0.02)


@pytest.mark.parametrize("header", [True, False])
def test_a_one_column_csv(header, tmp_path, capsys):
    path = tmp_path / "one.csv"
    path.write_text(_csv_text(header=header, time=False))
    # no rate in the file: the config's accelerometer rate (20 kHz) is used, so 3 s of 12 kHz
    # samples read as 1.8 s: 2 windows, and the line at 479.2 * 20/12 Hz
    summary = _analyze(path, tmp_path, capsys, "scuffing-rig", "--speed-rpm", str(RPM * 20 / 12))
    assert summary["logs"][0]["frames"] == 2
    assert _mesh(summary) == pytest.approx(MESH_HZ * 20 / 12, abs=0.05)
    summary = _analyze(path, tmp_path, capsys, "scuffing-rig", "--speed-rpm", str(RPM), "--rate-hz", str(FS_FILE))
    assert summary["logs"][0]["frames"] == 5 and _mesh(summary) == pytest.approx(MESH_HZ, abs=0.02)


def test_units_leave_the_program_with_every_number(tmp_path, capsys):
    # an input in g comes back in m/s^2 (1 g = 9.80665 m/s^2, ISO 80000-3), and the summary says so
    path = tmp_path / "in_g.npy"
    t = np.arange(60000) / 20000.0
    np.save(path, np.sqrt(2) * np.sin(2 * np.pi * 320.0 * t))  # RMS 1 g over whole periods
    summary = _analyze(path, tmp_path, capsys, "scuffing-rig", "--rate-hz", "20000", "--unit", "g", "--speed-rpm", "1200")
    ch = summary["channels"]["accel_pinion"]
    assert ch["unit"] == "m/s^2" and ch["input_units"] == ["g"]
    assert ch["rms_mean"] == pytest.approx(9.80665, rel=1e-9)
    ind = ch["indicators"]
    assert (ind["rms"]["unit"], ind["kurtosis"]["unit"], ind["mesh_measured_hz"]["unit"]) == ("m/s^2", "1", "Hz")
    assert ind["velocity_rms_mm_s"]["unit"] == "mm/s"


def test_inspect_shows_each_topics_rate_and_span(short_rig_log, capsys):
    assert main(["inspect", str(short_rig_log), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    by_topic = {c["topic"]: c for c in report["channels"]}
    accel = by_topic["/rig/accel/pinion_housing"]
    assert accel["rate_hz"] == 20000.0 and accel["duration_s"] == pytest.approx(12.0, abs=1e-9)
    temp = by_topic["/rig/oil/spray_temp"]  # the simulator writes slow channels at 10 Hz
    assert temp["rate_hz"] == pytest.approx(10.0, rel=1e-6) and temp["duration_s"] == pytest.approx(11.9, abs=1e-6)
    assert main(["inspect", str(short_rig_log)]) == 0
    assert (
        "/rig/oil/spray_temp: 120 messages [gearwatch.Scalar / json], 10 Hz, 11.900 s from t = 0.000 s" in capsys.readouterr().out
    )


# issue 35: a public gear rig's MATLAB export keeps its rate in a header struct as Head_1.SampFreq
# (25600 Hz) and writes the signal variable twice; gearwatch did not know the field, took the
# config's 20 kHz without a word and reported a mesh line that was not the mesh line
GEAR_FS = 25600.0
GEAR_RPM = 1200.0
GEAR_MESH_HZ = 16 * GEAR_RPM / 60.0  # the scuffing rig's 16-tooth pinion: 320 Hz


def _gear_rig_signal(seconds=4.0):
    t = np.arange(int(seconds * GEAR_FS)) / GEAR_FS
    rng = np.random.default_rng(5)
    x = sum((1.0 / h) * np.sin(2 * np.pi * h * GEAR_MESH_HZ * t + h) for h in (1, 2, 3))
    return x + 0.05 * rng.standard_normal(len(t))


def _gear0_style(path, x):
    """Gear0's layout: a header struct with SampFreq beside the signal, the signal written twice
    (two segments of one variable, as its exporter appends them)."""
    first, second = path.with_suffix(".a.mat"), path.with_suffix(".b.mat")
    head = {"SampFreq": GEAR_FS, "Channels": 1.0, "Title": "gear rig", "Units": "m/s^2"}
    savemat(first, {"Head_1": head, "Channel_1_Data": x[: len(x) // 2, None]})
    savemat(second, {"Channel_1_Data": x[len(x) // 2 :, None]})
    path.write_bytes(first.read_bytes() + second.read_bytes()[128:])


@pytest.mark.parametrize("field", ["SampFreq", "Samp_Freq", "fsample", "SAMPLE_RATE"])
def test_the_rate_in_a_header_struct_by_its_common_spellings(tmp_path, field):
    path = tmp_path / "g.mat"
    savemat(path, {"Head_1": {field: GEAR_FS}, "vib": _gear_rig_signal(1.0)[:, None]})
    src = ArraySource(path)
    assert src.rates == {"vib": GEAR_FS} and src.rate_sources == {"vib": "file"}
    assert any(f"the sampling rate 25600 Hz from struct field 'Head_1.{field}'" in n for n in src.quality.notes)


def test_the_rate_from_a_sample_step(tmp_path):
    # LabVIEW's waveform and scope exports give the step: XInc = 1 / 25600 s
    path = tmp_path / "g.mat"
    savemat(path, {"XInc": 1.0 / GEAR_FS, "vib": _gear_rig_signal(1.0)[:, None]})
    assert ArraySource(path).rates == {"vib": pytest.approx(GEAR_FS, rel=1e-12)}


def test_a_gear0_style_export_is_analyzed_at_its_own_rate(tmp_path, capsys):
    path = tmp_path / "Gear0.mat"
    x = _gear_rig_signal()
    _gear0_style(path, x)
    summary = _analyze(path, tmp_path, capsys, "scuffing-rig", "--speed-rpm", str(GEAR_RPM))
    assert summary["logs"][0]["frames"] == 7  # 4 s of the two segments joined, 1 s windows at 50 % overlap
    assert _mesh(summary) == pytest.approx(GEAR_MESH_HZ, abs=0.02)  # the true line, not a neighbour
    notes = " | ".join(summary["logs"][0]["notes"])
    assert "25600 Hz from struct field 'Head_1.SampFreq'" in notes
    assert "'Channel_1_Data' is written 2 times; its segments joined in order" in notes
    assert not any("sampling rate" in w for w in summary["warnings"])


def test_a_rate_the_file_does_not_state_is_said_and_checked_against_the_mesh_line(tmp_path, capsys):
    # the same signal as a bare CSV column: its rate comes from the config (20 kHz), which is
    # wrong -- every line lands at 20000 / 25600 of its frequency, the mesh line at 250 Hz. The
    # warning names the rate that puts the mesh harmonics on the file's lines.
    path = tmp_path / "column.csv"
    np.savetxt(path, _gear_rig_signal())
    summary = _analyze(path, tmp_path, capsys, "scuffing-rig", "--speed-rpm", str(GEAR_RPM))
    notes = " | ".join(summary["logs"][0]["notes"])
    assert "sampled at 20000 Hz, from the config's" in notes
    (warning,) = [w for w in summary["warnings"] if "is not the file's own" in w]
    assert "the mesh line expected at 320.00 Hz" in warning
    assert "a rate of 25600 Hz puts them: check the rate (--rate-hz 25600)" in warning
    # given the right rate, no warning and the true line
    right = _analyze(path, tmp_path, capsys, "scuffing-rig", "--speed-rpm", str(GEAR_RPM), "--rate-hz", "25600")
    assert _mesh(right) == pytest.approx(GEAR_MESH_HZ, abs=0.02)
    assert not [w for w in right["warnings"] if "is not the file's own" in w]
