"""What the benchmarks share: the median timing and the result record."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable


def _median_time(fn: Callable[[], object], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _result(name: str, unit: str, ours: float, baseline: float, what: str) -> dict[str, object]:
    return {"name": name, "unit": unit, "ours": ours, "baseline": baseline, "ratio": ours / baseline, "what": what}
