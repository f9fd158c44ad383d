"""Many logs at once on Dask: ``analyze LOG... --workers N`` or ``--scheduler tcp://HOST:PORT``.

Each log is one task: :func:`monitor.offline.analyze.analyze_log` on a worker process gives the log's
frames, data quality, spectra and pipeline report, and the client does the rest exactly as the
serial path does (the table in the logs' order, the scuffing rating and the Kalman twin over all
frames in time order, the alarms, the summary and the report), so the outputs are the same files,
bit for bit (tested). The report's figures are drawn on the workers too (:class:`DaskSession`),
those of the indicators while the client runs the twin: on two cores the client's serial part
would otherwise leave one idle for seconds. A log whose task fails -- a file that vanished, a
reader's fault -- is reported with its error and left out; the others finish. A worker lost mid-task has its task run
again elsewhere (Dask's scheduler; ``retries`` covers a task that raised from a lost resource).

``--workers N`` starts a ``dask.distributed.LocalCluster`` of N single-threaded worker processes on
127.0.0.1 (no dashboard); each loads the compiled kernels once from the user's numba cache before
its first log (:func:`_warm`). ``--scheduler`` submits to a running cluster instead, whose workers
must have gearwatch installed and see the logs at the same paths.
"""

from __future__ import annotations

import gc
import logging
import os
import sys
import threading
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

__all__ = ["ClusterError", "DaskSession", "DistributedRun", "StartMethodError", "analyze_distributed"]


class ClusterError(Exception):
    """The Dask cluster could not be started or reached: the command fails (exit 1), saying why."""


class StartMethodError(ClusterError, ValueError):
    """``$GEARWATCH_DASK_START_METHOD`` names no start method: a usage error (exit 2)."""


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

    from ..config import builtin_configs, load_config
    from ..core.pipeline import Pipeline

    cfg = load_config(builtin_configs()["scuffing-rig"])
    accel = cfg.sensors_of("accelerometer")[0]
    p = Pipeline(cfg, constant_speed_rpm=1200.0)
    p.feed(SampleBlock(accel.topic, 0, 20000.0, np.random.default_rng(0).standard_normal(40000), 0, accel.unit))
    p.close()
    return str(os.getpid())


def _warm_figures() -> str:
    """Import matplotlib and draw a first figure (fonts, the Agg canvas) in this worker process, so
    the report's figures later cost only their drawing."""
    from matplotlib.figure import Figure

    from twin.plots import png

    fig = Figure(figsize=(2, 1.5))
    fig.subplots().plot([0.0, 1.0], label="warm")
    png(fig)
    return str(os.getpid())


def _bar(total: int, title: str, *, unit: str = "task") -> Any:
    """A progress bar on stderr over `total` tasks."""
    from tqdm import tqdm

    return tqdm(total=total, unit=unit, desc=title, file=sys.stderr, leave=False)


START_METHOD_VARIABLE = "GEARWATCH_DASK_START_METHOD"


def start_method() -> str:
    """How our LocalCluster starts its worker processes: ``fork`` on Linux, ``spawn`` elsewhere, or
    what ``$GEARWATCH_DASK_START_METHOD`` says (fork, forkserver or spawn).

    Forked workers start with this process's modules imported and its compiled kernels loaded, and
    they end without a second interpreter shutdown: on this 2-core machine the cluster started in
    0.09 s against 1.54 s spawned and closed in 0.02 against 0.41-0.55 s (measured), and the 64-log
    campaign bench went from 26.2 to 23.4 s. Dask's default is spawn because a fork copies a process
    whose other threads may hold locks; here they are Dask's own, waiting, when its event loop forks.
    ``spawn`` is the safe choice where that is in doubt (e.g. after numba's parallel kernels ran
    threads in this process) and the only one off Linux."""
    chosen = os.environ.get(START_METHOD_VARIABLE, "").strip().lower()
    if chosen:
        if chosen not in ("fork", "forkserver", "spawn"):
            raise StartMethodError(f"${START_METHOD_VARIABLE} must be fork, forkserver or spawn (got {chosen!r})")
        return chosen
    return "fork" if sys.platform.startswith("linux") else "spawn"


WORKER_START_S = 120.0  # a nanny's limit for its worker to start (Dask's death_timeout)


def _local_cluster(cls: Any, config: Any, workers: int, env: dict[str, str]) -> Any:
    with config, warnings.catch_warnings():
        # Python >= 3.12 warns of fork() in a process with threads (Dask's event loop forks); the
        # other threads wait on events and hold no lock then (start_method)
        warnings.filterwarnings("ignore", message=r".*fork\(\) may lead to deadlocks", category=DeprecationWarning)
        given = {k: v for k, v in env.items() if v}
        return cls(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None,
                   silence_logs=logging.CRITICAL, env=given, death_timeout=WORKER_START_S)  # fmt: skip


class DaskSession:
    """A Dask cluster held for one ``analyze``: the logs' tasks (:meth:`analyze`), then the report's
    figures (:meth:`submit`) while the client runs the twin, then :meth:`release` once nothing more
    is sent, so the cluster shuts down while the client writes the files.

    With `scheduler` None, a ``LocalCluster`` of `workers` single-threaded processes on 127.0.0.1
    (module docstring); else a client of the running cluster at `scheduler`.
    """

    def __init__(self, *, workers: int | None = None, scheduler: str | None = None) -> None:
        import dask
        from dask.distributed import Client, LocalCluster

        self.cluster: Any = None
        if scheduler is None:
            env = {k: os.environ.get(k, "") for k in ("NUMBA_CACHE_DIR", "NUMBA_CACHE_LOCATOR_CLASSES")}
            method = start_method()
            # Dask's nannies set MALLOC_TRIM_THRESHOLD_ to 64 KiB so workers hand memory back, which
            # makes glibc map and unmap every window's arrays: the same analysis ran 1.8x slower in a
            # spawned worker than in one process (measured). 128 MiB keeps the allocations in the heap;
            # and as setting it switches off glibc's adaptive mmap threshold, that is set too (32 MiB,
            # its ceiling): with the trim threshold alone the tasks still took 24 % more CPU (measured).
            # A forked worker keeps this process's allocator as it is (glibc reads them at start-up).
            # Dask's statistical profiler (a stack sample every 10 ms) is off: nobody sees it here, and
            # it cost 9 % of the tasks' time (measured).
            settings = {"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": 128 << 20,
                        "distributed.nanny.pre-spawn-environ.MALLOC_MMAP_THRESHOLD_": 32 << 20,
                        "distributed.worker.profile.enabled": False,
                        "distributed.worker.multiprocessing-method": method}  # fmt: skip
            if method == "fork":
                # the workers' garbage collector then skips what they inherit (copy-on-write pages stay
                # shared); unfrozen here once they run
                gc.collect()
                gc.freeze()
            try:
                self.cluster = _local_cluster(LocalCluster, dask.config.set(settings), workers or 1, env)
            except Exception as exc:
                if method != "fork":
                    raise
                # a fork from a process whose other threads hold a lock (a host application's) can
                # leave a worker stuck at start: its nanny gives up after WORKER_START_S, and the
                # workers are spawned instead
                print(f"gearwatch: forked Dask workers did not start ({exc}); spawning them", file=sys.stderr)
                settings["distributed.worker.multiprocessing-method"] = "spawn"
                gc.unfreeze()
                self.cluster = _local_cluster(LocalCluster, dask.config.set(settings), workers or 1, env)
            finally:
                gc.unfreeze()
        try:
            self.client = Client(self.cluster if self.cluster is not None else scheduler)
        except OSError as exc:  # dask's connection timeout is an OSError naming the address
            if self.cluster is not None:
                self.cluster.close()
            raise ClusterError(f"no Dask scheduler answers at {scheduler or 'the local cluster'}: {exc}") from exc
        except BaseException:
            if self.cluster is not None:
                self.cluster.close()
            raise
        self.address = str(self.client.scheduler.address) if self.client.scheduler is not None else str(scheduler)
        self._closing: threading.Thread | None = None

    def __enter__(self) -> DaskSession:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def analyze(
        self,
        analyze: Callable[..., Any],
        logs: list[str],
        config: Any,
        options: Any,
        *,
        constant_speed_rpm: float | None = None,
        progress: bool = False,
        retries: int = 2,
        on_done: Callable[[int], None] | None = None,
    ) -> DistributedRun:
        """``analyze(log, config, options=..., constant_speed_rpm=...)`` (:func:`monitor.offline.analyze.analyze_log`)
        of each of `logs`, one task each (module docstring)."""
        from dask.distributed import as_completed

        client = self.client
        workers = list(client.run(_warm))
        futures = {
            client.submit(analyze, log, config, options=options, constant_speed_rpm=constant_speed_rpm,
                          key=f"gearwatch-analyze-{i}", retries=retries, pure=False): i
            for i, log in enumerate(logs)
        }  # fmt: skip
        # each worker imports matplotlib once it has no log left (the tail, where the other still
        # reads its last log), not while the logs wait
        warm = [client.submit(_warm_figures, workers=[w], priority=-1, pure=False) for w in workers]
        results: list[Any] = [None] * len(logs)
        failures: list[str] = []
        bar = _bar(len(logs), f"analyzing on {len(workers)} Dask worker(s)", unit="log") if progress else None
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
        del warm  # not waited for: a worker that had no time for it imports matplotlib with its first figure
        return DistributedRun([r for r in results if r is not None], sorted(failures), len(workers), self.address)

    @property
    def workers(self) -> int:
        """How many workers the cluster has now."""
        return max(1, len(self.client.scheduler_info(n_workers=-1)["workers"]))

    def map(self, fn: Callable[..., Any], calls: list[tuple[Any, ...]], *, progress: str | None = None) -> list[Any]:
        """``[fn(*args) for args in calls]``, one task each, in order; the first failure is raised
        (a study is only whole with all its values). `progress`: a bar's title on stderr."""
        from dask.distributed import as_completed

        futures = [self.client.submit(fn, *args, pure=False, retries=2) for args in calls]
        bar = _bar(len(futures), progress) if progress is not None else None
        try:
            for fut in as_completed(futures):
                fut.result()  # raises the first failure
                if bar is not None:
                    bar.update(1)
        finally:
            if bar is not None:
                bar.close()
        return [fut.result() for fut in futures]

    def submit(self, fn: Callable[..., Any], *args: Any) -> Callable[[], Any]:
        """Run ``fn(*args)`` on the cluster; the returned function waits for its value."""
        return self.client.submit(fn, *args, pure=False).result

    def release(self) -> None:
        """Nothing more will be submitted: shut the client (and our cluster) down in the background."""
        if self._closing is None:
            self._closing = threading.Thread(target=self._shutdown, name="gearwatch-dask-close", daemon=True)
            self._closing.start()

    def close(self) -> None:
        """Shut down (if :meth:`release` has not) and wait until it is done."""
        self.release()
        assert self._closing is not None
        self._closing.join()

    def _shutdown(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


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
    """:meth:`DaskSession.analyze` on a session of its own (closed when the logs are done)."""
    with DaskSession(workers=workers, scheduler=scheduler) as session:
        return session.analyze(analyze, logs, config, options, constant_speed_rpm=constant_speed_rpm, progress=progress,
                               retries=retries, on_done=on_done)  # fmt: skip
