"""Writing simulated rig runs as rig logs, with the gearbox config's topics and units."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ingest import McapLogWriter, SampleBlock
from twin import RigRun, RigRunSpec, simulate_rig_signal
from twin.rig import tach_pulses

from .config import UNITS, GearboxConfig

__all__ = ["RUN_EPOCH_NS", "simulate_to_log", "write_run"]

# Simulated runs start at a fixed UTC time (2025-02-13T00:00:00Z, paper b's publication date) so
# the same command always writes the same bytes.
RUN_EPOCH_NS = 1_739_404_800_000_000_000


def _from_si(unit: str, value: np.ndarray) -> np.ndarray:
    _, factor, offset = UNITS[unit]
    return (value - offset) / factor


def write_run(run: RigRun, config: GearboxConfig, path: str | os.PathLike[str], *, block_s: float = 0.1) -> Path:
    """Write `run` to an MCAP log at `path` using `config`'s sensor topics and units (the first
    accelerometer gets the signal; a tach sensor gets the shaft's TTL pulses)."""
    out = Path(path)
    if out.suffix.lower() != ".mcap":
        raise ValueError(f"{out}: only .mcap output is supported so far")
    accels = config.sensors_of("accelerometer")
    if not accels:
        raise ValueError(f"{config.path}: no accelerometer sensor to write")
    accel = accels[0]
    spec = run.spec
    rate = spec.rate_hz
    slow: list[tuple[str, str, np.ndarray, np.ndarray]] = []  # topic, unit, time_ns, values
    for s in config.sensors.values():
        if s.kind == "temperature":
            key = "body_temp_c" if "body" in s.name else "oil_temp_c"
            t, v = run.scalars[key]
            slow.append((s.topic, s.unit, RUN_EPOCH_NS + np.round(t * 1e9).astype(np.int64), _from_si(s.unit, v)))
        elif s.kind == "speed":
            t, rpm = run.scalars["speed_rpm"]
            if s.shaft == "gear":
                rpm = rpm * spec.pinion_teeth / spec.gear_teeth
            slow.append(
                (
                    s.topic,
                    s.unit,
                    RUN_EPOCH_NS + np.round(t * 1e9).astype(np.int64),
                    _from_si(s.unit, rpm * np.pi / 30.0),
                )
            )
        elif s.kind == "torque":
            t, tq = run.scalars["torque_nm"]
            if s.shaft == "gear":
                tq = tq * spec.gear_teeth / spec.pinion_teeth
            slow.append((s.topic, s.unit, RUN_EPOCH_NS + np.round(t * 1e9).astype(np.int64), _from_si(s.unit, tq)))
    accel_unit_values = _from_si(accel.unit, run.accel)
    high = [(accel.topic, accel.unit, accel_unit_values)]
    for s in config.sensors_of("tach"):
        high_v = 1.0 if s.unit == "1" else 5.0
        pulses = tach_pulses(spec, shaft=s.shaft or "pinion", pulses_per_rev=s.pulses_per_rev, high_v=high_v)
        high.append((s.topic, s.unit, pulses))
    n_block = max(1, round(block_s * rate))
    metadata = {
        "gearbox": config.id,
        "model": "twin.rig signal model",
        "speed_rpm": f"{spec.speed_rpm:g}",
        "torque_nm": f"{spec.torque_nm:g}",
        "oil_temp_c": f"{spec.oil_temp_start_c:g}:{spec.oil_temp_end_c:g}",
        "duration_s": f"{spec.duration_s:g}",
        "seed": str(spec.seed),
    }
    cursor = [0] * len(slow)
    with McapLogWriter(out, metadata=metadata) as w:
        for seq, i in enumerate(range(0, len(accel_unit_values), n_block)):
            start_ns = RUN_EPOCH_NS + round(i * 1e9 / rate)
            for j, (topic, unit, t_ns, values) in enumerate(slow):
                while cursor[j] < len(t_ns) and t_ns[cursor[j]] <= start_ns:
                    w.write_scalar(topic, int(t_ns[cursor[j]]), float(values[cursor[j]]), unit)
                    cursor[j] += 1
            for topic, unit, values in high:
                w.write_block(SampleBlock(topic, start_ns, rate, values[i : i + n_block], seq, unit))
        for j, (topic, unit, t_ns, values) in enumerate(slow):
            for k in range(cursor[j], len(t_ns)):
                w.write_scalar(topic, int(t_ns[k]), float(values[k]), unit)
    return out


def simulate_to_log(config: GearboxConfig, spec: RigRunSpec, path: str | os.PathLike[str]) -> Path:
    """Simulate `spec` with the rig signal model and write it to `path`."""
    return write_run(simulate_rig_signal(spec), config, path)
