"""The gearbox core: one gearbox's state, fed one log item at a time, out come its frames, twin
estimates, scuffing ratings and alarm events.

:mod:`.gearbox` (:class:`~monitor.core.gearbox.GearboxCore` and its ``Step``), :mod:`.pipeline`
(items to feature frames), :mod:`.frames` (the one module that owns the table names, their units
and the frame id), :mod:`.twin_run` (the twin-model seam and the Kalman twin), :mod:`.scuffing`,
:mod:`.alarm_inputs` (frames to the engine's inputs) and :mod:`.reading` (a gearbox's sensors as
the readers' options). The core knows no files, sockets or wall clock; ``offline`` and ``service``
drive it, and ``store``, ``publish`` and ``report`` are never imported from here.
"""
