"""Where events, alarm states, frames, the twin's state and the outbox are kept: one store protocol
(:class:`~monitor.store.sqlite.AlarmStore`), SQLite (:mod:`.sqlite`) and PostgreSQL
(:mod:`.postgres`), opened by URL (:mod:`.backends`); operator actions on a store (:mod:`.actions`)."""
