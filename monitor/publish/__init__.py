"""Sinks fed neutral rows: the MQTT fan-out from the store's outbox (:mod:`.mqtt`) and MCAP out
(:mod:`.mcap`); one module each."""
