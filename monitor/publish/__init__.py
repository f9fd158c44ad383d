"""Sinks fed neutral rows (:mod:`.sinks`: the seam, :mod:`.batch`: what they are fed): the broker's
topics and the MQTT fan-out from the store's outbox (:mod:`.mqtt`), MCAP out and ``serve --record``
(:mod:`.mcap`); one module each."""
