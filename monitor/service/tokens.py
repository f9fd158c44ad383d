"""The service's API token: where ``serve`` and ``gearwatch alarms`` (acting through a running
service) read it. No service imports: the CLI's actions load this alone."""

from __future__ import annotations

import os

__all__ = ["READ_TOKEN_ENV", "TOKEN_ENV", "is_loopback", "token_from"]

TOKEN_ENV = "GEARWATCH_API_TOKEN"
READ_TOKEN_ENV = "GEARWATCH_READ_TOKEN"


def is_loopback(host: str) -> bool:
    """Whether an address to listen on (or a client's) is this machine's loopback.

    >>> [is_loopback(h) for h in ("127.0.0.1", "::1", "localhost", "0.0.0.0", "192.168.1.5")]
    [True, True, True, False, False]
    """
    import ipaddress

    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def token_from(env: str = TOKEN_ENV, path: str | None = None) -> str | None:
    """A token: from the file at `path` (first line), else the environment variable `env`; None:
    none configured (writes off, or reads without one). A token file whose first line is empty is an
    error (ValueError), not the token turned off."""
    if path is not None:
        flag, what = ("--read-token-file", "read token") if env == READ_TOKEN_ENV else ("--token-file", "API token")
        with open(path, encoding="utf-8") as fh:
            text = fh.readline().strip()
        if not text:
            raise ValueError(f"{flag} {path}: its first line is empty (it holds the {what})")
        return text
    return os.environ.get(env) or None
