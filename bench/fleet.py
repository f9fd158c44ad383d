"""Benchmarks of the service and of campaigns: ``serve`` (gearboxes per core, latency) and
``campaign`` (serial against Dask workers)."""

from __future__ import annotations

import math
import statistics
import tempfile
import time
from pathlib import Path

from ._common import _result


def _serve_rig(tmp: Path, seconds: float) -> tuple[object, list[object]]:
    """The scuffing rig with four 20 kHz accelerometers (the simulated pinion signal on each, as a
    rig's four housing positions) plus its temperatures, speed and torque, computing the default
    indicator groups (the issue's "default feature set": the rig's config adds TSA, envelope and
    cepstrum, which none of its alarm rules read), and the items of a run."""
    import dataclasses

    from features.settings import DEFAULT_GROUPS
    from ingest import SampleBlock, open_log
    from monitor.config import builtin_configs, load_config
    from monitor.core.reading import source_options
    from monitor.offline.simulate import rig_run_spec, simulate_to_log

    rig = load_config(builtin_configs()["scuffing-rig"])
    accel = rig.sensors["accel_pinion"]
    extra = {f"accel_{c}": dataclasses.replace(accel, name=f"accel_{c}", topic=f"/rig/accel/{c}", can_signal=None)
             for c in (2, 3, 4)}  # fmt: skip
    analysis = dataclasses.replace(rig.analysis, features=DEFAULT_GROUPS)
    gearbox = dataclasses.replace(rig, sensors={**rig.sensors, **extra}, analysis=analysis)
    path = tmp / "serve-bench.mcap"
    simulate_to_log(rig, rig_run_spec(rig, speed_rpm=1200.0, torque_nm=60.0, oil_temp_c=(40.0, 80.0),
                                      duration_s=seconds), path, model="signal")  # fmt: skip
    items: list[object] = []
    with open_log(path, source_options(rig)) as src:
        for item in src:
            items.append(item)
            if isinstance(item, SampleBlock) and item.channel == accel.topic:
                items += [dataclasses.replace(item, channel=f"/rig/accel/{c}") for c in (2, 3, 4)]
    return gearbox, items


def bench_serve(quick: bool) -> dict[str, object]:
    """``gearwatch serve``'s gearbox worker (pipeline, scuffing rating, Kalman twin, alarm engine, one
    SQLite transaction per frame) on a 4-accelerometer 20 kHz rig: seconds of data per second on one
    core -- the gearboxes one core sustains in real time -- against the same core over the same
    items in one batch (``analyze``'s way: one evaluation, one transaction). Then N gearboxes at real-time pace in one
    process: p50/p99 latency from the arrival of a window's last sample to its committed alarm
    evaluation."""
    from ingest.live import item_time_ns
    from monitor.core.gearbox import GearboxCore
    from monitor.service.gearbox import GearboxWorker
    from monitor.store.backends import open_store

    seconds = 20.0 if quick else 60.0
    with tempfile.TemporaryDirectory() as tmpdir:
        tmp = Path(tmpdir)
        gearbox, items = _serve_rig(tmp, seconds)

        def streaming(db: Path) -> float:
            w = GearboxWorker(gearbox, str(db), "bench", paced=False, queue_items=64)
            t0 = time.perf_counter()
            w.start()
            for item in items:
                w.offer(item)
            w.end()
            while not w.state.source_ended and w.state.error is None:
                time.sleep(0.005)
            elapsed = time.perf_counter() - t0
            w.stop()
            w.wait(30)
            assert w.state.error is None, w.state.error
            return elapsed

        def offline(db: Path) -> float:
            t0 = time.perf_counter()
            core = GearboxCore(gearbox, source="bench")
            frames = []
            for item in items:
                frames += core.pipeline.feed(item)
            frames += core.pipeline.close()
            step = core.evaluate(frames)  # one batch
            with open_store(db) as store:
                store.save(gearbox.id, core.engine.state_dict(), step.events, core.engine.states())
            return time.perf_counter() - t0

        streaming(tmp / "warm.sqlite")  # the surface and the kernels, once
        pairs = [(streaming(tmp / f"s{i}.sqlite"), offline(tmp / f"o{i}.sqlite")) for i in range(3 if quick else 5)]
        t_stream = statistics.median(p[0] for p in pairs)
        t_off = statistics.median(p[1] for p in pairs)
        per_core = seconds / t_stream
        # N gearboxes at real-time pace, one feeder thread for them all, one store
        span = 8.0 if quick else 30.0
        t_first = min(item_time_ns(it) for it in items)
        live = [it for it in items if item_time_ns(it) - t_first <= span * 1e9]
        paced = {n: _paced_gearboxes(gearbox, live, n, t_first, span, tmp / f"live{n}.sqlite") for n in (1, 10, 20)}
    what = (
        f"one gearbox = 4 x 20 kHz accelerometers + 4 slow channels, the default indicator groups "
        f"({', '.join(gearbox.analysis.features)}), twin and {len(gearbox.alarms)} "
        f"alarm rules; {seconds:g} s of data in {t_stream:.2f} s streaming vs {t_off:.2f} s offline (medians of "
        f"{len(pairs)}): {per_core:.1f} gearboxes per core in real time (goal 20). At real-time pace for {span:g} s, "
        "latency from a window's last sample to its committed alarm evaluation (goal p99 250 ms): "
        + "; ".join(f"{n} gearbox{'es' if n > 1 else ''} p50 {r['p50'] * 1e3:.0f} ms, p99 {r['p99'] * 1e3:.0f} ms, shed "
                    f"{r['shed']} samples" for n, r in paced.items())
    )  # fmt: skip
    return _result("serve", "data-s/s", seconds / t_stream, seconds / t_off, what)


def _paced_gearboxes(gearbox: object, items: list[object], n: int, t_first: int, span: float, db: Path) -> dict[str, float]:
    """`n` gearbox workers fed `items` at real-time pace: latency quantiles and shed samples."""
    import dataclasses

    from ingest.live import item_time_ns
    from monitor.service.gearbox import GearboxWorker

    workers = [GearboxWorker(dataclasses.replace(gearbox, id=f"rig-{i:02d}"), str(db), "bench", paced=True,  # type: ignore[type-var]
                             queue_items=256) for i in range(n)]  # fmt: skip
    for w in workers:
        w.start()
    t0 = time.monotonic()
    for it in items:
        wait = (item_time_ns(it) - t_first) / 1e9 - (time.monotonic() - t0)
        if wait > 0:
            time.sleep(wait)
        for w in workers:
            w.offer(it)
    for w in workers:
        w.end()
    deadline = time.monotonic() + 120
    for w in workers:
        while not w.state.source_ended and w.state.error is None and time.monotonic() < deadline:
            time.sleep(0.01)
        w.stop()
        w.wait(30)
    lat = sorted(x for w in workers for x in w.state.latency_s)
    if not lat:
        return {"p50": math.nan, "p99": math.nan, "shed": 0}
    return {"p50": lat[len(lat) // 2], "p99": lat[min(len(lat) - 1, int(0.99 * len(lat)))],
            "shed": sum(w.state.shed_samples for w in workers)}  # fmt: skip


def bench_campaign(quick: bool) -> dict[str, object]:
    """A campaign of simulated rig logs through ``analyze``: serial against ``--workers 2`` (a Dask
    LocalCluster on this machine's two cores), the whole command's work both ways (the client's
    twin, alarms, summary and report included); and the Dask path's overhead per log (one worker
    against serial)."""
    from monitor.config import builtin_configs, load_config
    from monitor.offline.analyze import run_analysis
    from monitor.offline.simulate import rig_run_spec, simulate_to_log

    n_logs, seconds = (8, 20.0) if quick else (64, 60.0)
    rig = load_config(builtin_configs()["scuffing-rig"])
    with tempfile.TemporaryDirectory() as tmpdir:
        tmp = Path(tmpdir)
        logs = []
        for i in range(n_logs):
            path = tmp / f"run-{i:03d}.mcap"
            spec = rig_run_spec(rig, speed_rpm=(800.0, 1200.0)[i % 2], torque_nm=(20.0, 60.0, 100.0)[i % 3],
                                oil_temp_c=(40.0, 80.0), duration_s=seconds, seed=i)  # fmt: skip
            simulate_to_log(rig, spec, path, model="signal", start_s=i * (seconds + 10.0))
            logs.append(str(path))
        run_analysis(logs[:1], rig, tmp / "warm", progress=False)
        t0 = time.perf_counter()
        run_analysis(logs, rig, tmp / "serial", progress=False)
        t_serial = time.perf_counter() - t0
        t0 = time.perf_counter()
        run_analysis(logs, rig, tmp / "dask2", progress=False, workers=2)
        t_dask = time.perf_counter() - t0
        t0 = time.perf_counter()
        run_analysis(logs, rig, tmp / "dask1", progress=False, workers=1)
        t_one = time.perf_counter() - t0
    what = (
        f"{n_logs} simulated {seconds:g} s logs: serial {t_serial:.1f} s, --workers 2 {t_dask:.1f} s (speed-up "
        f"{t_serial / t_dask:.2f}x, goal 1.7x), --workers 1 {t_one:.1f} s: the Dask path's overhead "
        f"{(t_one - t_serial) / n_logs * 1e3:.0f} ms per log (cluster start and numba warm-up included)"
    )
    return _result("campaign", "logs/s", n_logs / t_dask, n_logs / t_serial, what)
