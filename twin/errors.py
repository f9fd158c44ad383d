"""Errors raised by the twin package."""

from __future__ import annotations

__all__ = ["TwinError"]


class TwinError(ValueError):
    """A model asked for something it cannot give: a parameter it does not have, a speed, torque or
    duration outside what the model is defined for."""
