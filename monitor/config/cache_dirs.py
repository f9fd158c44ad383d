"""Where gearwatch keeps what it computes once per user (compiled kernels, the twin's surfaces, the
names of the CAN databases the configs map): one rule for every room, config's own checks included."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["user_cache_dir"]


def user_cache_dir(what: str, override_env: str) -> Path:
    """``$override_env`` where set, else ``$XDG_CACHE_HOME/gearwatch/<what>`` (``~/.cache`` without it)."""
    given = os.environ.get(override_env)
    if given:
        return Path(given)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "gearwatch" / what
