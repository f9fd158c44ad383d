"""gearwatch's composition layer: configs, the pipeline core, the offline driver, reports and the CLI.

Names are imported on first use (PEP 562), so ``gearwatch --help`` loads none of the numerical stack.
"""

from __future__ import annotations

import importlib
from typing import Any

_WHERE = {
    "ConfigError": "monitor.config",
    "ConfigProblem": "monitor.config",
    "GearboxConfig": "monitor.config",
    "builtin_configs": "monitor.config",
    "load_config": "monitor.config",
    "resolve_config_path": "monitor.config",
    "Pipeline": "monitor.pipeline",
    "extractor_config": "monitor.pipeline",
    "LogAnalysis": "monitor.summary",
    "frames_table": "monitor.summary",
    "summarize": "monitor.summary",
    "analyze_log": "monitor.offline",
    "run_analysis": "monitor.offline",
    "source_options": "monitor.offline",
}
__all__ = sorted(_WHERE)


def __getattr__(name: str) -> Any:
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'monitor' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)
