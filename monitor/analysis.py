"""Analyze one or more logs and write the feature table, the JSON summary and the HTML report."""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from .config import GearboxConfig
from .pipeline import LogAnalysis, analyze_log, frames_table, summarize
from .report import atomic_write, write_report

__all__ = ["AnalysisOutputs", "run_analysis"]


@dataclass(frozen=True, slots=True)
class AnalysisOutputs:
    analyses: list[LogAnalysis]
    table: pd.DataFrame
    summary: dict[str, object]
    parquet: Path
    summary_json: Path
    report: Path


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
    analyses = []
    for log in logs:
        bar, update = _progress_bar(log, show)
        try:
            analyses.append(
                analyze_log(
                    log,
                    config,
                    constant_speed_rpm=constant_speed_rpm,
                    progress=update,
                    dbc=dbc,
                    rate_hz=rate_hz,
                    unit=unit,
                    scale=scale,
                )
            )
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
