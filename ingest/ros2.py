"""ROS 2 messages in MCAP: ``sensor_msgs/msg/Imu`` as sample blocks, ``sensor_msgs/msg/Temperature``
as scalars, decoded from their CDR bytes in bulk.

An Imu message carries one sample; a recording at 1-20 kHz has a message per sample. The decoder
gathers a run of messages of one topic and reads every field it needs with one numpy view of the
run's bytes (the messages of a run have one length: one ``frame_id``), so no Python code runs per
sample. Each acceleration axis becomes a channel, ``<topic>/linear_acceleration/x`` (``y``, ``z``),
in m/s^2 (REP 103).

Sample times: the header stamps, which jitter, put on a uniform grid at the topic's rate (given, or
the mean stamp step of the first run, gaps left out, rounded to 4 significant digits). A stamp more than 1.5
sample periods off the grid starts a new segment and counts a gap; the grid's drift against the
stamps and their jitter are reported per channel like a CAN counter clock's.

CDR layout (little endian, alignment from the byte after the 4-byte encapsulation header): Header
(stamp int32 sec, uint32 nanosec; frame_id uint32 length with NUL, bytes), then float64 fields
aligned to 8: orientation (4), its covariance (9), angular_velocity (3), covariance (9),
linear_acceleration (3), covariance (9).
"""

from __future__ import annotations

import math

import numpy as np

from .blocks import DataQuality, SampleBlock, ScalarSeries

__all__ = ["IMU_SCHEMA", "IMU_SCHEMA_TEXT", "TEMPERATURE_SCHEMA", "TEMPERATURE_SCHEMA_TEXT", "ImuDecoder", "decode_temperature"]

IMU_SCHEMA = "sensor_msgs/msg/Imu"
TEMPERATURE_SCHEMA = "sensor_msgs/msg/Temperature"
AXES = ("x", "y", "z")

_SEP = "=" * 80
_HEADER_DEFS = f"""{_SEP}
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
{_SEP}
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""
# The message definitions as rosbag2 stores them (ros2msg, dependencies after the separators).
IMU_SCHEMA_TEXT = f"""std_msgs/Header header
geometry_msgs/Quaternion orientation
float64[9] orientation_covariance
geometry_msgs/Vector3 angular_velocity
float64[9] angular_velocity_covariance
geometry_msgs/Vector3 linear_acceleration
float64[9] linear_acceleration_covariance
{_HEADER_DEFS}{_SEP}
MSG: geometry_msgs/Quaternion
float64 x
float64 y
float64 z
float64 w
{_SEP}
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z
"""
TEMPERATURE_SCHEMA_TEXT = f"""std_msgs/Header header
float64 temperature
float64 variance
{_HEADER_DEFS}"""


def _fields_offset(data: bytes | memoryview) -> int:
    """Byte offset (from the message start) of the first float64 after the header."""
    if len(data) < 16:
        raise ValueError(f"{len(data)} bytes is too short for a ROS 2 header")
    if data[0] != 0 or data[1] != 1:
        raise ValueError(f"CDR encapsulation {bytes(data[:2]).hex()} is not little-endian CDR (0001)")
    (n,) = np.frombuffer(data, dtype="<u4", count=1, offset=12)
    end = 12 + int(n)  # payload offset of the byte after frame_id
    return 4 + ((end + 7) & ~7)


def _stamp_ns(rows: np.ndarray) -> np.ndarray:
    sec = rows[:, 4:8].copy().view("<i4")[:, 0].astype(np.int64)
    nsec = rows[:, 8:12].copy().view("<u4")[:, 0].astype(np.int64)
    return sec * 1_000_000_000 + nsec


def decode_temperature(data: bytes | memoryview, topic: str, log_time: int) -> ScalarSeries:
    """One ``sensor_msgs/msg/Temperature`` message (degC) at its header stamp (the log time if unset)."""
    off = _fields_offset(data)
    if len(data) < off + 16:
        raise ValueError(f"{len(data)} bytes is too short for a Temperature message")
    row = np.frombuffer(data, np.uint8, count=16)[None, :]
    t = int(_stamp_ns(row)[0]) or log_time
    value = float(np.frombuffer(data, "<f8", count=1, offset=off)[0])
    return ScalarSeries(topic, np.array([t], dtype=np.int64), np.array([value]), "degC")


class ImuDecoder:
    """Imu messages of one topic into sample blocks of its three acceleration axes."""

    def __init__(self, topic: str, quality: DataQuality, rate_hz: float | None = None, batch: int = 2000) -> None:
        self.topic = topic
        self.q = quality
        self.rate_hz = rate_hz
        self.batch = batch
        self._data: list[np.ndarray] = []  # rows of message bytes, one length
        self._log: list[np.ndarray] = []
        self._pending = 0
        self._length = -1
        self._origin_ns: int | None = None  # grid time of sample 0 of the current segment
        self._index = 0  # samples in the current segment
        self._seq = 0
        self._fit: list[tuple[np.ndarray, np.ndarray]] = []  # (grid position s, stamp - grid s) for drift
        self._last_stamp: int | None = None

    @property
    def channels(self) -> list[str]:
        return [f"{self.topic}/linear_acceleration/{a}" for a in AXES]

    def add(self, data: bytes | memoryview, log_time: int) -> list[SampleBlock]:
        """One message (its CDR bytes)."""
        return self.add_rows(np.frombuffer(bytes(data), np.uint8)[None, :], np.array([log_time], dtype=np.int64))

    def add_rows(self, rows: np.ndarray, log_time: np.ndarray) -> list[SampleBlock]:
        """Messages of one length as rows of bytes, with their log times."""
        out: list[SampleBlock] = []
        if rows.shape[1] != self._length and self._data:
            out += self.flush()
        self._length = rows.shape[1]
        self._data.append(rows)
        self._log.append(log_time)
        self._pending += len(rows)
        if self._pending >= self.batch:
            out += self.flush()
        return out

    def flush(self) -> list[SampleBlock]:
        if not self._data:
            return []
        rows = np.concatenate(self._data) if len(self._data) > 1 else self._data[0]
        logs = np.concatenate(self._log) if len(self._log) > 1 else self._log[0]
        self._data, self._log, self._pending = [], [], 0
        try:
            off = _fields_offset(rows[0].tobytes())
            need = off + 200 + 24
            if rows.shape[1] < need:
                raise ValueError(f"{rows.shape[1]} bytes is too short for an Imu message with this frame_id ({need} needed)")
        except ValueError as exc:  # every message of the run has this layout: all are lost, all counted
            reason = "undecodable message"
            self.q.skipped_by_reason[reason] = self.q.skipped_by_reason.get(reason, 0) + len(rows)
            first = int(logs[0])
            self.q.error(f"{self.topic}: {len(rows)} Imu message(s) of {rows.shape[1]} bytes from log time {first} ns: {exc}")
            return []
        stamps = _stamp_ns(rows)
        stamps = np.where(stamps == 0, logs, stamps)
        acc = np.ascontiguousarray(rows[:, off + 200 : off + 224]).view("<f8").reshape(len(rows), 3)
        return self._blocks(stamps, acc)

    def _blocks(self, stamps: np.ndarray, acc: np.ndarray) -> list[SampleBlock]:
        if self.rate_hz is None:
            steps = np.diff(stamps)
            steps = steps[steps > 0]
            if not len(steps):
                self.q.skip("Imu run too short to know its rate", f"{self.topic}: give its rate_hz")
                return []
            typical = steps[steps < 1.5 * float(np.median(steps))]  # gaps left out
            self.rate_hz = float(f"{1e9 / float(np.mean(typical)):.4g}")
        rate = self.rate_hz
        period_ns = 1e9 / rate
        # a stamp at or before an earlier one is a repeated or reordered sample: dropped, counted
        ref = self._last_stamp if self._last_stamp is not None else int(stamps[0]) - 1
        back = stamps <= np.maximum.accumulate(np.concatenate([[ref], stamps]))[:-1]
        if back.any():
            reason = "Imu sample not after the previous stamp"
            self.q.skipped_by_reason[reason] = self.q.skipped_by_reason.get(reason, 0) + int(back.sum())
            stamps, acc = stamps[~back], acc[~back]
        if not len(stamps):
            return []
        last = self._last_stamp
        steps = np.diff(np.concatenate([[last], stamps])) if last is not None else np.concatenate([[0], np.diff(stamps)])
        gaps = np.flatnonzero(steps > 1.5 * period_ns)
        out: list[SampleBlock] = []
        for a, b in zip(np.concatenate([[0], gaps]), np.concatenate([gaps, [len(stamps)]]), strict=True):
            if a in gaps or self._origin_ns is None:
                if self._origin_ns is not None:
                    lost = round(steps[a] / period_ns) - 1
                    ch = self.channels[0]
                    self.q.gaps_by_channel[ch] = self.q.gaps_by_channel.get(ch, 0) + 1
                    self.q.error(
                        f"{self.topic}: header stamps step {steps[a] / 1e6:.3f} ms at {int(stamps[a])} ns: "
                        f"about {lost} sample(s) missing"
                    )
                self._origin_ns, self._index = int(stamps[a]), 0
            if b <= a:
                continue
            block_start = self._origin_ns + round(self._index * period_ns)
            grid_s = (self._index + np.arange(b - a)) / rate
            self._fit.append((grid_s, (stamps[a:b] - self._origin_ns) / 1e9 - grid_s))
            for axis, ch in enumerate(self.channels):
                out.append(SampleBlock(ch, block_start, rate, acc[a:b, axis].copy(), self._seq, "m/s^2"))
            self._seq += 1
            self._index += b - a
        self._last_stamp = int(stamps[-1])
        return out

    def finish(self) -> list[SampleBlock]:
        """The last run, and the clock report (drift of the grid against the stamps, jitter)."""
        out = self.flush()
        if self._fit:
            x = np.concatenate([f[0] for f in self._fit])
            y = np.concatenate([f[1] for f in self._fit])
            clock: dict[str, float | int] = {"samples": len(x), "rate_hz": float(self.rate_hz or math.nan)}
            if len(x) >= 3 and float(np.ptp(x)) > 0:
                slope, icept = np.polyfit(x, y, 1)
                clock["drift_ppm"] = float(slope * 1e6)
                clock["jitter_us"] = float(np.std(y - (slope * x + icept)) * 1e6)
            for ch in self.channels:
                self.q.clock_by_channel[ch] = clock
        return out


def imu_rate(rates_hz: dict[str, float] | None, topic: str) -> float | None:
    """The configured rate of an Imu topic: given for the topic or for any of its axis channels."""
    if not rates_hz:
        return None
    for key in (topic, *(f"{topic}/linear_acceleration/{a}" for a in AXES)):
        if key in rates_hz:
            return float(rates_hz[key])
    return None
