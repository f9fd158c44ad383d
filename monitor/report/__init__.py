"""The HTML report (:mod:`.html`), its diagnosis sections (:mod:`.diagnosis`) and the alarm charts
(:mod:`.alarm_charts`); a leaf of the offline driver."""
