"""The pipeline core: one gearbox's items in, feature frames out; no files, sockets or clock.

:class:`Pipeline` owns everything between a reader's items and the frames: which topic is which
sensor, the conversion to SI units, the block timeline (gaps, duplicates, overlaps, reordering),
sample cleaning (NaN/inf split and dropped, clipping counted) and the streaming extractor. It is
pushed one item at a time, so ``analyze`` (a driver over log files, :mod:`monitor.offline.analyze`) and a
live service feed the same object and get the same frames. Time comes from the data only.
"""

from __future__ import annotations

import dataclasses
import fnmatch
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from features import ExtractorConfig, FeatureFrame, SpectrumSummary, StreamingExtractor
from features.gear import GearBaseline
from ingest import DataQuality, SampleBlock, ScalarSeries
from ingest.timeline import BlockTimeline, all_finite_under, clean_samples

from ..config import GearboxConfig, SensorConfig, to_si

__all__ = ["BlockJoiner", "Pipeline", "PipelineReport", "column_for", "extractor_config"]


def column_for(sensor: SensorConfig) -> str:
    """Name of a slow sensor's column in frames and tables, with its SI unit."""
    suffix = {"temperature": "_c", "speed": "_rad_s", "torque": "_nm"}[sensor.kind]
    return sensor.name + suffix


def extractor_config(config: GearboxConfig, *, constant_speed_rpm: float | None = None) -> ExtractorConfig:
    """The feature extractor set up for `config`'s sensors, analysis windows and indicator groups."""
    accels = tuple(s.name for s in config.sensors_of("accelerometer"))
    slow = [s for s in config.sensors.values() if s.kind not in ("accelerometer", "tach")]
    speed = config.speed_sensor
    torque = config.sensors_of("torque")
    tach = config.tach_sensor
    an = config.analysis
    return ExtractorConfig(
        accel_channels=accels,
        settings=config.feature_settings,
        scalar_channels=tuple(column_for(s) for s in slow),
        speed_channel=column_for(speed) if speed is not None else None,
        constant_speed_rad_s=None if constant_speed_rpm is None else constant_speed_rpm * math.pi / 30.0,
        window_s=an.window_s,
        overlap=an.overlap,
        speed_source=an.speed_source,
        tacholess_range_rpm=an.tacholess_range_rpm,
        tach_channel=tach.name if tach is not None else None,
        tach_pulses_per_rev=tach.pulses_per_rev if tach is not None else 1,
        tach_threshold=tach.threshold if tach is not None and tach.threshold is not None else 2.5,
        torque_channel=column_for(torque[0]) if torque else None,
    )


@dataclass(slots=True)
class PipelineReport:
    """What a pipeline saw besides its frames: the time span, topics no sensor names, sensors that
    sent nothing, columns taken as a sensor."""

    start_ns: int | None = None
    end_ns: int | None = None
    unmapped_topics: dict[str, int] = field(default_factory=dict)
    silent_sensors: list[str] = field(default_factory=list)
    aliases: dict[str, str] = field(default_factory=dict)  # channel -> the sensor it was taken as
    rates_hz: dict[str, float] = field(default_factory=dict)  # sensor -> the sample rate its blocks carry
    input_units: dict[str, str] = field(default_factory=dict)  # sensor -> the unit its values came in

    @property
    def duration_s(self) -> float:
        if self.start_ns is None or self.end_ns is None:
            return 0.0
        return (self.end_ns - self.start_ns) / 1e9


class Pipeline:
    """One gearbox's stream: ``feed(item)`` returns the frames that item completed; ``close()``
    the last ones.

    Parameters
    ----------
    gearbox : GearboxConfig
        Sensors (topic, unit, full scale), analysis windows and indicator groups.
    quality : DataQuality, optional
        Where irregular blocks and samples are counted (a reader's report, so one report holds what
        the reader and the pipeline found); a new one by default.
    constant_speed_rpm : float, optional
        The pinion-side speed to assume when no speed channel is present.
    keep_spectra : bool
        Keep each accelerometer's averaged spectrum (for reports).

    Examples
    --------
    >>> import numpy as np
    >>> from monitor.config import builtin_configs, load_config
    >>> p = Pipeline(load_config(builtin_configs()["scuffing-rig"]))
    >>> p.feed(ScalarSeries("unknown/topic", np.array([0]), np.array([1.0]), ""))
    []
    >>> p.report.unmapped_topics
    {'unknown/topic': 1}
    """

    def __init__(
        self,
        gearbox: GearboxConfig,
        *,
        quality: DataQuality | None = None,
        constant_speed_rpm: float | None = None,
        keep_spectra: bool = True,
        gear_baselines: Mapping[str, Mapping[str, tuple[GearBaseline, ...]]] | None = None,
    ) -> None:
        self.gearbox = gearbox
        self.quality = quality if quality is not None else DataQuality("")
        self.report = PipelineReport()
        self._by_topic = {s.topic: s for s in gearbox.sensors.values()}
        self._by_topic.update({s.can_signal: s for s in gearbox.sensors.values() if s.can_signal})
        # topics given as glob patterns ("*_accel"): one config for a family of files whose variable
        # names differ; a channel takes the first sensor whose pattern it matches
        self._patterns = [(s.topic, s) for s in gearbox.sensors.values() if any(ch in s.topic for ch in "*?[")]
        self._extractor = StreamingExtractor(
            extractor_config(gearbox, constant_speed_rpm=constant_speed_rpm),
            keep_spectra=keep_spectra,
            gear_baselines=gear_baselines,
        )
        # the first window of a multi-accelerometer stream waits for every configured one (a window
        # past it, at most), so the channels start in one frame rather than one row each
        self._extractor.expect(s.name for s in gearbox.sensors_of("accelerometer"))
        self._timeline = BlockTimeline(self.quality)
        self._scales: dict[str, tuple[float, float]] = {}
        self._seen: set[str] = set()
        self._closed = False
        self._counted: dict[str, int] = {}  # the quality counts the last frame was stamped at
        self.shed_samples = 0  # samples a live service shed before they reached the pipeline
        # a live source's own report (dropped CAN frames, damaged records), when it is not `quality`
        self.source_quality: DataQuality | None = None
        self._slow_times: dict[str, list[np.ndarray]] = {}  # recent sample times of each slow sensor
        # a config with [snapshots]: every block that does not continue its channel starts a snapshot
        self._snapshots = gearbox.snapshots is not None

    def _sensor(self, channel: str) -> SensorConfig | None:
        sensor = self._by_topic.get(channel)
        if sensor is None and self._patterns:
            sensor = next((s for pattern, s in self._patterns if fnmatch.fnmatchcase(channel, pattern)), None)
            if sensor is not None:
                self._by_topic[channel] = sensor
                self.report.aliases[channel] = sensor.name
        return sensor

    def map_channels(self, channels: Sequence[str]) -> None:
        """Tell the pipeline a source's channels up front: a source with one channel that no sensor
        names feeds the gearbox's only accelerometer (a one-column array file)."""
        accels = self.gearbox.sensors_of("accelerometer")
        if len(channels) == 1 and len(accels) == 1 and self._sensor(channels[0]) is None:
            self._by_topic[channels[0]] = accels[0]
            self.report.aliases[channels[0]] = accels[0].name

    def feed(self, item: SampleBlock | ScalarSeries) -> list[FeatureFrame]:
        """Take one item of a source; the frames it completed, in time order."""
        if self._closed:
            raise RuntimeError("Pipeline.feed after close()")
        sensor = self._sensor(item.channel)
        rep = self.report
        if sensor is None:
            rep.unmapped_topics[item.channel] = rep.unmapped_topics.get(item.channel, 0) + 1
            return []
        self._seen.add(sensor.name)
        rep.input_units.setdefault(sensor.name, item.unit or sensor.unit)
        si = self._scale(sensor, item.unit)
        if isinstance(item, SampleBlock):
            if not self._feed_block(sensor, item, si):
                return []
            first, last = item.start_ns, item.end_ns
        else:
            if sensor.kind == "tach":
                self.quality.skip(
                    "scalars on a tach's topic",
                    f"{self.quality.path}: topic {item.channel!r} carries scalar values "
                    f"but [sensors.{sensor.name}] is a tach (a pulse waveform in sample blocks)",
                )
                return []
            factor, offset = si
            self._extractor.add_scalars(column_for(sensor), item.time_ns, item.values * factor + offset)
            self._slow_times.setdefault(sensor.name, []).append(np.asarray(item.time_ns, dtype=np.int64))
            first, last = int(item.time_ns[0]), int(item.time_ns[-1])
        rep.start_ns = first if rep.start_ns is None else min(rep.start_ns, first)
        rep.end_ns = last if rep.end_ns is None else max(rep.end_ns, last)
        return self._stamp(list(self._extractor.frames()))

    def _scale(self, sensor: SensorConfig, unit: str) -> tuple[float, float]:
        """(factor, offset) from `unit` to the sensor's SI unit, kept per sensor and unit."""
        key = f"{sensor.name}|{unit}"
        si = self._scales.get(key)
        if si is None:
            si = self._scales[key] = to_si(unit, sensor.unit)
        return si

    def holds(self, item: SampleBlock) -> bool:
        """Whether `item` is an accelerometer's or a tach's block outside a snapshot series and not
        a snapshot's start: what this pipeline takes whole where its samples are clean."""
        sensor = self._sensor(item.channel)
        return sensor is not None and sensor.kind in ("accelerometer", "tach") and not self._snapshots and not item.segment

    def takes_whole(self, item: SampleBlock) -> bool:
        """Whether this pipeline would take `item` as it is and count nothing of its samples: a block
        it :meth:`holds`, every sample finite and under the sensor's full scale. (Where it also
        :meth:`continues` its channel, the timeline passes it on unchanged.)"""
        sensor = self._sensor(item.channel)
        if sensor is None or not self.holds(item) or not len(item.samples):
            return False
        return all_finite_under(item.samples, self._full_scale(sensor, self._scale(sensor, item.unit)[0]))

    def continues(self, item: SampleBlock) -> bool:
        """Whether the timeline would pass `item` on as its channel's continuation (or first block),
        counting nothing."""
        return self._timeline.continues(item)

    @staticmethod
    def _full_scale(sensor: SensorConfig, factor: float) -> float | None:
        """The sensor's range in the log's unit (`factor`: log unit to SI), None without one."""
        if sensor.full_scale is None or not factor:
            return None
        return sensor.full_scale * to_si(sensor.unit, sensor.unit)[0] / factor

    def _stamp(self, frames: list[FeatureFrame]) -> list[FeatureFrame]:
        """Add each frame's data-quality signals to its ``operating`` values (the alarm rules'
        ``quality`` inputs): ``quality.clipped``, ``.gaps``, ``.dropped_frames``, ``.skipped``, ``.shed`` --
        what was counted since the frame before -- and ``quality.<sensor>.silent``, 1 where the
        sensor has no data in the window."""
        q = self.quality
        for f in frames:
            src = self.source_quality
            counts = {
                "clipped": sum(v for k, v in q.skipped_by_reason.items() if k.startswith("clipped")),
                # every hole in what reached the extractor (a gap the timeline or the reader saw, a
                # NaN run cut out) once: they were counted twice, by the timeline and the extractor
                "gaps": sum(self._extractor.gaps.values()),
                "dropped_frames": sum(q.dropped_frames_by_channel.values()),
                "skipped": sum(q.skipped_by_reason.values()),
                "shed": self.shed_samples,
            }
            if src is not None and src is not q:
                counts["dropped_frames"] += sum(src.dropped_frames_by_channel.values())
                counts["skipped"] += sum(src.skipped_by_reason.values())
            for key, count in counts.items():
                f.operating[f"quality.{key}"] = float(count - self._counted.get(key, 0))
            self._counted = counts
            for sensor in self.gearbox.sensors.values():
                if sensor.kind in ("accelerometer", "tach"):
                    silent = sensor.kind == "accelerometer" and sensor.name not in f.channels
                else:
                    silent = not self._slow_sample_in(sensor.name, f.start_ns, f.end_ns)
                f.operating[f"quality.{sensor.name}.silent"] = float(silent)
        return frames

    def _slow_sample_in(self, name: str, start_ns: int, end_ns: int) -> bool:
        kept = self._slow_times.get(name)
        if not kept:
            return False
        t = np.concatenate(kept) if len(kept) > 1 else kept[0]
        t = t[t >= start_ns]  # frames come in time order: older samples are no longer needed
        self._slow_times[name] = [t]
        return bool(np.any(t < end_ns))

    def _feed_block(self, sensor: SensorConfig, item: SampleBlock, si: tuple[float, float]) -> bool:
        if sensor.kind not in ("accelerometer", "tach"):
            self.quality.skip(
                "block on a slow sensor's topic",
                f"{self.quality.path}: topic {item.channel!r} carries sample blocks "
                f"but [sensors.{sensor.name}] is a {sensor.kind}",
            )
            return False
        self.report.rates_hz.setdefault(sensor.name, item.rate_hz)
        if self._snapshots and not item.segment:  # a periodic recording (an MCAP of snapshots): gaps by design
            item = dataclasses.replace(item, segment=True)
        block = self._timeline.accept(item)
        if block is None:
            return False
        factor, offset = si
        for piece in clean_samples(block, self.quality, full_scale=self._full_scale(sensor, factor)):
            x = piece.samples * factor + offset if (factor, offset) != (1.0, 0.0) else piece.samples
            self._extractor.add_samples(sensor.name, piece.start_ns, piece.rate_hz, x, segment=piece.segment)
        return True

    def close(self) -> list[FeatureFrame]:
        """The frames still open (a last, shorter window where the extractor makes one); the
        extractor's gap counts go to ``quality`` and the sensors that sent nothing to ``report``."""
        if self._closed:
            return []
        self._closed = True
        frames = self._stamp(self._extractor.flush())
        q = self.quality
        for ch, n in self._extractor.gaps.items():  # the holes the reader and the timeline did not count already
            seen = sum(q.gaps_by_channel.get(t, 0) for t, s in self._by_topic.items() if s.name == ch and t != ch)
            if n - seen > 0:
                q.gaps_by_channel[ch] = q.gaps_by_channel.get(ch, 0) + n - seen
        self.report.silent_sensors = [name for name in self.gearbox.sensors if name not in self._seen]
        return frames

    def views(self) -> dict[str, Any]:
        """Per accelerometer, the windows the report's diagnosis figures draw (``keep_spectra``)."""
        return self._extractor.views()

    def gear_baselines(self) -> dict[str, dict[str, tuple[GearBaseline, ...]]]:
        """This run as a healthy baseline for others (``analyze --baseline``), per channel and shaft."""
        return self._extractor.gear_baselines()

    @property
    def spectra(self) -> dict[str, SpectrumSummary]:
        """Each accelerometer's averaged spectrum so far (``keep_spectra``)."""
        return self._extractor.spectra


class BlockJoiner:
    """Feeds `pipeline` the items of a source, each channel's run of contiguous blocks joined into
    one of up to `max_samples` (a log's 0.1 s blocks: each cost the pipeline tens of microseconds of
    Python before its samples were touched).

    Held are the blocks of an accelerometer or tach (:meth:`Pipeline.holds`) whose sample period is
    a whole number of nanoseconds, each next one of a channel starting exactly where its run ends.
    Any other item first sends what is held on, then itself; a run reaching `max_samples` sends all.
    What is held goes on joined only where the pipeline would count nothing of it: each run's first
    block continues its channel's timeline and every sample is finite and under full scale
    (:meth:`Pipeline.takes_whole` of the joined block). Otherwise every held block goes on as it came,
    one at a time. So nothing counted moves against a frame: the frames, their quality stamps and the
    quality report are those of feeding each item (tests/test_core.py holds them equal on a stream
    with gaps, NaNs, clipping, overlaps and reordering).
    """

    def __init__(self, pipeline: Pipeline, *, max_samples: int = 20_000) -> None:
        self.pipeline = pipeline
        self.max_samples = max_samples
        self._runs: dict[str, list[SampleBlock]] = {}  # channel -> its held blocks, in order
        self._held: list[SampleBlock] = []  # every held block, in the order they came
        self._samples: dict[str, int] = {}  # channel -> samples held

    def feed(self, item: SampleBlock | ScalarSeries) -> list[FeatureFrame]:
        """The frames that `item` and what it sent on completed."""
        if isinstance(item, SampleBlock) and not item.segment and (1e9 / item.rate_hz).is_integer():
            run = self._runs.get(item.channel)
            if run is None and self.pipeline.holds(item):
                run = self._runs[item.channel] = [item]
            elif run is not None and _joins(run[-1], item):
                run.append(item)
            else:
                run = None
            if run is not None:
                self._held.append(item)
                held = self._samples[item.channel] = self._samples.get(item.channel, 0) + len(item.samples)
                return self.flush() if held >= self.max_samples else []
        frames = self.flush()
        frames.extend(self.pipeline.feed(item))
        return frames

    def flush(self) -> list[FeatureFrame]:
        """Send what is held on (see the class); the frames it completed."""
        runs, held = self._runs, self._held
        if not held:
            return []
        self._runs, self._held, self._samples = {}, [], {}
        p = self.pipeline
        joined = [_joined(run) for run in runs.values()]
        clean = all(p.continues(r[0]) for r in runs.values()) and all(p.takes_whole(b) for b in joined)
        frames: list[FeatureFrame] = []
        for block in joined if clean else held:
            frames.extend(p.feed(block))
        return frames

    def close(self) -> list[FeatureFrame]:
        """What is held, then :meth:`Pipeline.close`."""
        frames = self.flush()
        frames.extend(self.pipeline.close())
        return frames


def _joined(run: list[SampleBlock]) -> SampleBlock:
    """One block of a run's samples, at its first block's time."""
    return run[0] if len(run) == 1 else dataclasses.replace(run[0], samples=np.concatenate([b.samples for b in run]))


def _joins(last: SampleBlock, item: SampleBlock) -> bool:
    """`item` starts exactly where `last` ends, at its rate, unit and sample type."""
    return (
        last.end_ns == item.start_ns
        and last.rate_hz == item.rate_hz
        and last.unit == item.unit
        and last.samples.dtype == item.samples.dtype
    )
