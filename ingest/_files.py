"""Publishing a finished temporary file under its final name."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

__all__ = ["atomic_write", "publish"]


def publish(tmp: str | os.PathLike[str], final: str | os.PathLike[str], *, mode: int = 0o666) -> None:
    """Give `tmp` (from ``tempfile.mkstemp`` or ``mkdtemp``, mode 0600 or 0700) the permissions a new
    file (`mode` 0o666) or folder (0o777) gets under the process umask, then rename it to `final`
    atomically."""
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(tmp, mode & ~mask)
    os.replace(tmp, Path(final))


def atomic_write(path: str | os.PathLike[str], data: bytes | str) -> None:
    """Write `data` to `path` through a temporary file beside it and an atomic rename, so a reader
    never sees a half-written file (and a crash leaves the old one)."""
    p = Path(path)
    raw = data.encode("utf-8") if isinstance(data, str) else data
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", dir=p.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(raw)
        publish(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
