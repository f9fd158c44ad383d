"""``analyze``: the driver that opens log files, feeds the pipeline core and writes the outputs.

:func:`analyze_log` opens one log through ingest's registry and pushes its items through a
:class:`~monitor.core.pipeline.Pipeline`; :func:`run_analysis` does that for each log and writes the
feature table (Parquet), the JSON summary and the HTML report.
"""

from __future__ import annotations

import dataclasses
import datetime
import functools
import itertools
import json
import math
import os
import shutil
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from features.gear import LOAD_GAP_MIN_NM, LOAD_GAP_REL
from ingest import IngestError, SourceOptions, atomic_write, log_kind, open_log, publish

from ..alarms.life import LIFE_COLUMNS
from ..alarms.rules import life_span_rules
from ..alarms.session import AlarmRun, alarm_run
from ..config import GearboxConfig
from ..core.frames import SCUFFING_COLUMNS, TWIN_COLUMNS, frame_id
from ..core.gearbox import GearboxCore
from ..core.pipeline import BlockJoiner, Pipeline
from ..core.reading import snapshot_window, source_options
from ..core.scuffing import scuffing_summary
from ..core.twin_run import twin_smoothed, twin_summary
from ..report.alarm_charts import alarm_timeline_png
from ..report.html import figure_jobs, life_figure_job, twin_figure_job, write_report
from ..store.backends import open_store
from ..store.errors import StoreError
from ..store.sqlite import AlarmStore
from .summary import LogAnalysis, frames_table, life_summary, summarize

__all__ = [
    "AnalysisOutputs",
    "NothingToAnalyzeError",
    "OverlappingLogsError",
    "analyze_log",
    "run_analysis",
    "source_options",
    "time_order",
]

Progress = Callable[[int, int], None]  # (bytes read, bytes total)


@dataclass(frozen=True, slots=True)
class AnalysisOutputs:
    analyses: list[LogAnalysis]
    table: pd.DataFrame
    summary: dict[str, object]
    parquet: Path
    summary_json: Path
    report: Path | None  # None with run_analysis's report=False
    unreadable: list[str] = field(default_factory=list)  # logs with nothing readable (the others analyzed)
    alarms: AlarmRun | None = None
    csv: Path | None = None  # the feature table as CSV (run_analysis's `csv`)

    @property
    def summary_warnings(self) -> list[str]:
        """What suggests the config does not fit the logs (the summary's ``warnings``)."""
        found = self.summary.get("warnings", [])
        return [str(w) for w in found] if isinstance(found, list) else []


def analyze_log(
    path: str | os.PathLike[str],
    config: GearboxConfig,
    *,
    options: SourceOptions | None = None,
    constant_speed_rpm: float | None = None,
    keep_spectra: bool = True,
    progress: Progress | None = None,
    sink: Callable[[Any], None] | None = None,
    gear_baselines: dict[str, dict[str, Any]] | None = None,
) -> LogAnalysis:
    """Analyze one rig log with `config`.

    The log is read once, in bounded memory; damage in the file ends the read at the damage and is
    recorded in the returned ``quality``: everything before it is analyzed. `options` (default:
    :func:`source_options` of the config) say what the file may not: a CAN log's DBC, an array
    file's rate, unit and scale; a file with one column feeds a config's only accelerometer.
    `sink` gets every item as it is read (``--mcap-out`` copies the raw channels). `gear_baselines`
    (channel -> shaft -> one :class:`features.gear.GearBaseline` per load, from healthy runs) hold NA4*, FM4*
    and the residual's growth to those runs instead of this log's first windows.
    """
    with open_log(path, options if options is not None else source_options(config)) as source:
        config = snapshot_window(config, getattr(source, "window_s", None))
        stated = getattr(source, "speed_rpm", None)  # a speed the file itself states (MATLAB exports)
        channels = getattr(source, "channels", None)  # known up front for array files
        speed = config.speed_sensor
        has_speed = speed is not None and speed.topic in (channels or ())
        if constant_speed_rpm is None and stated is not None and not has_speed:
            constant_speed_rpm = stated
            source.quality.notes.append(f"{source.path}: analyzed at the file's constant speed of {stated:g} rpm")
        pipeline = Pipeline(config, quality=source.quality, constant_speed_rpm=constant_speed_rpm, keep_spectra=keep_spectra,
                            gear_baselines=gear_baselines)  # fmt: skip
        if channels is not None:
            pipeline.map_channels(list(channels))
        frames = []
        q = source.quality
        feed = BlockJoiner(pipeline)  # the same frames as pipeline.feed item by item, in fewer calls
        for step, item in enumerate(source, 1):
            if sink is not None:
                sink(item)
            frames.extend(feed.feed(item))
            if progress is not None and step % 64 == 0:
                progress(q.bytes_read, q.bytes_total)
        frames.extend(feed.close())
        if progress is not None:
            progress(q.bytes_read, q.bytes_total)
    series = source.describe() if hasattr(source, "describe") else None
    return LogAnalysis(source.path, frames, q, pipeline.spectra, pipeline.report, pipeline.gear_baselines(), pipeline.views(),
                       dict(getattr(source, "rate_sources", {})), series)  # fmt: skip


def _progress_bar(path: str, enabled: bool) -> tuple[Any, Callable[[int, int], None] | None]:
    if not enabled:
        return None, None
    from tqdm import tqdm

    try:
        size = os.path.getsize(path)
    except OSError:  # snapshot files named one by one: the reader's bytes_total sets it at the first update
        size = 1
    bar = tqdm(
        total=max(size, 1),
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


class NothingToAnalyzeError(IngestError):
    """No log gave a single analysis window; the message says why for each (exit 1)."""


def _why_no_windows(a: LogAnalysis, config: GearboxConfig) -> str:
    if a.quality.messages == 0:
        first = f" ({a.quality.errors[0]})" if a.quality.errors else ""
        return f"{a.path}: nothing readable in it{first}"
    r = a.report
    if r.unmapped_topics and not a.frames and len(r.silent_sensors) == len(config.sensors):
        topics = ", ".join(sorted(r.unmapped_topics)[:8])
        return f"{a.path}: no topic of it is a sensor of {config.id} (it holds {topics}); check the sensors' topic keys"
    return f"{a.path}: {r.duration_s:.3f} s of data gave no {config.analysis.window_s:g} s analysis window"


def _publish(out: Path, write: Callable[[Path], None]) -> None:
    """Write the outputs into a temporary folder beside `out`, then move them into place, so a failed
    or interrupted run leaves nothing that looks complete (a new folder appears whole)."""
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.partial-", dir=out.parent))
    try:
        write(tmp)
        if not out.exists():
            publish(tmp, out, mode=0o777)
            return
        for f in sorted(tmp.iterdir()):
            os.replace(f, out / f.name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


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
    db: str | os.PathLike[str] | None = None,
    mcap_out: str | os.PathLike[str] | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    baseline_logs: list[str] | None = None,
    csv: bool = False,
    report: bool = True,
) -> AnalysisOutputs:
    """Analyze `logs` with `config`; write ``features.parquet``, ``summary.json``, ``report.html``
    (and with `csv` the feature table as ``features.csv`` too, for spreadsheets; with `report`
    False no report and none of its figures, which are most of a short log's time) into `out_dir`
    (all at the end, through a temporary folder).

    The config's alarm rules are evaluated over the windows of all logs in time order; with `db`
    (a SQLite file, created if missing) they continue from the states and baselines stored there,
    and the events, states, baselines and feature frames are saved to it. With `mcap_out`, the logs'
    raw channels and the results go to that MCAP file as well (:mod:`monitor.publish.mcap`). With
    `workers` or `scheduler` the logs are read on Dask, one task each (:mod:`monitor.offline.distributed`):
    the same outputs; a log whose task failed is reported in ``unreadable`` and left out. With
    `baseline_logs` (healthy runs of the same gearbox), NA4*, FM4*, the residual's growth and the
    gear verdicts of every log are judged against those runs (:func:`gear_baseline`) instead of
    each log's first windows; the summary's ``gear_baseline`` says which was used.

    Raises
    ------
    NothingToAnalyzeError
        When no log gave an analysis window (nothing is written).
    """
    out = Path(out_dir)
    show = sys.stderr.isatty() if progress is None else progress
    options = source_options(config, dbc=dbc, rate_hz=rate_hz, unit=unit, scale=scale)
    if db is not None:  # before the work: a store a running service writes this gearbox into is refused
        early = open_store(db)
        try:
            _refuse_a_served_gearbox(early, config.id)
        finally:
            early.close()
    if config.snapshots is not None:
        logs = snapshot_series(logs, config)
    results = None
    if mcap_out is not None:
        from ..publish.mcap import ResultsMcap

        results = ResultsMcap(mcap_out, {"gearbox": config.id, "logs": ", ".join(os.path.basename(str(x)) for x in logs)})
    failed: list[str] = []
    analyses = None
    session = None
    if workers is not None or scheduler is not None:
        if results is not None:
            raise ValueError("--mcap-out copies the raw channels as the logs are read: it runs without --workers/--scheduler")
        from .distributed import DaskSession

        session = DaskSession(workers=workers, scheduler=scheduler)
    try:
        baselines, baseline_doc = gear_baseline(baseline_logs or [], config, options, constant_speed_rpm, session)
        analyze = functools.partial(analyze_log, gear_baselines=baselines)
        if session is not None:
            run = session.analyze(analyze, logs, config, options, constant_speed_rpm=constant_speed_rpm, progress=show)
            analyses, failed = run.analyses, run.failures
            if not analyses:
                raise NothingToAnalyzeError("nothing to analyze:\n  " + "\n  ".join(failed))
        out_doc = _run(logs, config, out, options, show, constant_speed_rpm, db, results, analyses, failed, session,
                       (analyze, baseline_doc), csv=csv, report=report)  # fmt: skip
    except BaseException:
        if results is not None:
            results.abort()
        raise
    finally:
        if session is not None:
            session.close()
    if results is not None:
        results.close()
    return out_doc


def snapshot_series(logs: list[Any], config: GearboxConfig) -> list[Any]:
    """`logs` with the snapshot files named one by one (a shell glob) gathered into one series
    (:class:`ingest.snapshots.SnapshotFiles`, in the order given); folders and other logs as they
    are. Only with a ``[snapshots]`` layout."""
    import fnmatch

    from ingest.snapshots import SnapshotFiles

    layout = config.snapshots
    if layout is None:
        return logs
    out: list[Any] = []
    run: list[str] = []
    for log in [*logs, None]:
        if (
            log is not None
            and not isinstance(log, SnapshotFiles)
            and Path(log).is_file()
            and fnmatch.fnmatch(Path(log).name, layout.files)
        ):
            run.append(str(log))
            continue
        if run:
            out.append(SnapshotFiles(tuple(run)))
            run = []
        if log is not None:
            out.append(log)
    return out


def gear_baseline(
    logs: list[str], config: GearboxConfig, options: SourceOptions, constant_speed_rpm: float | None, session: Any = None
) -> tuple[dict[str, dict[str, Any]] | None, dict[str, Any]]:
    """The healthy gear baseline of `logs` (``analyze --baseline``): per channel and shaft, the TSA
    records of all of them pooled per load (:meth:`features.gear.GearBaseline.pooled_by_load`), and what the summary
    says of it. (None, {}) without logs.

    Raises
    ------
    NothingToAnalyzeError
        When the baseline logs give no TSA record (no window, no speed, or no ``tsa`` group).
    """
    if not logs:
        return None, {}
    from features.gear import GearBaseline

    analyze = functools.partial(analyze_log, keep_spectra=False)  # the baseline's records only, no figures
    if session is not None:
        run = session.analyze(analyze, logs, config, options, constant_speed_rpm=constant_speed_rpm)
        if run.failures:
            raise NothingToAnalyzeError("a baseline log could not be read:\n  " + "\n  ".join(run.failures))
        found = run.analyses
    else:
        found = [analyze(b, config, options=options, constant_speed_rpm=constant_speed_rpm) for b in logs]
    parts: dict[str, dict[str, list[GearBaseline]]] = {}
    for a in found:
        for ch, shafts in a.gear_baselines.items():
            for shaft, per_load in shafts.items():
                parts.setdefault(ch, {}).setdefault(shaft, []).extend(per_load)
    pooled: dict[str, dict[str, tuple[GearBaseline, ...]]] = {}
    for ch, shafts in parts.items():
        for shaft, bs in shafts.items():
            if p := GearBaseline.pooled_by_load(bs):
                pooled.setdefault(ch, {})[shaft] = p
    if not pooled:
        why = "the tsa group is off" if "tsa" not in config.analysis.features else "no window with a known speed"
        raise NothingToAnalyzeError(f"the baseline logs give no TSA record ({why}): {', '.join(logs)}")
    doc = {
        "source": "baseline logs",
        "logs": [str(x) for x in logs],
        "channels": {ch: {sh: _baseline_loads(per_load) for sh, per_load in shafts.items()} for ch, shafts in pooled.items()},
        "note": f"a window is judged against the baseline at its load ({_SAME_LOAD}); windows at a load no "
                "baseline log ran are not judged (NA4*, FM4* and the residual's growth NaN; FM4 still names a localized fault)",
    }  # fmt: skip
    return pooled, doc


# what one load is, in the summary's words (features.gear.same_load)
_SAME_LOAD = f"within {100 * LOAD_GAP_REL:g} % or {LOAD_GAP_MIN_NM:g} N·m"


def _baseline_loads(per_load: tuple[Any, ...]) -> dict[str, Any]:
    """A shaft's healthy baseline in the summary: its records, and per load the torque and RMS."""
    loads = [{"torque_nm": None if math.isnan(b.torque_nm) else b.torque_nm, "records": b.records,
              "residual_rms_m_s2": b.residual_var**0.5, "difference_rms_m_s2": b.difference_var**0.5}
             for b in per_load]  # fmt: skip
    return {"records": sum(b.records for b in per_load), "loads": loads}


def _own_baseline(config: GearboxConfig) -> dict[str, Any]:
    n = config.analysis.baseline_records
    return {"source": "each log's first windows", "records": n,
            "note": f"NA4*, FM4* and the residual's growth are relative to the first {n} windows of each log at each "
                    f"load ({_SAME_LOAD}); give healthy runs with --baseline to judge against them"}  # fmt: skip


def _draw_here(draw: Callable[..., Any], *args: Any) -> Callable[[], Any]:
    """A figure job of the serial path: drawn when its value is asked for."""
    return lambda: draw(*args)


def _run(
    logs: list[str],
    config: GearboxConfig,
    out: Path,
    options: SourceOptions,
    show: bool,
    constant_speed_rpm: float | None,
    db: str | os.PathLike[str] | None,
    results: Any,
    done: list[LogAnalysis] | None = None,
    failed: list[str] | None = None,
    session: Any = None,
    baseline: tuple[Callable[..., LogAnalysis], dict[str, Any]] = (analyze_log, {}),
    *,
    csv: bool = False,
    report: bool = True,
) -> AnalysisOutputs:
    analyses = list(done) if done is not None else []
    sink = results.item if results is not None else None
    analyze, baseline_doc = baseline
    for log in logs if done is None else []:
        bar, update = _progress_bar(log, show)
        try:
            analyses.append(analyze(log, config, options=options, constant_speed_rpm=constant_speed_rpm, progress=update,
                                    sink=sink))  # fmt: skip
        finally:
            if bar is not None:
                bar.close()
    # one window per snapshot: the config every log was analyzed with (analyze_log) is the rest's too
    config = snapshot_window(config, next((a.series["snapshot_s"] for a in analyses if a.series), None))
    if not any(a.frames for a in analyses):
        raise NothingToAnalyzeError("nothing to analyze:\n  " + "\n  ".join(_why_no_windows(a, config) for a in analyses))
    place_clockless(analyses)
    order = time_order(analyses)
    unreadable = [_why_no_windows(a, config) for a in analyses if a.quality.messages == 0] + list(failed or [])
    table = frames_table(analyses)
    # the figures: those of the indicators now, the twin's and the alarms' once they exist; on
    # --workers they are drawn on the cluster while this process goes on (monitor.offline.distributed)
    draw = session.submit if session is not None else _draw_here
    figures = [(name, draw(fn, *args)) for name, fn, args in figure_jobs(config, analyses, table)] if report else []
    if any(r.learn is not None and math.isfinite(r.learn.share) for r in config.alarms.values()):
        span_s = (int(table["end_ns"].max()) - int(table["start_ns"].min())) / 1e9
        config = dataclasses.replace(config, alarms=life_span_rules(config.alarms, span_s))
    store = open_store(db) if db is not None else None
    try:
        if store is not None:
            _refuse_a_served_gearbox(store, config.id)
        saved = store.engine_state(config.id) if store is not None else None
        core = GearboxCore(config, engine_state=saved, progress=show, keep_trace=True)
        values, alarms, twin_steps = _evaluate(core, analyses, order, table, saved is not None)
        if store is not None:
            store.save(config.id, core.saved_state(), alarms.events, alarms.states)
    except BaseException:
        if store is not None:
            store.close()
        raise
    scuffing = {k: v for k, v in values.items() if k in SCUFFING_COLUMNS}
    table = table.assign(**scuffing) if scuffing else table
    twin = {k: v for k, v in values.items() if k in TWIN_COLUMNS and k not in scuffing}
    table = table.assign(**twin) if twin else table
    life = {k: v for k, v in values.items() if k in LIFE_COLUMNS}
    table = table.assign(**life) if life else table
    if report:
        for name, fn, args in (twin_figure_job(config, table), life_figure_job(config, table)):
            figures.append((name, draw(fn, *args)))
    summary = summarize(config, analyses, table)
    summary["scuffing"] = scuffing_summary(config, table, None if scuffing else core.scuffing_why)
    summary["twin"] = twin_summary(core.twin, twin_steps, values, None if twin else core.twin_why, frames=table)
    summary["gear_baseline"] = baseline_doc or _own_baseline(config)
    if config.life is not None:
        summary["life"] = life_summary(core.life, table)
    try:
        if store is not None:
            store.add_frames(config.id, _frame_rows(table))
            if config.retention.prunes:  # [retention]: the spans before this run's newest frame
                before_frames, before_events = config.retention.cutoffs_ns(int(table["end_ns"].max()))
                store.prune(config.id, frames_before_ns=before_frames, events_before_ns=before_events)
    finally:
        if store is not None:
            store.close()
    summary["alarms"] = alarms.to_dict()
    if report and alarms.states:
        figures.append(("alarm timeline", draw(alarm_timeline_png, alarms, int(table["start_ns"].min()))))
    names = {"features": "features.parquet", "summary": "summary.json"}
    if report:
        names["report"] = "report.html"
    if csv:
        names["csv"] = "features.csv"
    summary["outputs"] = {k: str(out / v) for k, v in names.items()}
    if results is not None:
        results.results(config, table, alarms)
        summary["outputs"] = {**summary["outputs"], "mcap": str(results.path)}  # type: ignore[dict-item]
        summary["mcap_out"] = {"path": str(results.path), "messages_by_topic": dict(sorted(results.counts.items()))}
    summary["unreadable_logs"] = unreadable
    table.attrs = {}

    def write(folder: Path) -> None:
        write_features(folder / names["features"], table, config, analyses)
        if csv:  # the same table, one row per window, "." decimals, UTF-8: what a spreadsheet opens
            table.to_csv(folder / names["csv"], index=False, encoding="utf-8")
        atomic_write(folder / names["summary"], json.dumps(summary, indent=2))
        plots = {name: png for name, png in ((name, got()) for name, got in figures) if png is not None}
        if session is not None:
            session.release()  # the cluster shuts down while the report is written
        if report:
            write_report(folder / names["report"], config, analyses, table, summary, alarms, plots)

    _publish(out, write)
    return AnalysisOutputs(
        analyses,
        table,
        summary,
        out / names["features"],
        out / names["summary"],
        out / names["report"] if report else None,
        unreadable,
        alarms,
        out / names["csv"] if csv else None,
    )


def _refuse_a_served_gearbox(store: AlarmStore, gearbox: str) -> None:
    """A running service writes `gearbox` (its writer lease, :mod:`monitor.store.lease`): an
    analysis into the same store would interleave its engine state with the service's."""
    lease = store.lease(gearbox)
    if lease is not None and lease.live():
        raise StoreError(
            f"gearbox {gearbox!r} in {getattr(store, 'path', 'the store')} is written by a running gearwatch serve "
            f"({lease.describe()}): analyze into another store, or stop the service first"
        )


def _frame_rows(table: pd.DataFrame) -> list[dict[str, Any]]:
    """The feature table's rows for the store, each with its frame id (``log#window``)."""
    rows: list[dict[str, Any]] = [
        {str(k): v for k, v in r.items()} for r in table.drop(columns=[c for c in ("time_s",) if c in table]).to_dict("records")
    ]
    for r in rows:
        r["frame"] = frame_id(str(r.get("log", "")), r["window"])
    return rows


def place_clockless(analyses: list[LogAnalysis]) -> None:
    """Logs whose files hold no absolute time (plain arrays: every file starts at t = 0; a snapshot
    series without a start_utc) follow one another in the command line's order: such a log that
    would overlap the logs before it is moved to start where they end, and says so in its notes.
    Logs with their own clock keep it."""
    end: int | None = None
    for a in analyses:
        if not a.frames:
            continue
        first = a.frames[0].start_ns
        clockless = not a.series["absolute_time"] if a.series is not None else log_kind(a.path) == "arrays"
        if end is not None and first < end and clockless:
            shift = end - first
            a.frames = [dataclasses.replace(f, start_ns=f.start_ns + shift, end_ns=f.end_ns + shift) for f in a.frames]
            a.quality.notes.append(
                f"{a.path}: the file holds no absolute time; its windows are placed after the logs before it on the "
                f"command line, from t = {end / 1e9:.3f} s"
            )
        end = a.frames[-1].end_ns if end is None else max(end, a.frames[-1].end_ns)


class OverlappingLogsError(IngestError):
    """Two logs of one gearbox overlap in time: its windows are one timeline (exit 1, nothing written)."""


def time_order(analyses: list[LogAnalysis]) -> list[int]:
    """The analyses with frames, in the order of their first window (the order the twin and the alarm
    rules take them: one gearbox's logs are one timeline).

    Raises
    ------
    OverlappingLogsError
        When two logs' windows overlap in time: which two, and over what span.
    """
    spans = [(a.frames[0].start_ns, a.frames[-1].end_ns, k) for k, a in enumerate(analyses) if a.frames]
    spans.sort()
    for (s0, e0, k0), (s1, e1, k1) in itertools.pairwise(spans):
        if s1 < e0:
            a, b = analyses[k0].path, analyses[k1].path
            raise OverlappingLogsError(
                f"logs overlap in time: {a} ({_utc(s0)} to {_utc(e0)}) and {b} ({_utc(s1)} to {_utc(e1)}), "
                f"{(e0 - s1) / 1e9:.3f} s in common. One gearbox's logs are analyzed as one timeline, in time order: "
                "analyze overlapping logs in separate runs (plain-array files, which hold no absolute time, are placed "
                "one after another in the command line's order)"
            )
    return [k for _, _, k in spans]


def _utc(t_ns: int) -> str:
    return datetime.datetime.fromtimestamp(t_ns / 1e9, datetime.UTC).isoformat(timespec="milliseconds").replace("+00:00", "Z")


def _evaluate(
    core: GearboxCore, analyses: list[LogAnalysis], order: list[int], table: pd.DataFrame, continued: bool
) -> tuple[dict[str, np.ndarray], AlarmRun, list[tuple[int, np.ndarray, np.ndarray]]]:
    """Each log's frames through the core, in time order: the scuffing and twin values per table row
    (the rows are the logs' frames in `analyses` order), the alarm run and the filter's updates
    (``(row, x, P)``, in time order)."""
    offsets = np.cumsum([0] + [len(a.frames) for a in analyses])
    values: dict[str, np.ndarray] = {}
    events = []
    twin_steps: list[tuple[int, np.ndarray, np.ndarray]] = []
    for k in order:
        a = analyses[k]
        step = core.evaluate(a.frames, os.path.basename(a.path))
        events += step.events
        first = int(offsets[k])
        for name in dict.fromkeys(c for r in step.rows for c in r if c.startswith(("twin.", "life."))):
            column = values.setdefault(name, np.full(len(table), math.nan))
            column[first : first + len(step.rows)] = [r.get(name, math.nan) for r in step.rows]
        twin_steps += [(first + i, x, p) for i, x, p in step.twin_steps]
    if "twin.stiffness_dev_rel" in values:
        values["twin.stiffness_dev_smoothed"] = twin_smoothed(core.twin, twin_steps, table["end_ns"].to_numpy(np.int64))
    return values, alarm_run(core.engine, events, core.columns, len(table), continued, core.trace), twin_steps
