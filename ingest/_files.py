"""Publishing a finished temporary file under its final name."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["publish"]


def publish(tmp: str | os.PathLike[str], final: str | os.PathLike[str]) -> None:
    """Give `tmp` (from ``tempfile.mkstemp``, mode 0600) the permissions a new file gets under the
    process umask, then rename it to `final` atomically."""
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(tmp, 0o666 & ~mask)
    os.replace(tmp, Path(final))
