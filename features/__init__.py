"""Gear-diagnostic features: pure functions over arrays and a streaming extractor with the same numbers.

Names are imported on first use (PEP 562): ``features.settings`` (what a window computes) loads
without the compiled kernels, so a config check stays fast.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the names as type checkers and IDEs should see them
    from .errors import FeaturesError
    from .extractor import (
        ExtractorConfig,
        FeatureFrame,
        SpectrumSummary,
        StreamingExtractor,
        extract_features,
        operating_value,
        time_indicators,
    )
    from .mesh import expected_mesh_frequency_hz, mesh_harmonics
    from .settings import BearingSpec, FeatureSettings
    from .spectral import SpectralLine, amplitude_spectrum, hann_window, interpolated_line, power_spectrum
    from .time_domain import crest_factor, kurtosis, peak, rms, standard_deviation

_WHERE = {
    "ExtractorConfig": "extractor",
    "FeatureFrame": "extractor",
    "SpectrumSummary": "extractor",
    "StreamingExtractor": "extractor",
    "extract_features": "extractor",
    "operating_value": "extractor",
    "time_indicators": "extractor",
    "FeaturesError": "errors",
    "expected_mesh_frequency_hz": "mesh",
    "mesh_harmonics": "mesh",
    "SpectralLine": "spectral",
    "amplitude_spectrum": "spectral",
    "hann_window": "spectral",
    "interpolated_line": "spectral",
    "power_spectrum": "spectral",
    "crest_factor": "time_domain",
    "kurtosis": "time_domain",
    "peak": "time_domain",
    "rms": "time_domain",
    "standard_deviation": "time_domain",
    "BearingSpec": "settings",
    "FeatureSettings": "settings",
}
__all__ = [
    "BearingSpec",
    "ExtractorConfig",
    "FeatureFrame",
    "FeatureSettings",
    "FeaturesError",
    "SpectralLine",
    "SpectrumSummary",
    "StreamingExtractor",
    "amplitude_spectrum",
    "crest_factor",
    "expected_mesh_frequency_hz",
    "extract_features",
    "hann_window",
    "interpolated_line",
    "kurtosis",
    "mesh_harmonics",
    "operating_value",
    "peak",
    "power_spectrum",
    "rms",
    "standard_deviation",
    "time_indicators",
]


def __getattr__(name: str) -> Any:
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'features' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"features.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_WHERE})
