"""One gearbox's core, from log item to alarm event: what ``analyze``, ``serve`` and the bench drive.

A :class:`GearboxCore` holds a gearbox's state -- its :class:`~monitor.core.pipeline.Pipeline`, its
twin (a :class:`~monitor.core.twin_run.TwinModel`, the Kalman twin by default) and the
:class:`~monitor.alarms.AlarmEngine` -- and takes one log item at a time
(:meth:`GearboxCore.feed`, :meth:`GearboxCore.close`) or the frames a pipeline elsewhere made
(:meth:`GearboxCore.evaluate`: ``analyze --workers`` computes the frames on Dask). Each call
returns a :class:`Step`: the frames that item closed, each frame's scuffing rating and twin
estimate, and the alarm events they raised. :meth:`GearboxCore.state_dict` is what a restart
continues from.

The stages run in one fixed order, each on the values of the one before: the scuffing rating
(twin.scuffing, its risk level from S_B alone), the twin's filter (twin.kalman), the alarm inputs
and the engine. ``analyze`` is a loop
over its logs, in time order, plus what only offline has (RTS smoothing, baselines, the report);
``serve`` hands each step to its outputs (the store, MQTT, the dashboard, a recording).

No pandas here: the service imports this module.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..alarms.engine import AlarmEngine
from ..alarms.life import LifeTracker
from .alarm_inputs import inputs_from_rows
from .frames import RISK_LEVEL, ScuffingRatings, TwinEstimates, frame_id, frame_row
from .pipeline import Pipeline
from .scuffing import rate_scuffing
from .twin_run import TwinModel, twin_model

if TYPE_CHECKING:
    from features import FeatureFrame
    from ingest import SampleBlock, ScalarSeries

    from ..alarms.engine import AlarmEvent
    from ..config import GearboxConfig

SHED = "quality.shed"  # the samples a live service shed before the pipeline (Pipeline._stamp)
__all__ = ["GearboxCore", "Step"]


@dataclass(slots=True)
class Step:
    """What one log item (or one batch of frames) closed.

    ``rows`` are the frames as table rows (:func:`monitor.core.frames.frame_row`) with the scuffing
    rating's and the twin's ``twin.*`` values and the frame id (``frame``); ``twin_steps`` the
    filter's updates, ``(row, x, P)`` with ``row`` an index into ``rows``; ``resumed`` the frames left
    out because the engine had evaluated them before a restart. ``ratings``, ``estimates`` and
    ``risk_level`` are the same values typed, one array element per frame (None: not rated, the
    twin did not run)."""

    frames: list[FeatureFrame] = field(default_factory=list)
    rows: list[dict[str, Any]] = field(default_factory=list)
    events: list[AlarmEvent] = field(default_factory=list)
    twin_steps: list[tuple[int, np.ndarray, np.ndarray]] = field(default_factory=list)
    resumed: int = 0
    ratings: ScuffingRatings | None = None
    estimates: TwinEstimates | None = None
    risk_level: np.ndarray | None = None

    def __bool__(self) -> bool:
        return bool(self.rows)


class GearboxCore:
    """A gearbox's state in, one log item at a time; out a :class:`Step` (module docstring).

    Parameters
    ----------
    config : GearboxConfig
    source : str
        The name the frames carry: their ids are ``source#window`` (``analyze``: the log's file name).
    pipeline : Pipeline, optional
        The pipeline items go through (default: one without the report's spectra).
    engine_state, twin_state : dict, optional
        A saved :meth:`state_dict`'s parts to continue from.
    resume_ns : int, optional
        Frames ending at or before this time were evaluated before a restart: they are left out
        (counted in :attr:`Step.resumed`).
    twin : str
        The twin model (:data:`monitor.core.twin_run.TWIN_MODELS`; default ``kalman``, the Kalman twin).
    progress : bool
        Show a progress bar while the twin's response surface is built (once per config).
    keep_trace : bool
        Keep the alarm rules' values and limits over every step (the report's alarm timeline), not
        only the last step's.
    """

    def __init__(
        self,
        config: GearboxConfig,
        *,
        source: str = "",
        pipeline: Pipeline | None = None,
        engine_state: dict[str, Any] | None = None,
        twin_state: dict[str, Any] | None = None,
        resume_ns: int | None = None,
        twin: str = "kalman",
        progress: bool = False,
        keep_trace: bool = False,
    ) -> None:
        self.config = config
        self.source = source
        self.pipeline = pipeline if pipeline is not None else Pipeline(config, keep_spectra=False)
        self.engine = AlarmEngine(config.id, config.alarms, engine_state)
        # the remaining useful life of the [life] section's health indicator (its state saved with the engine's)
        life_state = (engine_state or {}).get("life")
        self.life = LifeTracker(config.life, life_state) if config.life is not None else None
        self.twin: TwinModel = twin_model(twin, config, state=twin_state, progress=progress)
        self.resume_ns = resume_ns
        self._shed_carried = 0.0  # samples shed on frames a resumed run leaves out (_carry_shed)
        self.scuffing_why: str | None = None  # why the last step's frames were not rated (None: they were)
        self.twin_why: str | None = None  # why the twin did not run on the last step's frames
        self.columns: set[str] = set()  # every numeric name the alarm inputs had (missing inputs)
        self.keep_trace = keep_trace
        self.trace: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}
        accels = config.sensors_of("accelerometer")
        self._accel = accels[0].name if accels else ""

    # -- state ------------------------------------------------------------------------------

    def prepare(self) -> str | None:
        """Load (or build) the twin's response surface now rather than with the first frames; why
        the twin cannot run, or None."""
        return self.twin.prepare()

    def state_dict(self) -> dict[str, Any]:
        """What a restart continues from: the engine's state and the filter's (None before it ran)."""
        return {"engine": self.saved_state(), "twin": self.twin.state_dict()}

    def saved_state(self) -> dict[str, Any]:
        """The engine's state with the life tracker's (``life``): what a store keeps per gearbox."""
        state = self.engine.state_dict()
        if self.life is not None:
            state["life"] = self.life.state_dict()
        return state

    def reload(self, config: GearboxConfig) -> None:
        """Use `config`'s alarm rules from now on (states of rules kept by name continue)."""
        saved = self.engine.state_dict()
        saved["rules"] = {k: v for k, v in saved["rules"].items() if k in config.alarms}
        self.engine = AlarmEngine(config.id, config.alarms, saved)
        self.config = config

    # -- items ------------------------------------------------------------------------------

    def feed(self, item: SampleBlock | ScalarSeries) -> Step:
        """One log item through the pipeline; the step of the frames it closed."""
        return self.evaluate(self.pipeline.feed(item))

    def close(self) -> Step:
        """The source has ended: the frames still open, evaluated."""
        return self.evaluate(self.pipeline.close())

    def evaluate(self, frames: list[FeatureFrame], source: str | None = None) -> Step:
        """Frames (in time order) through the scuffing rating, the twin and the alarm engine."""
        if self.resume_ns is not None:
            fresh = [f for f in frames if f.end_ns > self.resume_ns]
            resumed, frames = len(frames) - len(fresh), self._carry_shed(frames, fresh)
        else:
            resumed = 0
        if not frames:
            return Step(resumed=resumed)
        name = self.source if source is None else source
        rows = [frame_row(f, name) for f in frames]
        # the scuffing rating and the twin read the operating point and the first accelerometer: a
        # narrow table of those as arrays (a frame has a few hundred columns)
        a = self._accel + "."
        keys = dict.fromkeys(k for r in rows for k in r if k != "log" and ("." not in k or k.startswith(a)))
        cols = {k: np.array([r.get(k, math.nan) for r in rows]) for k in keys}
        ratings, self.scuffing_why = rate_scuffing(self.config, cols)
        estimates, self.twin_why = self.twin.step(cols)
        risk = None if ratings is None else ratings.risk_level
        # the table's names from here on (monitor.core.frames owns them)
        values = {**(ratings.columns() if ratings else {}), **(estimates.columns() if estimates else {})}
        if risk is not None:
            values[RISK_LEVEL] = risk
        if self.life is not None:
            t = np.array([r["end_ns"] for r in rows], dtype=np.int64)
            health = np.array([r.get(self.life.settings.input, math.nan) for r in rows], dtype=np.float64)
            values.update(self.life.step(t, health))
        for column, array in values.items():
            for r, v in zip(rows, array.tolist(), strict=True):
                r[column] = v
        inputs = inputs_from_rows(self.config, rows)
        self.columns.update(inputs.columns)
        events = self.engine.process(inputs)
        if self.keep_trace:
            self._extend_trace(self.engine.trace)
        for r in rows:
            r["frame"] = frame_id(name, r["window"])
        return Step(frames, rows, events, list(self.twin.steps), resumed, ratings, estimates, risk)

    def _carry_shed(self, frames: list[FeatureFrame], fresh: list[FeatureFrame]) -> list[FeatureFrame]:
        """The samples shed while a restarted service re-reads what it had evaluated land on frames
        it leaves out: their count moves on to the first frame it keeps (the ``quality.shed`` alarm
        input of the run, counted once). The other quality counts of a left-out frame were stored
        with it before the restart, from the same data."""
        kept = {id(f) for f in fresh}
        self._shed_carried += sum(f.operating.get(SHED, 0.0) for f in frames if id(f) not in kept)
        if fresh and self._shed_carried:
            fresh[0].operating[SHED] = fresh[0].operating.get(SHED, 0.0) + self._shed_carried
            self._shed_carried = 0.0
        return fresh

    def _extend_trace(self, trace: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]) -> None:
        for rule, (t, values, limits, levels) in trace.items():
            kept = self.trace.get(rule)
            if kept is None:
                self.trace[rule] = (t, values, limits, levels)
            else:
                self.trace[rule] = (np.concatenate([kept[0], t]), np.concatenate([kept[1], values]),
                                    np.concatenate([kept[2], limits]), np.concatenate([kept[3], levels]))  # fmt: skip
