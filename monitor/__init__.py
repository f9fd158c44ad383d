"""gearwatch's composition layer: configs, the analysis pipeline, reports and the command line."""

from .config import ConfigError, ConfigProblem, GearboxConfig, builtin_configs, load_config, resolve_config_path
from .pipeline import LogAnalysis, analyze_log, extractor_config, frames_table, summarize

__all__ = [
    "ConfigError",
    "ConfigProblem",
    "GearboxConfig",
    "LogAnalysis",
    "analyze_log",
    "builtin_configs",
    "extractor_config",
    "frames_table",
    "load_config",
    "resolve_config_path",
    "summarize",
]
