"""Plain arrays from elsewhere — CSV, WAV, MATLAB .mat, NumPy .npy — as sample blocks.

What a file does not say is given by the caller (``gearwatch analyze --rate-hz --unit``, or the
gearbox config's sensor ``rate_hz`` and ``unit``):

* **CSV**: one column per channel, a header row naming them (else ``ch0``, ``ch1``, ...). A column
  named ``time``, ``time_s`` or ``t`` (seconds) gives the rate when none is given, and is checked
  for uniform steps. A CSV that is python-can's CAN log layout goes to the CAN reader instead.
* **WAV**: the rate is in the file; integer PCM is scaled to +-1 full scale, then by ``scale``
  (for example 9.80665 * g at full scale); channels ``ch0``, ``ch1``, ...
* **.mat** (MATLAB v5-v7.2 through scipy): every numeric vector or matrix is a channel (a matrix's
  columns ``name_0``, ``name_1``, ...); a scalar named ``fs``, ``Fs``, ``rate``, ``sample_rate`` or
  ``rate_hz`` gives the rate.
* **.npy**: a vector, or a (samples, channels) matrix; channels ``ch0``, ...

Times start at ``start_ns`` (default 0: the files hold no absolute time). Blocks are ``block_s`` long.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from .blocks import DataQuality, SampleBlock
from .errors import CorruptLogError, IngestError
from .source import Closing

__all__ = ["ARRAY_SUFFIXES", "ArraySource"]

ARRAY_SUFFIXES = (".csv", ".wav", ".mat", ".npy")
TIME_COLUMNS = ("time", "time_s", "t")
RATE_NAMES = ("fs", "Fs", "FS", "rate", "sample_rate", "rate_hz")


def _rate_from_time(path: str, t: np.ndarray) -> float:
    steps = np.diff(t)
    if len(steps) == 0 or not np.all(np.isfinite(steps)) or np.any(steps <= 0):
        raise IngestError(f"{path}: the time column does not increase steadily; give the rate (--rate-hz)")
    step = float(np.median(steps))
    worst = float(np.max(np.abs(steps - step)))
    if worst > 0.01 * step:
        raise IngestError(
            f"{path}: the time column is not uniform (steps {step:g} s, one off by {worst:g} s); resample it or give --rate-hz"
        )
    return 1.0 / float(np.mean(steps))


class ArraySource(Closing):
    """A plain-array recording as :class:`SampleBlock` items, one channel per column or variable.

    Parameters
    ----------
    path : path
        A ``.csv``, ``.wav``, ``.mat`` or ``.npy`` file.
    rate_hz : float, optional
        The sampling rate (overrides what the file says).
    sample_rates_hz : dict, optional
        Rate per channel name (the gearbox config's sensors), used when neither `rate_hz` nor the
        file gives one.
    unit : str
        Unit of the values (after `scale`), for example ``"m/s^2"`` or ``"g"``.
    scale : float
        Factor applied to every value (WAV: to the normalised +-1 full scale).
    start_ns : int
        Time of the first sample.
    default_rate_hz : float, optional
        The rate when nothing else gives one (a config with a single accelerometer: its rate).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        rate_hz: float | None = None,
        sample_rates_hz: dict[str, float] | None = None,
        unit: str = "",
        scale: float = 1.0,
        start_ns: int = 0,
        block_s: float = 1.0,
        default_rate_hz: float | None = None,
    ) -> None:
        self.path = os.fspath(path)
        p = Path(self.path)
        if not p.is_file():
            raise IngestError(f"{self.path}: no such file")
        self.quality = DataQuality(self.path, bytes_total=p.stat().st_size)
        self.unit = unit
        self.start_ns = int(start_ns)
        self.block_s = block_s
        names, data, file_rate = self._load(p)
        self.names = names
        self.data = data  # (samples, channels) float64
        rates: dict[str, float] = {}
        for name in names:
            r = rate_hz or file_rate or (sample_rates_hz or {}).get(name) or default_rate_hz
            if not r or not np.isfinite(r) or r <= 0:
                raise IngestError(
                    f"{self.path}: channel {name!r} has no sampling rate; give --rate-hz "
                    f"(or rate_hz on the sensor whose topic is {name!r})"
                )
            rates[name] = float(r)
        self.rates = rates
        self.data = self.data * scale if scale != 1.0 else self.data
        self.quality.bytes_read = self.quality.bytes_total
        self.quality.records = self.quality.messages = len(self.data)

    @property
    def channels(self) -> list[str]:
        return list(self.names)

    def _load(self, p: Path) -> tuple[list[str], np.ndarray, float | None]:
        suffix = p.suffix.lower()
        try:
            if suffix == ".npy":
                arr = np.load(p, allow_pickle=False)
                return self._matrix(arr, None)
            if suffix == ".wav":
                from scipy.io import wavfile

                rate, arr = wavfile.read(p)
                if np.issubdtype(arr.dtype, np.integer):
                    info = np.iinfo(arr.dtype)
                    arr = (arr.astype(np.float64) - (info.max + 1 + info.min) / 2) / ((info.max - info.min + 1) / 2)
                names, data, _ = self._matrix(arr, None)
                return names, data, float(rate)
            if suffix == ".mat":
                return self._mat(p)
            if suffix == ".csv":
                return self._csv(p)
        except IngestError:
            raise
        except (OSError, ValueError, EOFError, TypeError, NotImplementedError, struct.error) as exc:
            raise CorruptLogError(self.path, None, f"cannot read it as {suffix}: {type(exc).__name__}: {exc}") from None
        raise IngestError(f"{self.path}: not an array file ({', '.join(ARRAY_SUFFIXES)})")

    def _matrix(self, arr: np.ndarray, names: list[str] | None) -> tuple[list[str], np.ndarray, float | None]:
        a = np.asarray(arr)
        if not np.issubdtype(a.dtype, np.number) or a.ndim not in (1, 2) or a.size == 0:
            raise IngestError(
                f"{self.path}: holds a {a.dtype} array of shape {a.shape}; "
                "a numeric vector or (samples, channels) matrix is needed"
            )
        a = a.astype(np.float64).reshape(len(a), -1)
        return names or [f"ch{i}" for i in range(a.shape[1])], a, None

    def _mat(self, p: Path) -> tuple[list[str], np.ndarray, float | None]:
        from scipy.io import loadmat

        content = {k: v for k, v in loadmat(p).items() if not k.startswith("__")}
        rate = None
        cols: list[np.ndarray] = []
        names: list[str] = []
        for key, value in content.items():
            v = np.asarray(value)
            if not np.issubdtype(v.dtype, np.number):
                continue
            if v.size == 1 and key in RATE_NAMES:
                rate = float(v.ravel()[0])
                continue
            if v.ndim == 2 and 1 in v.shape:
                cols.append(v.ravel().astype(np.float64))
                names.append(key)
            elif v.ndim == 2 and v.size > 1:
                m = v if v.shape[0] >= v.shape[1] else v.T
                for j in range(m.shape[1]):
                    cols.append(m[:, j].astype(np.float64))
                    names.append(f"{key}_{j}")
        if not cols:
            raise IngestError(f"{self.path}: no numeric vector or matrix in it (variables {sorted(content)})")
        n = min(len(c) for c in cols)
        if any(len(c) != n for c in cols):
            self.quality.error(f"{self.path}: variables of different lengths; each cut to {n} samples")
        return names, np.stack([c[:n] for c in cols], axis=1), rate

    def _csv(self, p: Path) -> tuple[list[str], np.ndarray, float | None]:
        import pandas as pd

        df = pd.read_csv(p, header=0, sep=None, engine="python") if _has_header(p) else pd.read_csv(p, header=None)
        if df.empty:
            raise IngestError(f"{self.path}: no rows")
        df.columns = [str(c).strip() if isinstance(c, str) else f"ch{c}" for c in df.columns]
        rate = None
        time_col = next((c for c in df.columns if c.lower() in TIME_COLUMNS), None)
        if time_col is not None:
            t = pd.to_numeric(df[time_col], errors="coerce").to_numpy(dtype=np.float64)
            rate = _rate_from_time(self.path, t)
            df = df.drop(columns=[time_col])
        values = df.apply(pd.to_numeric, errors="coerce").to_numpy(dtype=np.float64)
        bad = ~np.isfinite(values)
        if bad.any():
            row = int(np.flatnonzero(bad.any(axis=1))[0]) + 1
            self.quality.error(f"{self.path}: {int(bad.sum())} cell(s) are not numbers (first in row {row})")
        return list(df.columns), values, rate

    def __iter__(self) -> Iterator[SampleBlock]:
        n = len(self.data)
        for j, name in enumerate(self.names):
            rate = self.rates[name]
            step = max(1, round(self.block_s * rate))
            for seq, a in enumerate(range(0, n, step)):
                start = self.start_ns + round(a * 1e9 / rate)
                yield SampleBlock(name, start, rate, self.data[a : a + step, j], seq, self.unit)
            self.quality.messages_by_channel[name] = n


def _has_header(p: Path) -> bool:
    with open(p, encoding="utf-8", errors="replace") as f:
        first = f.readline()
    cells = [c.strip() for c in first.replace(";", ",").split(",")]
    try:
        [float(c) for c in cells if c]
    except ValueError:
        return True
    return False
