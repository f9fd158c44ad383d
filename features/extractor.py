"""Windowed feature extraction, in one batch or streaming block by block, with the same numbers.

Both paths cut a channel into windows at absolute sample indices ``k * hop`` counted from the
channel's first sample and hand each window to :func:`features.window.spectrum_step` and, once its
speed is known, :func:`features.window.speed_step`; streaming only decides *when* a window is
complete. Operating-point values (speed, torque, temperatures) over a
window come from :func:`operating_value`, given every slow sample the window needs.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from ._kernels import window_moments
from .errors import FeaturesError
from .gear import GearBaseline
from .orders import shaft_phase
from .settings import TIME_NAMES, FeatureSettings
from .speed import interval_confidence, phase_from_edges, rising_edges, window_speed_from_spectrum
from .window import (
    EnvelopeView,
    TsaView,
    WindowHistory,
    WindowSpectra,
    spectrum_step,
    speed_step,
    time_values,
)

__all__ = [
    "ExtractorConfig",
    "FeatureFrame",
    "SpectrumSummary",
    "StreamingExtractor",
    "extract_features",
    "operating_value",
    "time_indicators",
    "window_speed_rad_s",
]


@dataclass(frozen=True, slots=True)
class ExtractorConfig:
    """What to compute and over which windows.

    Attributes
    ----------
    accel_channels : tuple of str
        High-rate channels to analyze (samples in m/s**2).
    settings : FeatureSettings
        What each window computes (see :mod:`features.window`); its ``measured_teeth`` is the tooth
        count on the shaft whose speed is measured (mesh = z * n / 60).
    scalar_channels : tuple of str
        Slow channels averaged over each window (SI values; temperatures in degC).
    speed_channel : str or None
        The slow channel holding shaft speed (rad/s), one of `scalar_channels`.
    constant_speed_rad_s : float or None
        Shaft speed to assume when there is no speed channel.
    window_s, overlap : float
        Window length (s) and fractional overlap (0 <= overlap < 1).
    speed_source : {"channel", "vibration", "tach"}
        Where the window's speed comes from: the speed channel (else `constant_speed_rad_s`); the
        mesh line in the window's own spectrum within `tacholess_range_rpm` (tacholess; the frame's
        ``speed_confidence`` says how clear the line was); or the pulses of `tach_channel` inside the
        window (``speed_confidence``: the worst pulse interval's, see
        :func:`features.speed.interval_confidence`).
    tach_channel : str or None
        A high-rate pulse channel on the measured shaft, `tach_pulses_per_rev` pulses per
        revolution, each a rising crossing of `tach_threshold` (in the channel's unit).
    torque_channel : str or None
        The slow channel holding the load torque (N*m), one of `scalar_channels`: NA4*, FM4* and the
        residual's growth are judged against a baseline at the window's load (one per operating
        class, :func:`features.gear.same_load`).

    The TSA follows the shaft's angle through the window: from the tach pulses, or from the speed
    channel's samples integrated (:func:`features.orders.shaft_phase`), so a run-up does not smear
    it; only with a constant or tacholess speed is the angle taken as uniform.
    """

    accel_channels: tuple[str, ...]
    settings: FeatureSettings
    scalar_channels: tuple[str, ...] = ()
    speed_channel: str | None = None
    constant_speed_rad_s: float | None = None
    window_s: float = 1.0
    overlap: float = 0.5
    speed_source: str = "channel"
    tacholess_range_rpm: tuple[float, float] | None = None
    tach_channel: str | None = None
    tach_pulses_per_rev: int = 1
    tach_threshold: float = 2.5
    torque_channel: str | None = None

    def __post_init__(self) -> None:
        if not self.window_s > 0:
            raise FeaturesError(f"window_s={self.window_s} must be > 0")
        if not 0.0 <= self.overlap < 1.0:
            raise FeaturesError(f"overlap={self.overlap} must be in [0, 1)")
        if self.torque_channel is not None and self.torque_channel not in self.scalar_channels:
            raise FeaturesError(f"torque_channel={self.torque_channel!r} is not one of {self.scalar_channels}")
        if self.speed_channel is not None and self.speed_channel not in self.scalar_channels:
            raise FeaturesError(f"speed_channel={self.speed_channel!r} is not one of {self.scalar_channels}")
        if self.speed_source not in ("channel", "vibration", "tach"):
            raise FeaturesError(f"speed_source={self.speed_source!r} must be 'channel', 'vibration' or 'tach'")
        if self.speed_source == "tach" and self.tach_channel is None:
            raise FeaturesError("speed_source='tach' needs tach_channel (the pulse channel)")
        if self.tach_pulses_per_rev < 1:
            raise FeaturesError(f"tach_pulses_per_rev={self.tach_pulses_per_rev} must be >= 1")
        if self.speed_source == "vibration" and self.tacholess_range_rpm is None:
            raise FeaturesError("speed_source='vibration' needs tacholess_range_rpm (the band the mesh line may move in)")

    def window_samples(self, rate_hz: float) -> tuple[int, int]:
        """(window length, hop) in samples at `rate_hz`."""
        n = round(self.window_s * rate_hz)
        hop = max(1, round(n * (1.0 - self.overlap)))
        if n < 16:
            raise FeaturesError(f"window of {self.window_s} s at {rate_hz} Hz has only {n} samples")
        return n, hop


@dataclass(frozen=True, slots=True)
class FeatureFrame:
    """Indicators of one analysis window of one gearbox.

    ``channels[ch][name]`` holds each accelerometer's indicators (RMS, SD, peak in m/s**2; crest
    factor and kurtosis dimensionless; mesh frequencies in Hz; harmonic amplitudes in m/s**2);
    ``operating`` holds the window's mean of each slow channel (SI; temperatures in degC) and
    ``speed_rad_s`` when known.
    """

    index: int
    start_ns: int
    end_ns: int
    channels: dict[str, dict[str, float]]
    operating: dict[str, float]

    def to_row(self) -> dict[str, float | int]:
        """One flat table row: ``window``, ``start_ns``, ``end_ns``, ``<channel>.<indicator>``, ...."""
        row: dict[str, float | int] = {"window": self.index, "start_ns": self.start_ns, "end_ns": self.end_ns}
        for name, value in self.operating.items():
            row[name] = value
        for ch, values in self.channels.items():
            for name, value in values.items():
                row[f"{ch}.{name}"] = value
        return row


def time_indicators(windows: np.ndarray) -> dict[str, np.ndarray]:
    """RMS, SD, peak (unit of the input), crest factor and kurtosis of each row of `windows`.

    The same values :func:`features.window.spectrum_step` gives a window (one compiled two-pass
    loop per row; the tests hold them equal to rms(), standard_deviation(), peak(), crest_factor()
    and kurtosis()).
    """
    w = np.asarray(windows, dtype=np.float64)
    if w.ndim == 1:
        w = w[None, :]
    rows = [time_values(m) for m in window_moments(w)]
    return {name: np.array([r[name] for r in rows]) for name in TIME_NAMES}


def operating_value(time_ns: np.ndarray, values: np.ndarray, start_ns: int, end_ns: int) -> float:
    """Mean of the slow samples in ``[start_ns, end_ns)``; with none there, the linear interpolation
    at the window centre (held constant beyond the ends); NaN with no samples at all."""
    if len(values) == 0:
        return math.nan
    lo, hi = np.searchsorted(time_ns, [start_ns, end_ns], side="left")
    if hi > lo:
        return float(np.mean(values[lo:hi]))
    centre = 0.5 * (start_ns + end_ns)
    return float(np.interp(centre, time_ns.astype(np.float64), values))


def window_speed_rad_s(
    config: ExtractorConfig, speed_series: tuple[np.ndarray, np.ndarray] | None, start_ns: int, end_ns: int
) -> float:
    """Shaft speed (rad/s) over a window: the speed channel's :func:`operating_value`, else the
    configured constant speed, else NaN."""
    speed = math.nan
    if speed_series is not None:
        speed = operating_value(*speed_series, start_ns, end_ns)
    if not math.isfinite(speed) and config.constant_speed_rad_s is not None:
        speed = float(config.constant_speed_rad_s)
    return speed


@dataclass(slots=True)
class SpectrumSummary:
    """Spectra kept for the report: the mean amplitude spectrum and a coarse spectrogram."""

    freq_hz: np.ndarray
    sum_amplitude: npt.NDArray[np.float64]
    count: int = 0
    max_bins: int = 1024
    spectrogram_db: list[np.ndarray] = field(default_factory=list)
    spectrogram_t_ns: list[int] = field(default_factory=list)

    @property
    def mean_amplitude(self) -> np.ndarray:
        return self.sum_amplitude / max(self.count, 1)

    @property
    def spectrogram_freq_hz(self) -> np.ndarray:
        f = self.freq_hz[1:]
        g = self._group()
        result: np.ndarray = f[: (len(f) // g) * g].reshape(-1, g).mean(axis=1)
        return result

    def _group(self) -> int:
        return max(1, math.ceil((len(self.freq_hz) - 1) / self.max_bins))

    def add(self, start_ns: Iterable[int], amplitude: np.ndarray) -> None:
        self.sum_amplitude += amplitude.sum(axis=0)
        self.count += amplitude.shape[0]
        g = self._group()
        a = amplitude[:, 1:]
        a = a[:, : (a.shape[1] // g) * g].reshape(a.shape[0], -1, g)
        power = np.mean(a * a, axis=2)
        for t, row in zip(start_ns, power, strict=True):
            self.spectrogram_t_ns.append(int(t))
            self.spectrogram_db.append((10.0 * np.log10(row + 1e-30)).astype(np.float32))


@dataclass(frozen=True, slots=True)
class _Pending:
    """One channel's window: speed-free values done, the rest waiting for the speed samples."""

    spectra: WindowSpectra
    rate_hz: float
    start_ns: int
    end_ns: int
    n: int


@dataclass(slots=True)
class _TachState:
    """The tach channel's rising edges so far, in seconds from its first sample.

    Blocks are fed in order; the batch path feeds the whole recording as one block, and the edges
    come out the same (each edge is computed from the same two samples and absolute index).
    """

    origin_ns: int
    rate_hz: float
    threshold: float
    pulses_per_rev: int
    next_index: int = 0  # absolute index of the sample after the last one seen
    last: float | None = None  # that sample, for an edge across two blocks
    edges_s: npt.NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    end_ns: int = 0  # time of the last sample seen
    gaps: int = 0

    def add(self, start_ns: int, rate_hz: float, x: np.ndarray) -> None:
        if len(x) == 0:
            return
        if rate_hz != self.rate_hz:
            self.edges_s = self.edges_s + (self.origin_ns - start_ns) / 1e9
            self.origin_ns, self.rate_hz, self.next_index, self.last = int(start_ns), float(rate_hz), 0, None
            self.gaps += 1
        index = (start_ns - self.origin_ns) * self.rate_hz / 1e9
        first = self.next_index
        if abs(index - first) > 0.5:
            self.gaps += 1
            first, self.last = round(index), None
        edges = rising_edges(x, self.threshold, first, self.last) / self.rate_hz
        if len(edges):
            self.edges_s = np.concatenate([self.edges_s, edges])
        self.next_index = first + len(x)
        self.last = float(x[-1])
        self.end_ns = self.origin_ns + round((self.next_index - 1) * 1e9 / self.rate_hz)

    def window(self, start_ns: int, end_ns: int) -> np.ndarray:
        """Edge times inside ``[start_ns, end_ns)``, in seconds from `start_ns`."""
        s0 = (start_ns - self.origin_ns) / 1e9
        s1 = (end_ns - self.origin_ns) / 1e9
        lo, hi = np.searchsorted(self.edges_s, [s0, s1], side="left")
        return self.edges_s[lo:hi] - s0

    def speed(self, start_ns: int, end_ns: int) -> tuple[float, float]:
        """(mean speed rad/s over the whole pulse intervals inside the window, worst interval
        confidence); NaN and 0 with fewer than two pulses."""
        e = self.window(start_ns, end_ns)
        if len(e) < 2:
            return math.nan, 0.0
        speed = 2.0 * math.pi / self.pulses_per_rev * (len(e) - 1) / float(e[-1] - e[0])
        return speed, float(np.min(interval_confidence(np.diff(e))))

    def phase(self, start_ns: int, end_ns: int, n: int, rate_hz: float) -> np.ndarray | None:
        """Shaft angle at the window's `n` samples, or None with fewer than three pulses."""
        e = self.window(start_ns, end_ns)
        if len(e) < 3:
            return None
        return phase_from_edges(e, np.arange(n) / rate_hz, pulses_per_rev=self.pulses_per_rev)

    def trim(self, before_ns: int) -> None:
        cut = int(np.searchsorted(self.edges_s, (before_ns - self.origin_ns) / 1e9, side="left"))
        if cut > 64:
            self.edges_s = self.edges_s[cut:]


STEADY_SPEED_SPREAD = 3e-3  # speed samples of a window within this (max - min) / mean: one speed


def _around(series: tuple[np.ndarray, np.ndarray], start_ns: int, end_ns: int) -> slice:
    """The speed samples inside a window and one on either side (both paths hold those when the
    window is finished)."""
    t = series[0]
    i0 = max(int(np.searchsorted(t, start_ns, side="left")) - 1, 0)
    return slice(i0, min(int(np.searchsorted(t, end_ns, side="left")) + 1, len(t)))


def _steady(series: tuple[np.ndarray, np.ndarray], start_ns: int, end_ns: int) -> bool:
    """Whether the speed samples of a window (and one on either side) spread less than
    :data:`STEADY_SPEED_SPREAD`: then their wiggle is the sensor's noise, which integrated into an
    angle would smear the TSA's high orders (at 1200 rpm, 2e-4 of speed noise per 0.1 s sample turns
    the 30th mesh harmonic by about a radian), and the TSA takes a uniform angle at the window's
    speed refined on its mesh line instead (:func:`features.gear.refined_mesh_hz`)."""
    part = series[1][_around(series, start_ns, end_ns)]
    if len(part) < 1:
        return False
    mean = float(np.mean(part))
    return bool(mean > 0 and (float(np.max(part)) - float(np.min(part))) < STEADY_SPEED_SPREAD * mean)


def _speed_phase(series: tuple[np.ndarray, np.ndarray], start_ns: int, end_ns: int, n: int, rate_hz: float) -> np.ndarray | None:
    """Shaft angle at a window's `n` samples from the speed samples :func:`_around` it; None with
    fewer than two."""
    t, v = series
    near = _around(series, start_ns, end_ns)
    if near.stop - near.start < 2:
        return None
    return shaft_phase(np.arange(n) / rate_hz, (t[near] - start_ns) / 1e9, v[near])


@dataclass(slots=True)
class _ChannelState:
    origin_ns: int  # time of absolute sample index 0
    rate_hz: float
    n: int
    hop: int
    buffer: np.ndarray  # samples from absolute index `buffer_index`
    buffer_index: int = 0
    next_window: int = 0
    gaps: int = 0
    parts: list[np.ndarray] = field(default_factory=list)  # appended after `buffer`, not yet joined
    parts_len: int = 0

    def join(self) -> None:
        if self.parts:
            self.buffer = np.concatenate([self.buffer, *self.parts])
            self.parts, self.parts_len = [], 0


class StreamingExtractor:
    """Feature frames from blocks as they arrive, identical to :func:`extract_features`.

    Feed high-rate samples with :meth:`add_samples` and slow values with :meth:`add_scalars` in
    any interleaving roughly in time order; iterate :meth:`frames` (or take :meth:`flush` at the
    end) for finished frames. A frame waits until every slow channel seen so far has a sample at or
    past the window end, so its operating point is computed from the same samples as in batch.
    A block that does not continue its channel where the last one ended starts a new segment: the
    gap is counted in ``gaps``, and windows resume on the grid after it.
    """

    def __init__(
        self,
        config: ExtractorConfig,
        *,
        keep_spectra: bool = False,
        gear_baselines: Mapping[str, Mapping[str, tuple[GearBaseline, ...]]] | None = None,
    ) -> None:
        self.config = config
        self.keep_spectra = keep_spectra
        self.spectra: dict[str, SpectrumSummary] = {}
        self._channels: dict[str, _ChannelState] = {}
        self._scalar_t: dict[str, list[np.ndarray]] = {c: [] for c in config.scalar_channels}
        self._scalar_v: dict[str, list[np.ndarray]] = {c: [] for c in config.scalar_channels}
        self._scalar_last: dict[str, int] = {}
        # window index -> (start_ns, end_ns, {channel: its window, awaiting the mesh lines})
        self._pending: dict[int, tuple[int, int, dict[str, _Pending]]] = {}
        self._ready: list[FeatureFrame] = []
        self.gaps: dict[str, int] = {}
        # per channel; `gear_baselines` (channel -> shaft -> healthy state per load) holds NA4*/FM4* to healthy runs
        bases = gear_baselines or {}
        self._history: dict[str, WindowHistory] = {
            ch: WindowHistory(baselines=dict(bases.get(ch, {})), keep_views=keep_spectra) for ch in config.accel_channels
        }
        self._tach: _TachState | None = None
        self._expected: set[str] = set()  # channels to wait for (expect())

    def expect(self, channels: Iterable[str]) -> None:
        """Channels to wait for (the pipeline's: every configured accelerometer): a window waits
        for one that has not started yet until another channel is a window past it, so the
        channels of one file, or of one stream's first blocks, share their frames."""
        self._expected.update(ch for ch in channels if ch in self.config.accel_channels)

    def views(self) -> dict[str, tuple[EnvelopeView | None, dict[str, TsaView]]]:
        """Per channel (``keep_spectra``): the window with the strongest bearing evidence and, per
        shaft, the one with the highest FM4 -- the report's diagnosis figures."""
        return {ch: (h.envelope_view, dict(h.tsa_views)) for ch, h in self._history.items() if h.envelope_view or h.tsa_views}

    def gear_baselines(self) -> dict[str, dict[str, tuple[GearBaseline, ...]]]:
        """What this run gives as a healthy baseline: per channel and shaft, one per load, the mean
        residual and difference variances of its TSA records at that load
        (:meth:`features.gear.GearEnsemble.as_baseline`)."""
        out: dict[str, dict[str, tuple[GearBaseline, ...]]] = {}
        for ch, h in self._history.items():
            got = {shaft: tuple(e.as_baseline() for e in own if e.records) for shaft, own in h.ensembles.items()}
            out[ch] = {shaft: b for shaft, b in got.items() if b}
        return out

    # -- input -----------------------------------------------------------------------------
    def add_scalars(self, channel: str, time_ns: np.ndarray, values: np.ndarray) -> None:
        """Slow values of `channel` (SI; temperatures in degC)."""
        if channel not in self._scalar_t:
            return
        t = np.asarray(time_ns, dtype=np.int64)
        if len(t) == 0:
            return
        self._scalar_t[channel].append(t)
        self._scalar_v[channel].append(np.asarray(values, dtype=np.float64))
        self._scalar_last[channel] = max(self._scalar_last.get(channel, int(t[-1])), int(t[-1]))
        self._release()

    def add_samples(self, channel: str, start_ns: int, rate_hz: float, samples: np.ndarray, *, segment: bool = False) -> None:
        """A block of high-rate samples (m/s**2; the tach channel in its own unit) of `channel` whose
        first sample is at `start_ns`. A `segment` block (a snapshot's first, :mod:`ingest.snapshots`)
        that does not continue the channel starts its windows at its first sample, the window
        numbers going on, and the gap before it is not counted (the series' design)."""
        if channel == self.config.tach_channel:
            self._add_tach(int(start_ns), float(rate_hz), np.asarray(samples, dtype=np.float64))
            self._release()
            return
        if channel not in self.config.accel_channels:
            return
        # a copy the extractor owns (the caller may reuse its buffer), made once: a float32 block
        # is converted by the copy itself
        x = np.array(samples, dtype=np.float64, copy=True)
        st = self._channels.get(channel)
        if st is None:
            n, hop = self.config.window_samples(rate_hz)
            st = _ChannelState(int(start_ns), float(rate_hz), n, hop, x)
            self._channels[channel] = st
        else:
            expected = st.buffer_index + len(st.buffer) + st.parts_len
            index = (start_ns - st.origin_ns) * st.rate_hz / 1e9
            if rate_hz != st.rate_hz or abs(index - expected) > 0.5:
                # Not contiguous: a new segment on the same window grid (a snapshot: on its own)
                if not segment:
                    st.gaps += 1
                    self.gaps[channel] = st.gaps
                if segment and rate_hz == st.rate_hz:
                    st.buffer_index = st.next_window * st.hop
                    st.origin_ns = int(start_ns) - round(st.buffer_index * 1e9 / st.rate_hz)
                elif rate_hz != st.rate_hz:
                    n, hop = self.config.window_samples(rate_hz)
                    st.origin_ns, st.rate_hz, st.n, st.hop = int(start_ns), float(rate_hz), n, hop
                    st.buffer_index, st.next_window = 0, 0
                else:
                    st.buffer_index = round(index)
                    st.next_window = max(st.next_window, -(-st.buffer_index // st.hop))
                st.buffer = x
                st.parts, st.parts_len = [], 0
            else:
                st.parts.append(x)
                st.parts_len += len(x)
        # Join the pieces only once the next window is complete.
        if st.buffer_index + len(st.buffer) + st.parts_len >= st.next_window * st.hop + st.n:
            st.join()
            self._compute(channel, st)
            self._release()

    def _add_tach(self, start_ns: int, rate_hz: float, x: np.ndarray) -> None:
        cfg = self.config
        if self._tach is None:
            self._tach = _TachState(start_ns, rate_hz, cfg.tach_threshold, cfg.tach_pulses_per_rev)
        self._tach.add(start_ns, rate_hz, x)
        if self._tach.gaps:
            self.gaps[str(cfg.tach_channel)] = self._tach.gaps

    # -- output ----------------------------------------------------------------------------
    def frames(self) -> Iterator[FeatureFrame]:
        """Frames finished so far (each once)."""
        ready, self._ready = self._ready, []
        yield from ready

    def flush(self) -> list[FeatureFrame]:
        """At the end of the stream: every remaining complete window, as frames."""
        for index in sorted(self._pending):
            self._ready.append(self._frame(index))
        self._pending.clear()
        return list(self.frames())

    # -- internals -------------------------------------------------------------------------
    def _compute(self, channel: str, st: _ChannelState) -> None:
        first = st.next_window
        # windows k with k*hop >= buffer_index and k*hop + n <= buffer end
        end = st.buffer_index + len(st.buffer)
        last = (end - st.n) // st.hop
        first = max(first, -(-st.buffer_index // st.hop))
        if last < first:
            return
        ks = range(first, last + 1)  # usually one window: Python ints, rounded as numpy rounds (half to even)
        offset = first * st.hop - st.buffer_index
        starts = [st.origin_ns + round(k * st.hop * 1e9 / st.rate_hz) for k in ks]
        ends = [st.origin_ns + round((k * st.hop + st.n) * 1e9 / st.rate_hz) for k in ks]
        buf, n, hop, settings = st.buffer, st.n, st.hop, self.config.settings
        done = [spectrum_step(buf[offset + j * hop : offset + j * hop + n], st.rate_hz, settings) for j in range(len(ks))]
        if self.keep_spectra:
            summary = self.spectra.get(channel)
            freq = done[0].freq_hz
            if summary is None:
                summary = SpectrumSummary(freq, np.zeros_like(freq))
                self.spectra[channel] = summary
            if len(summary.freq_hz) == len(freq):
                summary.add(np.array(starts, dtype=np.int64), np.stack([d.amplitude for d in done]))
        for j, k in enumerate(ks):
            entry = self._pending.get(k)
            if entry is None:
                entry = (starts[j], ends[j], {})
                self._pending[k] = entry
            entry[2][channel] = _Pending(done[j], st.rate_hz, starts[j], ends[j], st.n)
        st.next_window = int(last) + 1
        keep_from = st.next_window * st.hop - st.buffer_index
        # a view, not a copy: the next window's join copies it anyway (the windows handed on hold
        # views of the same array, which nothing writes)
        st.buffer = st.buffer[keep_from:] if keep_from > 0 else st.buffer
        st.buffer_index += max(keep_from, 0)

    def _series(self, channel: str) -> tuple[np.ndarray, np.ndarray]:
        ts, vs = self._scalar_t[channel], self._scalar_v[channel]
        if len(ts) > 1:
            order = None
            t, v = np.concatenate(ts), np.concatenate(vs)
            if np.any(np.diff(t) < 0):
                order = np.argsort(t, kind="stable")
                t, v = t[order], v[order]
            self._scalar_t[channel], self._scalar_v[channel] = [t], [v]
        if not ts:
            return np.zeros(0, dtype=np.int64), np.zeros(0)
        return self._scalar_t[channel][0], self._scalar_v[channel][0]

    def _scalars_cover(self, end_ns: int) -> bool:
        if self._tach is not None and self._tach.end_ns < end_ns:
            return False
        return all(last >= end_ns for last in self._scalar_last.values())

    def _release(self) -> None:
        if not self._pending:
            return
        progress = {ch: st.next_window for ch, st in self._channels.items()}
        waiting = any(ch not in self._channels for ch in self._expected)
        furthest = max(progress.values(), default=0)
        for index in sorted(self._pending):
            _start_ns, end_ns, chans = self._pending[index]
            done = all(ch in chans or progress[ch] > index for ch in self._channels)
            if not done or not self._scalars_cover(end_ns) or (waiting and furthest <= index + 1):
                break
            self._ready.append(self._frame(index))
            del self._pending[index]
        self._trim_scalars()

    def _trim_scalars(self) -> None:
        # Keep what pending and future windows can still need: samples from one before the
        # oldest window start that can still come.
        oldest = min((s for s, _, _ in self._pending.values()), default=None)
        if oldest is None:
            nexts = [st.origin_ns + round(st.next_window * st.hop * 1e9 / st.rate_hz) for st in self._channels.values()]
            oldest = min(nexts, default=None)
        if oldest is None:
            return
        if self._tach is not None:
            self._tach.trim(oldest)
        for ch in self._scalar_t:
            t, v = self._series(ch)
            if len(t) > 64:
                cut = max(int(np.searchsorted(t, oldest, side="left")) - 1, 0)
                if cut > 0:
                    self._scalar_t[ch], self._scalar_v[ch] = [t[cut:]], [v[cut:]]

    def _frame(self, index: int) -> FeatureFrame:
        start_ns, end_ns, chans = self._pending[index]
        operating = {ch: operating_value(*self._series(ch), start_ns, end_ns) for ch in self.config.scalar_channels}
        cfg = self.config
        series = self._series(cfg.speed_channel) if cfg.speed_channel is not None else None
        return _finish_frame(cfg, index, start_ns, end_ns, chans, operating, series, self._tach, self._history)


def _finish_frame(
    cfg: ExtractorConfig,
    index: int,
    start_ns: int,
    end_ns: int,
    chans: Mapping[str, _Pending],
    operating: dict[str, float],
    speed_series: tuple[np.ndarray, np.ndarray] | None,
    tach: _TachState | None,
    history: dict[str, WindowHistory],
) -> FeatureFrame:
    """The frame of one window: its speed, then every channel's speed-dependent indicators."""
    ordered: dict[str, dict[str, float]] = {}
    source = cfg.speed_source
    confidence: float | None = None
    if source == "vibration":
        first = next((chans[ch] for ch in cfg.accel_channels if ch in chans), None)
        frame_speed = math.nan
        if first is not None:
            assert cfg.tacholess_range_rpm is not None and cfg.settings.measured_teeth is not None
            frame_speed, confidence = window_speed_from_spectrum(
                first.spectra.freq_hz,
                first.spectra.amplitude,
                teeth=cfg.settings.measured_teeth,
                speed_range_rpm=cfg.tacholess_range_rpm,
            )
    elif source == "tach":
        frame_speed, confidence = tach.speed(start_ns, end_ns) if tach is not None else (math.nan, 0.0)
    else:
        frame_speed = window_speed_rad_s(cfg, speed_series, start_ns, end_ns)
    operating["speed_rad_s"] = frame_speed
    if confidence is not None:
        operating["speed_confidence"] = confidence
    wants_phase = cfg.settings.has("tsa")
    torque = operating.get(cfg.torque_channel, math.nan) if cfg.torque_channel is not None else math.nan
    for ch in cfg.accel_channels:
        p = chans.get(ch)
        if p is None:
            continue
        phase = None
        if source == "vibration":
            speed = frame_speed
        elif source == "tach":
            speed = tach.speed(p.start_ns, p.end_ns)[0] if tach is not None else math.nan
            if wants_phase and tach is not None:
                phase = tach.phase(p.start_ns, p.end_ns, p.n, p.rate_hz)
        else:
            speed = window_speed_rad_s(cfg, speed_series, p.start_ns, p.end_ns)
            if wants_phase and speed_series is not None and not _steady(speed_series, p.start_ns, p.end_ns):
                phase = _speed_phase(speed_series, p.start_ns, p.end_ns, p.n, p.rate_hz)
        hist = history.setdefault(ch, WindowHistory())
        hist.start_ns = p.start_ns  # the time a view this window replaces is stamped with
        ordered[ch] = speed_step(p.spectra, p.rate_hz, speed, cfg.settings, hist, phase_rad=phase, torque_nm=torque)
    return FeatureFrame(index, start_ns, end_ns, ordered, operating)


def extract_features(
    config: ExtractorConfig,
    accel: Mapping[str, tuple[int, float, np.ndarray]],
    scalars: Mapping[str, tuple[np.ndarray, np.ndarray]] | None = None,
) -> list[FeatureFrame]:
    """Batch path: frames of whole contiguous recordings.

    Parameters
    ----------
    accel : mapping of channel to (start_ns, rate_hz, samples)
        Each high-rate channel's whole recording (m/s**2; the tach channel, if configured, in its
        own unit).
    scalars : mapping of channel to (time_ns, values), optional
        Each slow channel's whole, time-ordered series (SI; temperatures in degC).
    """
    series = {ch: (np.asarray(t, dtype=np.int64), np.asarray(v, dtype=np.float64)) for ch, (t, v) in (scalars or {}).items()}
    for ch in config.scalar_channels:
        series.setdefault(ch, (np.zeros(0, dtype=np.int64), np.zeros(0)))
    per_window: dict[int, tuple[int, int, dict[str, _Pending]]] = {}
    for ch in config.accel_channels:
        if ch not in accel:
            continue
        start_ns, rate_hz, samples = accel[ch]
        x = np.asarray(samples, dtype=np.float64)
        n, hop = config.window_samples(rate_hz)
        if len(x) < n:
            continue
        count = (len(x) - n) // hop + 1
        ks = np.arange(count)
        starts = start_ns + np.round(ks * hop * 1e9 / rate_hz).astype(np.int64)
        ends = start_ns + np.round((ks * hop + n) * 1e9 / rate_hz).astype(np.int64)
        for j in range(count):
            w = spectrum_step(np.ascontiguousarray(x[j * hop : j * hop + n]), rate_hz, config.settings)
            entry = per_window.setdefault(j, (int(starts[j]), int(ends[j]), {}))
            entry[2][ch] = _Pending(w, rate_hz, int(starts[j]), int(ends[j]), n)
    tach = None
    if config.tach_channel is not None and config.tach_channel in accel:
        t_start, t_rate, pulses = accel[config.tach_channel]
        tach = _TachState(int(t_start), float(t_rate), config.tach_threshold, config.tach_pulses_per_rev)
        tach.add(int(t_start), float(t_rate), np.asarray(pulses, dtype=np.float64))
    frames = []
    history: dict[str, WindowHistory] = {}
    speed_series = series[config.speed_channel] if config.speed_channel is not None else None
    for k in sorted(per_window):
        start_ns, end_ns, chans = per_window[k]
        operating = {ch: operating_value(*series[ch], start_ns, end_ns) for ch in config.scalar_channels}
        frames.append(_finish_frame(config, k, start_ns, end_ns, chans, operating, speed_series, tach, history))
    return frames
