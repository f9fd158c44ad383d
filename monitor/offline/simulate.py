"""Writing simulated rig runs as rig logs, with the gearbox config's topics and units."""

from __future__ import annotations

import dataclasses
import itertools
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ingest import McapLogWriter, SampleBlock
from ingest.can_io import load_dbc, write_can_log
from ingest.can_source import COUNTER_SIGNAL, sample_run_layouts
from twin import RigRun, RigRunSpec, simulate_rig_signal
from twin.rig import tach_pulses

from ..config import UNITS, GearboxConfig, SensorConfig
from ..core.frames import is_body_temperature

__all__ = [
    "MODELS",
    "RUN_EPOCH_NS",
    "Episode",
    "outside_envelope",
    "rig_run_spec",
    "simulate_episode",
    "simulate_run",
    "simulate_to_log",
    "write_run",
]

# Simulated runs start at a fixed UTC time (2025-02-13T00:00:00Z, paper b's publication date) so
# the same command always writes the same bytes.
RUN_EPOCH_NS = 1_739_404_800_000_000_000


def _from_si(unit: str, value: np.ndarray) -> np.ndarray:
    _, factor, offset = UNITS[unit]
    return (value - offset) / factor


@dataclass(slots=True)
class _Channel:
    """One sensor's simulated values in its own unit, quantized to the CAN layout's resolution."""

    sensor: SensorConfig
    values: np.ndarray
    time_ns: np.ndarray | None = None  # slow channels; None: high rate from the run's start


def _resolution(db: Any, sensor: SensorConfig) -> float | None:
    """The step of the CAN signal that carries `sensor` (the first sample's for a sample run)."""
    if db is None or not sensor.can_signal:
        return None
    message, _, signal = sensor.can_signal.partition(".")
    m = db.get_message_by_name(message)
    sig = next((g for g in m.signals if g.name == signal), None) if signal else None
    if sig is None:
        sig = next((g for g in m.signals if g.name != COUNTER_SIGNAL), None)
    return float(sig.scale) if sig is not None and not sig.is_float else None


def _channels(run: RigRun, config: GearboxConfig, db: Any, epoch_ns: int) -> list[_Channel]:
    spec = run.spec
    accels = config.sensors_of("accelerometer")
    if not accels:
        raise ValueError(f"{config.path}: no accelerometer sensor to write")
    out = [_Channel(accels[0], _from_si(accels[0].unit, run.accel))]
    for s in config.sensors.values():
        scalar = None
        if s.kind == "temperature":
            scalar = run.scalars["body_temp_c" if is_body_temperature(s) else "oil_temp_c"]
        elif s.kind == "speed":
            t, rpm = run.scalars["speed_rpm"]
            scalar = (t, (rpm * spec.pinion_teeth / spec.gear_teeth if s.shaft == "gear" else rpm) * np.pi / 30.0)
        elif s.kind == "torque":
            t, tq = run.scalars["torque_nm"]
            scalar = (t, tq * spec.gear_teeth / spec.pinion_teeth if s.shaft == "gear" else tq)
        elif s.kind == "tach":
            high_v = 1.0 if s.unit == "1" else 5.0
            out.append(_Channel(s, tach_pulses(spec, shaft=s.shaft or "pinion", pulses_per_rev=s.pulses_per_rev, high_v=high_v)))
        if scalar is not None:
            out.append(_Channel(s, _from_si(s.unit, scalar[1]), epoch_ns + np.round(scalar[0] * 1e9).astype(np.int64)))
    for ch in out:
        step = _resolution(db, ch.sensor)
        if step:  # the sensor's resolution on the rig's CAN layout, for every output format alike
            ch.values = np.round(ch.values / step) * step
    return out


def write_run(
    run: RigRun, config: GearboxConfig, path: str | os.PathLike[str], *, block_s: float = 0.1, start_s: float = 0.0
) -> Path:
    """Write `run` as a rig log at `path`: MCAP with `config`'s topics and units, or a CAN log
    (``.blf``, ``.log`` candump, ``.asc``) in the layout of the config's DBC.

    The first accelerometer gets the signal; a tach sensor gets the shaft's TTL pulses (MCAP only:
    the CAN layout has no tach). Values are quantized to the resolution of the DBC signal each
    sensor maps to, in every format, so an MCAP and a CAN log of one run hold the same numbers.
    The run starts `start_s` after :data:`RUN_EPOCH_NS` (a later run of the rig).
    """
    out = Path(path)
    epoch_ns = RUN_EPOCH_NS + round(start_s * 1e9)
    suffix = out.suffix.lower()
    if suffix not in (".mcap", ".blf", ".log", ".asc"):
        raise ValueError(f"{out}: simulated logs are written as .mcap, .blf, .log (candump) or .asc")
    db = load_dbc(config.dbc) if config.dbc else None
    channels = _channels(run, config, db, epoch_ns)
    if suffix != ".mcap":
        if db is None:
            raise ValueError(f"{config.path}: CAN output needs [gearbox] dbc and can_signal on each sensor")
        return write_can_log(out, _can_messages(run, channels, db, epoch_ns))
    spec = run.spec
    rate = spec.rate_hz
    high = [c for c in channels if c.time_ns is None]
    slow = [c for c in channels if c.time_ns is not None]
    n_block = max(1, round(block_s * rate))
    metadata = {
        "gearbox": config.id,
        "model": run.model,
        "speed_rpm": f"{spec.speed_rpm:g}",
        "torque_nm": f"{spec.torque_nm:g}",
        "oil_temp_c": f"{spec.oil_temp_start_c:g}:{spec.oil_temp_end_c:g}",
        "duration_s": f"{spec.duration_s:g}",
        "seed": str(spec.seed),
    }
    cursor = [0] * len(slow)
    with McapLogWriter(out, metadata=metadata) as w:
        for seq, i in enumerate(range(0, len(high[0].values), n_block)):
            start_ns = epoch_ns + round(i * 1e9 / rate)
            for j, c in enumerate(slow):
                assert c.time_ns is not None
                while cursor[j] < len(c.time_ns) and c.time_ns[cursor[j]] <= start_ns:
                    w.write_scalar(c.sensor.topic, int(c.time_ns[cursor[j]]), float(c.values[cursor[j]]), c.sensor.unit)
                    cursor[j] += 1
            for c in high:
                w.write_block(SampleBlock(c.sensor.topic, start_ns, rate, c.values[i : i + n_block], seq, c.sensor.unit))
        for j, c in enumerate(slow):
            assert c.time_ns is not None
            for k in range(cursor[j], len(c.time_ns)):
                w.write_scalar(c.sensor.topic, int(c.time_ns[k]), float(c.values[k]), c.sensor.unit)
    return out


def _can_messages(run: RigRun, channels: list[_Channel], db: Any, epoch_ns: int) -> list[Any]:
    """The run as python-can messages in time order: sample-run frames for the high-rate channel
    (counter, packed samples; sent when their last sample is taken) and the slow messages at the
    slow channels' times."""
    import can

    epoch_s = epoch_ns / 1e9
    msgs: list[tuple[float, int, Any]] = []
    layouts = {lay.name: lay for lay in sample_run_layouts(db, {}).values()}
    for c in channels:
        if c.time_ns is not None or not c.sensor.can_signal:
            continue
        lay = layouts.get(c.sensor.can_signal)
        if lay is None:
            raise ValueError(f"sensor {c.sensor.name}: {c.sensor.can_signal} is not a sample-run message of the DBC")
        counter = lay.counter
        aligned = counter.byte_order == "little_endian" and counter.start % 8 == 0 and counter.length in (8, 16, 32)
        if lay.packed_dtype is None or not aligned:
            raise ValueError(f"{lay.name}: the simulator writes only byte-aligned little-endian sample-run layouts")
        per = lay.per_frame
        s0 = lay.samples[0]
        info = np.iinfo(np.dtype(lay.packed_dtype))
        raw = np.clip(np.round((c.values - float(s0.offset)) / float(s0.scale)), info.min, info.max)
        frames = len(raw) // per
        if len(raw) % per:
            warnings.warn(
                f"{c.sensor.name}: the last {len(raw) % per} samples make less than one {lay.name} frame of {per} "
                "and are not written",
                stacklevel=3,
            )
        data = np.zeros((frames, int(lay.message.length)), dtype=np.uint8)
        index = np.arange(frames, dtype=np.int64) * per
        cdt = np.dtype(f"<u{counter.length // 8}")
        data[:, counter.start // 8 : counter.start // 8 + cdt.itemsize] = (
            (index % (1 << counter.length)).astype(cdt).view(np.uint8).reshape(frames, cdt.itemsize)
        )
        size = np.dtype(lay.packed_dtype).itemsize
        block = raw[: frames * per].astype(lay.packed_dtype).view(np.uint8).reshape(frames, per * size)
        data[:, lay.packed_offset : lay.packed_offset + per * size] = block
        fid, fd = int(lay.message.frame_id), bool(lay.message.is_fd)
        for k in range(frames):
            t = epoch_s + (index[k] + per) / lay.rate_hz
            frame = can.Message(
                timestamp=t, arbitration_id=fid, is_extended_id=False, is_fd=fd, bitrate_switch=fd, data=data[k].tobytes()
            )
            msgs.append((t, 0, frame))
    by_message: dict[str, list[_Channel]] = {}
    for c in channels:
        if c.time_ns is not None and c.sensor.can_signal:
            by_message.setdefault(c.sensor.can_signal.partition(".")[0], []).append(c)
    for name, chans in by_message.items():
        m = db.get_message_by_name(name)
        times = chans[0].time_ns
        assert times is not None
        for k, t_ns in enumerate(times):
            values: dict[str, float] = {sig.name: 0.0 for sig in m.signals}
            values.update({c.sensor.can_signal.partition(".")[2]: float(c.values[k]) for c in chans if c.sensor.can_signal})
            t = t_ns / 1e9
            data = m.encode(values, scaling=True, strict=False)
            frame = can.Message(timestamp=t, arbitration_id=int(m.frame_id), is_extended_id=False, is_fd=bool(m.is_fd), data=data)
            msgs.append((t, 1, frame))
    msgs.sort(key=lambda x: (x[0], x[1]))
    return [m for _, _, m in msgs]


MODELS = ("twin", "signal")


def rig_run_spec(
    config: GearboxConfig,
    *,
    speed_rpm: float,
    torque_nm: float,
    oil_temp_c: tuple[float, float] = (40.0, 40.0),
    duration_s: float = 30.0,
    seed: int = 0,
) -> RigRunSpec:
    """A rig run of `config`'s pair at one operating point, sampled at its first accelerometer's rate."""
    accels = config.sensors_of("accelerometer")
    geometry = config.twin_parts()[0]  # the rig simulator runs the twin: its sections must be there
    return RigRunSpec(
        pinion_teeth=geometry.pinion_teeth,
        gear_teeth=geometry.gear_teeth,
        speed_rpm=speed_rpm,
        torque_nm=torque_nm,
        oil_temp_start_c=oil_temp_c[0],
        oil_temp_end_c=oil_temp_c[1],
        duration_s=duration_s,
        rate_hz=(accels[0].rate_hz if accels else None) or 20000.0,
        seed=seed,
    )


def simulate_run(config: GearboxConfig, spec: RigRunSpec, *, model: str = "twin") -> RigRun:
    """`spec` simulated by the 8-DOF twin of `config` (thermal stiffness, :mod:`twin.rig_twin`) or
    by the pre-twin signal model calibrated to paper b's rises (``model="signal"``)."""
    if model == "signal":
        return simulate_rig_signal(spec)
    if model != "twin":
        raise ValueError(f"{model=} must be one of {MODELS}")
    from twin.rig_twin import simulate_twin_rig

    drawing, material, _, dynamics = config.twin_parts()
    accels = config.sensors_of("accelerometer")
    return simulate_twin_rig(spec, drawing, dynamics, path=config.thermal, chain=accels[0].chain() if accels else None,
                             expansion_per_k=material.thermal_expansion_per_k)  # fmt: skip


@dataclass(frozen=True, slots=True)
class Episode:
    """A stretch of a run at another torque (a fault or overload episode): ``[start_s, end_s)``."""

    start_s: float
    end_s: float
    torque_nm: float


def _joined(parts: list[RigRun], spec: RigRunSpec) -> RigRun:
    """Runs one after another as one run of `spec` (each part's slow channels shifted to its start)."""
    accel = np.concatenate([p.accel for p in parts])
    scalars: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    offset = 0.0
    for p in parts:
        for name, (t, v) in p.scalars.items():
            old = scalars.get(name, (np.zeros(0), np.zeros(0)))
            scalars[name] = (np.concatenate((old[0], t + offset)), np.concatenate((old[1], v)))
        offset += len(p.accel) / spec.rate_hz
    return RigRun(spec, accel, scalars, parts[0].model)


def simulate_episode(config: GearboxConfig, spec: RigRunSpec, episode: Episode, *, model: str = "twin") -> RigRun:
    """`spec` with the torque at ``episode.torque_nm`` during the episode: three runs of the twin
    (before, during, after), each at its constant torque, joined end to end; the oil temperature
    ramp goes on across them."""
    if not 0 <= episode.start_s < episode.end_s <= spec.duration_s:
        raise ValueError(f"episode {episode.start_s:g}-{episode.end_s:g} s must lie inside the run's 0-{spec.duration_s:g} s")
    edges = [0.0, episode.start_s, episode.end_s, spec.duration_s]
    t0, t1 = spec.oil_temp_start_c, spec.oil_temp_end_c
    parts = []
    for k, (a, b) in enumerate(itertools.pairwise(edges)):
        if b - a <= 0:
            continue
        temps = (t0 + (t1 - t0) * a / spec.duration_s, t0 + (t1 - t0) * b / spec.duration_s)
        torque = episode.torque_nm if k == 1 else spec.torque_nm
        part = dataclasses.replace(
            spec, torque_nm=torque, duration_s=b - a, oil_temp_start_c=temps[0], oil_temp_end_c=temps[1], seed=spec.seed + k
        )
        parts.append(simulate_run(config, part, model=model))
    return _joined(parts, spec)


def simulate_to_log(
    config: GearboxConfig,
    spec: RigRunSpec,
    path: str | os.PathLike[str],
    *,
    model: str = "signal",
    episode: Episode | None = None,
    start_s: float = 0.0,
) -> Path:
    """Simulate `spec` (with :func:`simulate_run`'s `model`, and the torque `episode` if given)
    and write it to `path`."""
    run = simulate_run(config, spec, model=model) if episode is None else simulate_episode(config, spec, episode, model=model)
    return write_run(run, config, path, start_s=start_s)


def outside_envelope(
    config: GearboxConfig, pinion_rpm: float, pinion_torques_nm: list[float], oil_c: tuple[float, float]
) -> list[str]:
    """What of a run lies outside the config's ``[operating]`` ranges (the twin is extrapolated
    there): the pinion speed, each pinion torque (the ranges' torques are on ``torque_shaft``) and
    the oil temperatures.

    >>> from monitor.config import builtin_configs, load_config
    >>> outside_envelope(load_config(builtin_configs()["scuffing-rig"]), 1200.0, [200.0], (40.0, 120.0))[0]
    'pinion torque 200 N·m is outside [operating] torque_range_nm 0-120 N·m on the pinion (the twin is extrapolated there)'
    """
    op = config.operating
    if op is None:
        return []
    ratio = config.geometry.ratio if config.geometry is not None else 1.0
    out = []
    lo, hi = op.speed_range_rpm
    if not lo <= pinion_rpm <= hi:
        out.append(f"pinion speed {pinion_rpm:g} rpm is outside [operating] speed_range_rpm {lo:g}-{hi:g} rpm")
    lo, hi = op.torque_range_nm
    for t in pinion_torques_nm:
        on_shaft = t if op.torque_shaft == "pinion" else t * ratio
        if not lo <= on_shaft <= hi:
            shown = f"{t:g} N·m" if op.torque_shaft == "pinion" else f"{t:g} N·m ({on_shaft:g} N·m on the gear)"
            out.append(f"pinion torque {shown} is outside [operating] torque_range_nm {lo:g}-{hi:g} N·m on the "
                       f"{op.torque_shaft} (the twin is extrapolated there)")  # fmt: skip
    lo, hi = op.oil_temp_range_c
    for t in sorted(set(oil_c)):
        if not lo <= t <= hi:
            out.append(f"oil temperature {t:g} °C is outside [operating] oil_temp_range_c {lo:g}-{hi:g} °C")
    return out
