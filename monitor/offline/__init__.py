"""What runs over files: ``analyze`` (:mod:`.analyze`, logs through the core into tables, the
summary (:mod:`.summary`), baselines and RTS smoothing), paper b's campaign (:mod:`.campaign`),
Dask (:mod:`.distributed`), ``inspect`` (:mod:`.inspect`) and ``simulate`` (:mod:`.simulate`)."""
