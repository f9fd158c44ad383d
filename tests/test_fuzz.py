"""Damaged logs: truncations and byte flips of MCAP, BLF and candump inputs raise nothing but
gearwatch's own errors, end in bounded time, and allocate a bounded amount of memory."""

from __future__ import annotations

import time
import tracemalloc

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ingest import IngestError, McapSource
from ingest.can_io import load_dbc, read_can_log
from ingest.can_source import CanSource
from monitor.cli import main

SIM = ["--speed-rpm", "1200", "--torque-nm", "20", "--oil-temp-c", "60", "--duration-s", "0.6"]


@pytest.fixture(scope="module")
def originals(tmp_path_factory):
    d = tmp_path_factory.mktemp("fuzz")
    out = {}
    for suffix in ("mcap", "blf", "log"):
        path = d / f"run.{suffix}"
        assert main(["simulate", "--gearbox", "scuffing-rig", *SIM, "--out", str(path)]) == 0
        out[suffix] = path.read_bytes()
        _read_all(path, suffix)  # imports and compiled kernels loaded before memory is measured
    return out


def _dbc():
    from monitor.config import builtin_configs, load_config

    return load_config(builtin_configs()["scuffing-rig"]).dbc


def _damage(raw: bytes, cut: float, flips: list[tuple[float, int]]) -> bytes:
    b = bytearray(raw[: max(0, round(len(raw) * cut))])
    for where, mask in flips:
        if b:
            b[min(int(where * len(b)), len(b) - 1)] ^= mask
    return bytes(b)


def _read_all(path, suffix: str) -> int:
    """Everything a reader yields for the file (the analysis path)."""
    if suffix == "mcap":
        return sum(1 for _ in McapSource(path))
    read_can_log(path)
    return sum(1 for _ in CanSource(path, _dbc()))


damage = st.tuples(
    st.floats(0.0, 1.0),
    st.lists(st.tuples(st.floats(0.0, 1.0, exclude_max=True), st.integers(1, 255)), max_size=6),
)


@pytest.mark.parametrize("suffix", ["mcap", "blf", "log"])
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(d=damage)
def test_damaged_logs_fail_only_with_our_errors(originals, tmp_path, suffix, d):
    raw = _damage(originals[suffix], *d)
    path = tmp_path / f"damaged.{suffix}"
    path.write_bytes(raw)
    tracemalloc.start()
    t0 = time.perf_counter()
    try:
        _read_all(path, suffix)
    except IngestError:
        pass  # a clean, named refusal
    finally:
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    assert time.perf_counter() - t0 < 10.0  # never hangs
    # never allocates without bound: a small multiple of the file (0.6 s of data is ~30-110 kB)
    assert peak < 40 * len(originals[suffix]) + 8_000_000


def test_load_dbc_of_garbage_is_our_error(tmp_path):
    p = tmp_path / "x.dbc"
    p.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(IngestError, match=r"x\.dbc"):
        load_dbc(p)
