"""Where gearwatch keeps what it computes once per user: compiled kernels, the twin's surfaces."""

from __future__ import annotations

from ..config.cache_dirs import user_cache_dir

__all__ = ["NUMBA_LOCATORS", "user_cache_dir"]

# numba's NUMBA_CACHE_LOCATOR_CLASSES: gearwatch's kernels cached by module and source, not by install
# path (monitor.core.kernel_cache), then numba's own locators in numba's order, by their names
NUMBA_LOCATORS = ",".join(
    ["monitor.core.kernel_cache.PackageCacheLocator", "UserProvidedCacheLocator", "InTreeCacheLocator",
     "UserWideCacheLocator", "IPythonCacheLocator", "ZipCacheLocator"]
)  # fmt: skip
