"""gearwatch's composition layer: configs, the pipeline core, the offline driver, reports and the CLI.

Names are imported on first use (PEP 562), so ``gearwatch --help`` loads none of the numerical stack.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the names as type checkers and IDEs should see them
    from .config import ConfigError, ConfigProblem, GearboxConfig, builtin_configs, load_config, resolve_config_path
    from .core.pipeline import Pipeline, extractor_config
    from .offline.analyze import analyze_log, run_analysis, source_options
    from .offline.summary import LogAnalysis, frames_table, summarize

_WHERE = {
    "ConfigError": "monitor.config",
    "ConfigProblem": "monitor.config",
    "GearboxConfig": "monitor.config",
    "builtin_configs": "monitor.config",
    "load_config": "monitor.config",
    "resolve_config_path": "monitor.config",
    "Pipeline": "monitor.core.pipeline",
    "extractor_config": "monitor.core.pipeline",
    "LogAnalysis": "monitor.offline.summary",
    "frames_table": "monitor.offline.summary",
    "summarize": "monitor.offline.summary",
    "analyze_log": "monitor.offline.analyze",
    "run_analysis": "monitor.offline.analyze",
    "source_options": "monitor.offline.analyze",
}
__all__ = [
    "ConfigError",
    "ConfigProblem",
    "GearboxConfig",
    "LogAnalysis",
    "Pipeline",
    "analyze_log",
    "builtin_configs",
    "extractor_config",
    "frames_table",
    "load_config",
    "resolve_config_path",
    "run_analysis",
    "source_options",
    "summarize",
]


def __getattr__(name: str) -> Any:
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'monitor' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value
