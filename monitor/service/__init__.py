"""``gearwatch serve``: the streaming monitor service.

:mod:`.sources` (what a ``--source`` URI opens), :mod:`.gearbox` (one gearbox's pipeline, twin and
alarm engine on its own thread, committing to the store), :mod:`.mqtt` (the broker fan-out from the
store's outbox), :mod:`.http` (the API, ``/metrics`` and the dashboard), :mod:`.metrics` and
:mod:`.runtime` (the threads, signals and shutdown).
"""
