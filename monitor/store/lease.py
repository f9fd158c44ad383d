"""One writer per gearbox: a lease in the store.

A ``serve`` process takes a lease on each of its gearboxes when it starts and renews it while it
runs (:data:`LEASE_TTL_S`, renewed after a random sixth to third of it); a second service of the same gearbox on the
same store -- SQLite or PostgreSQL -- is refused at start with who holds it, and an operator's
action from the CLI (``gearwatch alarms ack``) goes through the holder's HTTP API instead of
writing a state the service would write back over (issue 34: "CLI actions on a running service's
store are undone").

A lease is free when it has expired, when it is released (a clean stop), or when its holder was a
process of this host that no longer runs (a kill -9 and an immediate restart need not wait for
the expiry). Across hosts only the expiry frees it: a host's process table says nothing of
another's. The clocks are wall clocks (UTC nanoseconds): two hosts sharing a PostgreSQL store
need clocks within a fraction of the TTL (NTP keeps them within milliseconds).
"""

from __future__ import annotations

import os
import socket
import time
import uuid
from dataclasses import dataclass

__all__ = ["LEASE_TTL_S", "Lease", "LeaseHeldError", "new_lease"]

LEASE_TTL_S = 15.0
"""How long a lease lasts without renewal (a service renews after a sixth to a third of it)."""


@dataclass(frozen=True, slots=True)
class Lease:
    """Who writes a gearbox: a process (``holder``, unique per run), where it runs and its API."""

    holder: str
    host: str
    pid: int
    url: str
    renewed_ns: int
    expires_ns: int

    def live(self, now_ns: int | None = None) -> bool:
        """Whether the lease still binds others: not expired, and (on this host) its process runs."""
        now = time.time_ns() if now_ns is None else now_ns
        if now >= self.expires_ns:
            return False
        if self.host == socket.gethostname():
            if self.pid == os.getpid():  # this process: live while its holder runs (a restarted container is pid 1 again)
                return self.holder in RUNNING
            return _runs(self.pid)
        return True

    def describe(self, now_ns: int | None = None) -> str:
        now = time.time_ns() if now_ns is None else now_ns
        where = f" at {self.url}" if self.url else " (no HTTP API)"
        return (f"pid {self.pid} on {self.host}{where}, renewed {max(0, now - self.renewed_ns) / 1e9:.1f} s ago, "
                f"expires in {max(0, self.expires_ns - now) / 1e9:.1f} s")  # fmt: skip


class LeaseHeldError(Exception):
    """The gearbox is written by another live process (its :class:`Lease` in ``lease``)."""

    def __init__(self, gearbox: str, lease: Lease, store: str) -> None:
        self.gearbox, self.lease = gearbox, lease
        super().__init__(
            f"gearbox {gearbox!r} in {store} is written by another gearwatch serve ({lease.describe()}): "
            "stop that service first, or act through its HTTP API"
        )


RUNNING: set[str] = set()
"""The holders of this process whose lease is taken and not given up (the store's take_lease and
release_lease keep it): they bind the process's other holders."""


def new_lease(url: str = "", ttl_s: float = LEASE_TTL_S, holder: str | None = None) -> Lease:
    """A lease for this process from now for `ttl_s` (a new holder, or `holder`'s renewal)."""
    now = time.time_ns()
    return Lease(holder or uuid.uuid4().hex, socket.gethostname(), os.getpid(), url, now, now + round(ttl_s * 1e9))


def _runs(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process: it runs
        return True
    return True
