"""Errors raised by the features package."""

from __future__ import annotations

__all__ = ["FeaturesError"]


class FeaturesError(ValueError):
    """Settings or inputs a feature function cannot work with (a rate <= 0, an unknown group, ...)."""
