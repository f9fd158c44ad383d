"""CAN logs and DBC decoding against other people's files, with python-can and cantools as references.

The logs are python-can's own test data and a real ``candump -L`` capture (../shared/testdata/can,
../shared/testdata/extra); the DBCs are cantools' test databases. Every decoded value is compared
with cantools' per-frame ``Message.decode`` of the same bytes.
"""

from __future__ import annotations

import math
from pathlib import Path

import can
import cantools
import numpy as np
import pytest

from ingest import IngestError, UnsupportedLogError
from ingest.can_io import decode_frames, frame_rate_hz, frames_from_messages, is_can_log, load_dbc, read_can_log, seconds_to_ns
from tests.conftest import TESTDATA, shared_data

PYTHON_CAN = TESTDATA / "can" / "python-can"
DBC_DIR = TESTDATA / "can" / "cantools" / "dbc"
TESLA_LOG = "extra/kuksa-val-feeders-tesla-m3/candump_Manual_SOC_DogMode_CabinTemp.log"
CAN_LOGS = [
    *sorted(p.relative_to(TESTDATA).as_posix() for p in PYTHON_CAN.rglob("*") if p.is_file() and is_can_log(p)),
    TESLA_LOG,
]
DBCS = sorted(p.name for p in DBC_DIR.glob("*.dbc") if p.name != "bad_message_length.dbc")


@pytest.mark.parametrize("name", CAN_LOGS or ["(no shared test data)"])
def test_every_log_reads_like_python_can(name):
    path = shared_data(*name.split("/"))
    frames = read_can_log(path)
    reference = list(can.LogReader(str(path)))
    assert len(frames) == len(reference) > 0
    assert not frames.quality.truncated and not frames.quality.errors  # error frames are counted, not errors
    assert frames.quality.skipped_by_reason.get("error frame", 0) == sum(m.is_error_frame for m in reference)
    # python-can's timestamps are float epoch seconds (a 1.6e9 s float resolves 0.24 us); ours are
    # int64 ns: equal to within that float's rounding
    t_ref = np.array([m.timestamp for m in reference])
    assert frames.time_ns.dtype == np.int64
    assert np.max(np.abs(frames.time_ns / 1e9 - t_ref)) <= 4.8e-7
    for i, m in enumerate(reference):
        assert frames.arbitration_id[i] == m.arbitration_id
        assert bool(frames.is_extended[i]) == m.is_extended_id and bool(frames.is_fd[i]) == m.is_fd
        assert bool(frames.is_remote[i]) == m.is_remote_frame and bool(frames.is_error[i]) == m.is_error_frame
        assert bytes(frames.data[i, : frames.length[i]]) == bytes(m.data)


def test_known_frame_counts():
    # testdata README: issue_1256.asc has 1457 frames; the Tesla candump 12,138 frames of 6 ids over 22 s
    assert len(read_can_log(shared_data("can", "python-can", "issue_1256.asc"))) == 1457
    tesla = read_can_log(shared_data("extra", "kuksa-val-feeders-tesla-m3", "candump_Manual_SOC_DogMode_CabinTemp.log"))
    assert len(tesla) == 12138 and len(tesla.ids()) == 6
    assert 21.0 < tesla.time_s[-1] - tesla.time_s[0] < 23.0
    # the gzip-compressed ASC is the plain one
    plain = read_can_log(shared_data("can", "python-can", "test_CanMessage.asc"))
    gz = read_can_log(shared_data("can", "python-can", "test_CanMessage.asc.gz"))
    assert np.array_equal(plain.data, gz.data) and np.array_equal(plain.time_s, gz.time_s)


def _random_frames(db, seed: int, per_message: int = 60):
    rng = np.random.default_rng(seed)
    msgs = []
    t = 0.0
    for message in db.messages:
        for _ in range(per_message):
            t += 0.001
            data = bytes(rng.integers(0, 256, message.length, dtype=np.uint8))
            msgs.append(
                can.Message(
                    timestamp=t,
                    arbitration_id=message.frame_id,
                    is_extended_id=bool(message.is_extended_frame),
                    is_fd=message.length > 8,
                    data=data,
                )
            )
    return msgs


@pytest.mark.parametrize("name", DBCS or ["(no shared test data)"])
def test_vectorized_decode_equals_cantools_frame_by_frame(name):
    # random payloads hit every multiplexer value the bits allow; cantools decides which signals a
    # frame carries and their values, and ours must give the same set and the same numbers
    path = shared_data("can", "cantools", "dbc", name)
    db = load_dbc(path)
    msgs = _random_frames(db, seed=len(name))
    frames = frames_from_messages(msgs)
    got: dict[tuple[int, str], dict[float, float]] = {}
    for sig in decode_frames(frames, db):
        got[(sig.arbitration_id, sig.name)] = dict(zip(sig.time_ns.tolist(), sig.values.tolist(), strict=True))
    compared = 0
    for m in msgs:
        message = db.get_message_by_frame_id(m.arbitration_id, force_extended_id=m.is_extended_id)
        try:
            expected = message.decode(m.data, decode_choices=False, scaling=True)
        except Exception:  # cantools refuses a multiplexer value the DBC does not list: nothing to compare
            continue
        for sig_name, value in expected.items():
            ours = got[(m.arbitration_id, sig_name)][int(seconds_to_ns(m.timestamp))]
            if isinstance(value, float) and math.isnan(value):
                assert math.isnan(ours)
            else:
                assert ours == pytest.approx(float(value), rel=1e-12, abs=1e-12), (name, message.name, sig_name)
            compared += 1
        # and no signal the frame does not carry
        carried = {n for (fid, n), by_t in got.items() if fid == m.arbitration_id and int(seconds_to_ns(m.timestamp)) in by_t}
        assert carried == set(expected), (name, message.name)
    assert compared > 0


def test_real_candump_decodes_like_cantools():
    db = load_dbc(shared_data("extra", "kuksa-val-feeders-tesla-m3", "Model3CAN.dbc"))
    frames = read_can_log(shared_data("extra", "kuksa-val-feeders-tesla-m3", "candump_Manual_SOC_DogMode_CabinTemp.log"))
    signals = {(s.message, s.name): s for s in decode_frames(frames, db)}
    assert signals
    for (message_name, sig_name), sig in list(signals.items())[:40]:
        message = db.get_message_by_name(message_name)
        idx = frames.select(message.frame_id)
        for k in range(0, len(sig.time_s), max(1, len(sig.time_s) // 20)):
            row = idx[np.searchsorted(frames.time_s[idx], sig.time_s[k])]
            expected = message.decode(bytes(frames.data[row, : frames.length[row]]), decode_choices=False)
            assert sig.values[k] == pytest.approx(float(expected[sig_name]), rel=1e-12, abs=1e-12)
    # the cabin temperature (id 0x243) reads as a plausible air temperature
    cabin = [s for s in signals.values() if s.arbitration_id == 0x243 and "Cabin" in s.name and s.unit in ("C", "degC")]
    assert cabin and all(-40 < float(np.median(s.values)) < 80 for s in cabin)
    assert frame_rate_hz(cabin[0].time_s) > 0


def test_invalid_dbc_is_rejected_with_the_file_named():
    path = shared_data("can", "cantools", "dbc", "bad_message_length.dbc")
    with pytest.raises(IngestError, match=r"bad_message_length\.dbc: not a valid CAN database"):
        load_dbc(path)


@pytest.mark.parametrize("name", ["vehicle.dbc", "multiplex_2.dbc", "j1939.dbc"])
def test_a_dbcs_names_are_kept_once_and_read_again_where_its_content_changes(name, tmp_path):
    """ingest.dbc_names: a config's CAN mapping is checked against the DBC's message and signal
    names without cantools' 0.7 s import where this content was read before. The names are those
    cantools reads from other people's DBCs; a second process reads them from the cache without
    importing cantools; an edited DBC, a damaged cache file and a bad DBC are read with cantools."""
    import subprocess
    import sys

    from ingest.dbc_names import dbc_names

    src = shared_data("can", "cantools", "dbc", name)
    db = cantools.database.load_file(str(src))
    want = {m.name: tuple(sg.name for sg in m.signals) for m in db.messages}
    cache = tmp_path / "cache"
    assert dbc_names(src, cache) == want and len(want) >= 2
    (kept,) = cache.iterdir()
    code = (
        "import sys\nfrom ingest.dbc_names import dbc_names\n"
        f"names = dbc_names({str(src)!r}, {str(cache)!r})\n"
        "print(sorted(names) == sorted(eval(sys.argv[1])), 'cantools' in sys.modules)"
    )
    r = subprocess.run([sys.executable, "-c", code, repr(want)], capture_output=True, text=True, timeout=120,
                       cwd=Path(__file__).resolve().parents[1])  # fmt: skip
    assert r.stdout.split() == ["True", "False"], r.stderr
    # an edited DBC: its first message renamed (another content, another cache file)
    first = db.messages[0].name
    edited = tmp_path / name
    edited.write_text(src.read_text(encoding="latin-1").replace(f" {first}:", f" {first}Renamed:", 1), encoding="latin-1")
    got = dbc_names(edited, cache)
    assert f"{first}Renamed" in got and first not in got and len(list(cache.iterdir())) == 2
    kept.write_text("{not json")
    assert dbc_names(src, cache) == want
    bad = shared_data("can", "cantools", "dbc", "bad_message_length.dbc")
    with pytest.raises(IngestError, match=r"bad_message_length\.dbc: not a valid CAN database"):
        dbc_names(bad, cache)
    assert len(list(cache.iterdir())) == 2  # nothing kept of a DBC cantools refuses


def test_short_frames_are_counted_not_decoded(tmp_path):
    db = cantools.database.load_string(
        'VERSION ""\nBO_ 256 Temp: 4 Node\n SG_ oil_c : 0|16@1- (0.01,0) [-300|300] "degC" Vector__XXX\n'
        ' SG_ body_c : 16|16@1- (0.01,0) [-300|300] "degC" Vector__XXX\n',
        database_format="dbc",
    )
    msgs = [
        can.Message(
            timestamp=i * 0.1,
            arbitration_id=256,
            is_extended_id=False,
            data=db.encode_message("Temp", {"oil_c": 60.0 + i, "body_c": 70.0}),
        )
        for i in range(5)
    ]
    msgs[2] = can.Message(timestamp=0.2, arbitration_id=256, is_extended_id=False, data=msgs[2].data[:2])  # 2 of 4 bytes
    msgs.append(can.Message(timestamp=0.6, arbitration_id=0x7FF, is_extended_id=False, data=b"\x00"))
    frames = frames_from_messages(msgs, path="mem")
    by_name = {s.name: s for s in decode_frames(frames, db)}
    assert by_name["oil_c"].values.tolist() == pytest.approx([60.0, 61.0, 62.0, 63.0, 64.0])  # fits in 2 bytes
    assert by_name["body_c"].time_s.tolist() == pytest.approx([0.0, 0.1, 0.3, 0.4])  # frame 2 left out
    q = frames.quality
    assert q.skipped_by_reason == {"frame shorter than its DBC message": 1, "CAN id not in the DBC": 1}
    assert "frame 2 at t = 0.200000 s, 2 bytes" in q.errors[0]


def test_not_a_can_log(tmp_path):
    p = tmp_path / "x.mf5"
    p.write_bytes(b"")
    with pytest.raises(UnsupportedLogError, match=r"x\.mf5"):
        read_can_log(p)
    with pytest.raises(IngestError, match="no such file"):
        read_can_log(tmp_path / "missing.blf")


def test_damaged_blf_keeps_the_frames_before_the_damage(tmp_path):
    src = shared_data("can", "python-can", "historical", "logfile.blf").read_bytes()
    whole = read_can_log(shared_data("can", "python-can", "historical", "logfile.blf"))
    cut = tmp_path / "cut.blf"
    cut.write_bytes(src[: len(src) * 2 // 3])
    part = read_can_log(cut)
    assert len(part) <= len(whole)
    assert np.array_equal(part.data, whole.data[: len(part)])
    assert part.quality.truncated and "runs past the end of the file (454 bytes)" in part.quality.errors[0]


def test_inspect_a_candump_with_its_dbc(capsys):
    from monitor.cli import main

    log = shared_data(*TESLA_LOG.split("/"))
    dbc = shared_data("extra", "kuksa-val-feeders-tesla-m3", "Model3CAN.dbc")
    assert main(["inspect", str(log), "--dbc", str(dbc), "--json"]) == 0
    import json

    report = json.loads(capsys.readouterr().out)
    assert report["messages"] == 12138 and len(report["can_ids"]) == 6  # testdata README
    by_id = {c["arbitration_id"]: c for c in report["can_ids"]}
    assert sum(c["frames"] for c in by_id.values()) == 12138
    cabin = by_id[0x243]
    assert cabin["message"] == "ID243VCRIGHT_hvacStatus" and cabin["lengths"] == [8]
    signals = {s["name"]: s for s in cabin["signals"]}
    assert signals["VCRIGHT_hvacCabinTempEst"]["unit"] == "C"
    # the same count and range cantools gives frame by frame
    db = cantools.database.load_file(str(dbc))
    msg = db.get_message_by_frame_id(0x243)
    values = [
        d["VCRIGHT_hvacCabinTempEst"]
        for m in can.LogReader(str(log))
        if m.arbitration_id == 0x243 and "VCRIGHT_hvacCabinTempEst" in (d := msg.decode(m.data, decode_choices=False))
    ]
    assert signals["VCRIGHT_hvacCabinTempEst"]["values"] == len(values)
    assert (signals["VCRIGHT_hvacCabinTempEst"]["min"], signals["VCRIGHT_hvacCabinTempEst"]["max"]) == (min(values), max(values))


CSS = TESTDATA / "extra" / "css-electronics-api-examples"
MF4S = sorted(p.relative_to(TESTDATA).as_posix() for p in CSS.rglob("*.MF4")) if TESTDATA.is_dir() else []


@pytest.mark.parametrize("name", MF4S or ["(no shared test data)"])
def test_mf4_recordings_read_like_python_can(name):
    pytest.importorskip("asammdf", reason="MF4 is read through the optional asammdf (gearwatch[mf4])")
    path = shared_data(*name.split("/"))
    frames = read_can_log(path)
    reference = list(can.LogReader(str(path)))  # python-can's MF4Reader, also on asammdf
    assert len(frames) == len(reference) > 0 and not frames.quality.errors

    def key(t, i, d):
        return (round(t, 6), int(i), bytes(d))

    ours = sorted(key(frames.time_s[k], frames.arbitration_id[k], frames.data[k, : frames.length[k]]) for k in range(len(frames)))
    theirs = sorted(key(m.timestamp, m.arbitration_id, m.data) for m in reference)
    assert ours == theirs


def test_mf4_gnss_imu_accelerometer_decodes_with_its_dbc():
    # testdata README: the GNSS/IMU unit sends an accelerometer (gnss_imu, ids 0x9 / 0x19) at about
    # 98 Hz in the first file, Z close to 10 m/s^2; gnss.dbc repeats message names across ids
    pytest.importorskip("asammdf", reason="MF4 is read through the optional asammdf (gearwatch[mf4])")
    log = shared_data("extra", "css-electronics-api-examples", "data-processing", "LOG", "2F6913DB", "00000004", "00000001.MF4")
    db = load_dbc(
        shared_data("extra", "css-electronics-api-examples", "other", "concatenate-mf4-by-period", "dbc_files", "gnss.dbc")
    )
    frames = read_can_log(log)
    signals = decode_frames(frames, db)
    imu = {s.name: s for s in signals if s.message == "gnss_imu" and len(s.values)}
    z = next(s for n, s in imu.items() if n.lower().endswith("z") and "acc" in n.lower())
    assert 9.0 < float(np.median(z.values)) < 10.6
    assert 80 < frame_rate_hz(z.time_s) < 110
    # each value as cantools decodes that frame
    message = db.get_message_by_frame_id(z.arbitration_id)
    idx = frames.select(z.arbitration_id)
    for k in (0, len(idx) // 2, len(idx) - 1):
        row = idx[k]
        expected = message.decode(bytes(frames.data[row, : frames.length[row]]), decode_choices=False)[z.name]
        assert z.values[k] == pytest.approx(float(expected), rel=1e-12)


EVERY_FILE = (
    sorted(
        p.relative_to(TESTDATA).as_posix()
        for folder in ("can", "extra")
        for p in (TESTDATA / folder).rglob("*")
        if p.is_file() and not p.name.startswith(("LICENSE", "README")) and p.suffix not in (".txt", ".md")
    )
    if TESTDATA.is_dir()
    else []
)


@pytest.mark.parametrize("name", EVERY_FILE or ["(no shared test data)"])
def test_every_shared_can_and_extra_file_reads(name):
    from ingest import open_log
    from monitor.offline.inspect import inspect_log

    path = shared_data(*name.split("/"))
    suffix = path.suffix.lower()
    if suffix == ".ulg":
        pytest.skip("PX4 ULog is not a rig log format gearwatch reads (out of the ingest issue's scope)")
    if suffix == ".yaml":
        assert open_log(path.parent).files  # a rosbag2 bag's metadata: read with its folder
        return
    if suffix == ".dbc":
        if path.name == "bad_message_length.dbc":
            with pytest.raises(IngestError, match="does not fit"):
                load_dbc(path)
        else:
            assert load_dbc(path).messages
        return
    if suffix == ".mf4":
        pytest.importorskip("asammdf", reason="MF4 is read through the optional asammdf (gearwatch[mf4])")
    report = inspect_log(path)
    assert report["messages"] > 0 and not report["quality"]["truncated"]


def test_nmea2000_fast_packets_decode_with_tp_nmea():
    # PGN 129029 GNSS position in fast packets (94C49784): put together, its own date and time of
    # day must be the frames' time (an independent clock in the same recording), and the position a
    # real place (the testdata README: a boat's NMEA 2000 bus)
    pytest.importorskip("asammdf", reason="MF4 is read through the optional asammdf (gearwatch[mf4])")
    from ingest.can_tp import decode_log

    base = ("extra", "css-electronics-api-examples", "data-processing")
    frames = read_can_log(shared_data(*base, "LOG", "94C49784", "00000005", "00000002.MF4"))
    db = load_dbc(shared_data(*base, "dbc_files", "tp_nmea.dbc"))
    sig = {s.name: s for s in decode_log(frames, db)}
    date, tod = sig["date"], sig["time"]
    assert len(date.values) == 60
    np.testing.assert_array_equal(date.values, np.floor(date.time_s / 86400))  # days since 1970
    # seconds of the UTC day: the logger's clock runs a constant 8.4 s ahead of GNSS time (measured),
    # steady to 20 ms over the minute, so the payload was put together in the right order
    offset = (tod.time_s % 86400) - tod.values
    assert abs(float(np.median(offset))) < 60 and np.ptp(offset) < 0.02
    assert -90 < sig["latitude"].values[0] < 90 and -180 < sig["longitude"].values[0] < 180
    assert frames.quality.skipped_by_reason.get("fast-packet sequence broken off (gnssPositionData)", 0) == 0


def test_uds_iso_tp_responses_decode_with_tp_uds():
    # ISO-TP (17BD1DB7, a Hyundai Kona EV): every reassembled response is a positive ReadDataByIdentifier
    # (service 0x62 = 98) for DID 0x0100 or 0x0101, and the state of charge a percentage
    pytest.importorskip("asammdf", reason="MF4 is read through the optional asammdf (gearwatch[mf4])")
    from ingest.can_tp import decode_log

    base = ("extra", "css-electronics-api-examples", "data-processing")
    frames = read_can_log(shared_data(*base, "LOG", "17BD1DB7", "00000006", "00000170.MF4"))
    db = load_dbc(shared_data(*base, "dbc_files", "tp_uds.dbc"))
    by = {(s.message, s.name): s for s in decode_log(frames, db)}
    assert set(by[("Battery", "service")].values) == {98} and set(by[("Battery", "response")].values) == {257}
    assert set(by[("Temperature", "response")].values) == {256}
    soc = by[("Battery", "M_SID_0x220101_StateOfChargeBMS")].values
    assert len(soc) == 120 and np.all((0 <= soc) & (soc <= 100))


def test_frame_times_are_exact_int64_ns(tmp_path):
    # DESIGN: times enter as int64 UTC ns. candump -L prints microseconds; a float of these epoch
    # seconds cannot hold them all exactly (1436509052.249713 * 1e9 as a float is off by 104 ns)
    path = tmp_path / "t.log"
    path.write_text("(1436509052.249713) vcan0 123#DEADBEEF\n(1436509052.249714) vcan0 123#DEADBEEF\n")
    frames = read_can_log(path)
    assert frames.time_ns.dtype == np.int64
    assert frames.time_ns.tolist() == [1436509052249713000, 1436509052249714000]
    assert int(1436509052.249713 * 1e9) != 1436509052249713000  # why floats were not enough
