"""Where gearwatch keeps what it computes once per user: compiled kernels, the twin's surfaces."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["NUMBA_LOCATORS", "user_cache_dir"]

# numba's NUMBA_CACHE_LOCATOR_CLASSES: gearwatch's kernels cached by module and source, not by install
# path (monitor.core.kernel_cache), then numba's own locators in numba's order, by their names
NUMBA_LOCATORS = ",".join(
    ["monitor.core.kernel_cache.PackageCacheLocator", "UserProvidedCacheLocator", "InTreeCacheLocator",
     "UserWideCacheLocator", "IPythonCacheLocator", "ZipCacheLocator"]
)  # fmt: skip


def user_cache_dir(what: str, override_env: str) -> Path:
    """``$override_env`` where set, else ``$XDG_CACHE_HOME/gearwatch/<what>`` (``~/.cache`` without it)."""
    given = os.environ.get(override_env)
    if given:
        return Path(given)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "gearwatch" / what
