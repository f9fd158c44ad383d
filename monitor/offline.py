"""``analyze``: the driver that opens log files, feeds the pipeline core and writes the outputs.

:func:`analyze_log` opens one log through ingest's registry and pushes its items through a
:class:`~monitor.pipeline.Pipeline`; :func:`run_analysis` does that for each log and writes the
feature table (Parquet), the JSON summary and the HTML report.
"""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from ingest import SourceOptions, atomic_write, open_log

from .config import GearboxConfig
from .pipeline import Pipeline
from .report import write_report
from .summary import LogAnalysis, frames_table, summarize

__all__ = ["AnalysisOutputs", "analyze_log", "run_analysis", "source_options"]

Progress = Callable[[int, int], None]  # (bytes read, bytes total)


@dataclass(frozen=True, slots=True)
class AnalysisOutputs:
    analyses: list[LogAnalysis]
    table: pd.DataFrame
    summary: dict[str, object]
    parquet: Path
    summary_json: Path
    report: Path


def source_options(
    config: GearboxConfig,
    *,
    dbc: str | os.PathLike[str] | None = None,
    rate_hz: float | None = None,
    unit: str | None = None,
    scale: float = 1.0,
) -> SourceOptions:
    """What a gearbox config (and the command line) tell a reader: the DBC of CAN logs, the sensors'
    sample rates, an array file's rate, unit and scale."""
    accels = config.sensors_of("accelerometer")
    rates = {s.topic: s.rate_hz for s in (*accels, *config.sensors_of("tach")) if s.rate_hz}
    return SourceOptions(
        dbc=dbc or config.dbc,
        rate_hz=rate_hz,
        sample_rates_hz=rates,
        default_rate_hz=accels[0].rate_hz if len(accels) == 1 else None,
        unit=unit or "",
        scale=scale,
    )


def analyze_log(
    path: str | os.PathLike[str],
    config: GearboxConfig,
    *,
    options: SourceOptions | None = None,
    constant_speed_rpm: float | None = None,
    keep_spectra: bool = True,
    progress: Progress | None = None,
) -> LogAnalysis:
    """Analyze one rig log with `config`.

    The log is read once, in bounded memory; damage in the file ends the read at the damage and is
    recorded in the returned ``quality``: everything before it is analyzed. `options` (default:
    :func:`source_options` of the config) say what the file may not: a CAN log's DBC, an array
    file's rate, unit and scale; a file with one column feeds a config's only accelerometer.
    """
    with open_log(path, options if options is not None else source_options(config)) as source:
        pipeline = Pipeline(config, quality=source.quality, constant_speed_rpm=constant_speed_rpm, keep_spectra=keep_spectra)
        channels = getattr(source, "channels", None)
        if channels is not None:
            pipeline.map_channels(list(channels))
        frames = []
        q = source.quality
        for step, item in enumerate(source, 1):
            frames.extend(pipeline.feed(item))
            if progress is not None and step % 64 == 0:
                progress(q.bytes_read, q.bytes_total)
        frames.extend(pipeline.close())
        if progress is not None:
            progress(q.bytes_read, q.bytes_total)
    r = pipeline.report
    return LogAnalysis(
        source.path, frames, q, pipeline.spectra, r.start_ns, r.end_ns, r.unmapped_topics, r.silent_sensors, r.aliases
    )


def _progress_bar(path: str, enabled: bool) -> tuple[Any, Callable[[int, int], None] | None]:
    if not enabled:
        return None, None
    from tqdm import tqdm

    bar = tqdm(
        total=max(os.path.getsize(path), 1),
        unit="B",
        unit_scale=True,
        desc=os.path.basename(path),
        file=sys.stderr,
        leave=False,
    )

    def update(done: int, total: int) -> None:
        bar.total = max(total, 1)
        bar.n = done
        bar.refresh()

    return bar, update


def write_features(path: str | os.PathLike[str], table: Any, config: GearboxConfig, analyses: list[Any]) -> None:
    """The feature table as Parquet, with the data-quality report of every log (and the gearbox id)
    in the file's key-value metadata under ``gearwatch``, so the numbers never travel without it."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    arrow = pa.Table.from_pandas(table, preserve_index=False)
    meta = {"gearbox": config.id, "logs": [{"path": a.path, "quality": a.quality.to_dict()} for a in analyses]}
    merged = {**(arrow.schema.metadata or {}), b"gearwatch": json.dumps(meta).encode()}
    pq.write_table(arrow.replace_schema_metadata(merged), path)


def run_analysis(
    logs: list[str],
    config: GearboxConfig,
    out_dir: str | os.PathLike[str],
    *,
    constant_speed_rpm: float | None = None,
    progress: bool | None = None,
    dbc: str | os.PathLike[str] | None = None,
    rate_hz: float | None = None,
    unit: str | None = None,
    scale: float = 1.0,
) -> AnalysisOutputs:
    """Analyze `logs` with `config`; write ``features.parquet``, ``summary.json``, ``report.html``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    show = sys.stderr.isatty() if progress is None else progress
    options = source_options(config, dbc=dbc, rate_hz=rate_hz, unit=unit, scale=scale)
    analyses = []
    for log in logs:
        bar, update = _progress_bar(log, show)
        try:
            analyses.append(analyze_log(log, config, options=options, constant_speed_rpm=constant_speed_rpm, progress=update))
        finally:
            if bar is not None:
                bar.close()
    table = frames_table(analyses)
    summary = summarize(config, analyses, table)
    parquet = out / "features.parquet"
    summary_json = out / "summary.json"
    report = out / "report.html"
    summary["outputs"] = {"features": str(parquet), "summary": str(summary_json), "report": str(report)}
    tmp = out / ".features.parquet.tmp"
    table.attrs = {}
    write_features(tmp, table, config, analyses)
    os.replace(tmp, parquet)
    atomic_write(summary_json, json.dumps(summary, indent=2))
    write_report(report, config, analyses, table, summary)
    return AnalysisOutputs(analyses, table, summary, parquet, summary_json, report)
