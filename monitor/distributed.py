"""Many logs at once on Dask: ``analyze LOG... --workers N`` or ``--scheduler tcp://HOST:PORT``.

Each log is one task: :func:`monitor.offline.analyze_log` on a worker process gives the log's
frames, data quality, spectra and pipeline report, and the client does the rest exactly as the
serial path does (the table in the logs' order, the scuffing rating and the Kalman twin over all
frames in time order, the alarms, the summary and the report), so the outputs are the same files,
bit for bit (tested). A log whose task fails -- a file that vanished, a reader's fault -- is
reported with its error and left out; the others finish. A worker lost mid-task has its task run
again elsewhere (Dask's scheduler; ``retries`` covers a task that raised from a lost resource).

``--workers N`` starts a ``dask.distributed.LocalCluster`` of N single-threaded worker processes on
127.0.0.1 (no dashboard); each loads the compiled kernels once from the user's numba cache before
its first log (:func:`_warm`). ``--scheduler`` submits to a running cluster instead, whose workers
must have gearwatch installed and see the logs at the same paths.
"""

from __future__ import annotations

import logging
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

__all__ = ["DistributedRun", "analyze_distributed"]


@dataclass(frozen=True)
class DistributedRun:
    """The analyses of the logs that finished (in the logs' order) and why the others did not."""

    analyses: list[Any]
    failures: list[str]
    workers: int
    scheduler: str


def _warm() -> str:
    """Load (or compile, once, into the user's cache) the feature kernels in this worker process."""
    import numpy as np

    from ingest import SampleBlock

    from .config import builtin_configs, load_config
    from .pipeline import Pipeline

    cfg = load_config(builtin_configs()["scuffing-rig"])
    accel = cfg.sensors_of("accelerometer")[0]
    p = Pipeline(cfg, constant_speed_rpm=1200.0)
    p.feed(SampleBlock(accel.topic, 0, 20000.0, np.random.default_rng(0).standard_normal(40000), 0, accel.unit))
    p.close()
    return str(os.getpid())


def analyze_distributed(
    analyze: Callable[..., Any],
    logs: list[str],
    config: Any,
    options: Any,
    *,
    constant_speed_rpm: float | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = False,
    retries: int = 2,
    on_done: Callable[[int], None] | None = None,
) -> DistributedRun:
    """``analyze(log, config, options=..., constant_speed_rpm=...)`` (:func:`monitor.offline.analyze_log`)
    of each of `logs`, one task each on Dask (module docstring)."""
    import dask
    from dask.distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler is None:
        env = {"NUMBA_CACHE_DIR": os.environ.get("NUMBA_CACHE_DIR", "")}
        # Dask's nannies set MALLOC_TRIM_THRESHOLD_ to 64 KiB so workers hand memory back, which
        # makes glibc map and unmap every window's arrays: the same analysis ran 1.8x slower in a
        # worker than in one process (measured). 128 MiB keeps the allocations in the heap; and as
        # setting it switches off glibc's adaptive mmap threshold, that is set too (32 MiB, its
        # ceiling): with the trim threshold alone the tasks still took 24 % more CPU (measured).
        # Dask's statistical profiler (a stack sample every 10 ms) is off: nobody sees it here, and
        # it cost 9 % of the tasks' time (measured).
        with dask.config.set({"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": 128 << 20,
                              "distributed.nanny.pre-spawn-environ.MALLOC_MMAP_THRESHOLD_": 32 << 20,
                              "distributed.worker.profile.enabled": False}):  # fmt: skip
            cluster = LocalCluster(n_workers=workers or 1, threads_per_worker=1, processes=True, host="127.0.0.1",
                                   dashboard_address=None, silence_logs=logging.CRITICAL,
                                   env={k: v for k, v in env.items() if v})  # fmt: skip
    client = Client(cluster if cluster is not None else scheduler)
    try:
        client.run(_warm)
        n_workers = len(client.scheduler_info(n_workers=-1)["workers"])
        futures = {
            client.submit(analyze, log, config, options=options, constant_speed_rpm=constant_speed_rpm,
                          key=f"gearwatch-analyze-{i}", retries=retries, pure=False): i
            for i, log in enumerate(logs)
        }  # fmt: skip
        results: list[Any] = [None] * len(logs)
        failures: list[str] = []
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=len(logs), unit="log", desc=f"analyzing on {n_workers} Dask worker(s)", file=sys.stderr, leave=False)
        for fut in as_completed(list(futures)):
            i = futures[fut]
            try:
                results[i] = fut.result()
            except Exception as exc:  # one log's failure is reported; the others go on
                failures.append(f"{logs[i]}: {type(exc).__name__}: {exc}")
            if bar is not None:
                bar.update(1)
            if on_done is not None:
                on_done(i)
        if bar is not None:
            bar.close()
        address = str(client.scheduler.address) if client.scheduler is not None else str(scheduler)
        return DistributedRun([r for r in results if r is not None], sorted(failures), n_workers, address)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
