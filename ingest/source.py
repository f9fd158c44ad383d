"""What every reader is: an iterable of blocks and series with a data-quality report, and a
context manager."""

from __future__ import annotations

from collections.abc import Iterator
from types import TracebackType
from typing import Any, Protocol, TypeVar

from .blocks import DataQuality, SampleBlock, ScalarSeries

__all__ = ["Closing", "Source"]

_S = TypeVar("_S", bound="Closing")


class Source(Protocol):
    """What every reader offers: iteration over blocks and series, and a data-quality report."""

    path: str
    quality: DataQuality

    def __iter__(self) -> Iterator[SampleBlock | ScalarSeries]: ...

    def __enter__(self) -> Any: ...

    def __exit__(self, *exc: object) -> None: ...


class Closing:
    """Mixin that makes a reader a context manager: leaving the ``with`` block calls ``close()``,
    which releases what the reader holds (the default holds nothing between iterations)."""

    def __enter__(self: _S) -> _S:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        self.close()

    def close(self) -> None:
        """Release the reader's resources (files are opened per iteration, so nothing by default)."""
