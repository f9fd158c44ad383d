"""The service's API token: where ``serve`` and ``gearwatch alarms`` (acting through a running
service) read it. No service imports: the CLI's actions load this alone."""

from __future__ import annotations

import os

__all__ = ["TOKEN_ENV", "token_from"]

TOKEN_ENV = "GEARWATCH_API_TOKEN"


def token_from(env: str = TOKEN_ENV, path: str | None = None) -> str | None:
    """The API token: from the file at `path` (first line), else the environment; None: writes off.
    A token file whose first line is empty is an error (ValueError), not writes turned off."""
    if path is not None:
        with open(path, encoding="utf-8") as fh:
            text = fh.readline().strip()
        if not text:
            raise ValueError(f"--token-file {path}: its first line is empty (it holds the API token)")
        return text
    return os.environ.get(env) or None
