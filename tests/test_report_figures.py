"""The report's figures as a reader meets them (issue 35): each figure of a 12 s scuffing-rig run
is drawn through the report's own jobs and looked at as matplotlib objects. Each assertion failed on
the report before the fixes of c982cb7 (the spectrum and spectrogram stopped near 2 kHz on a 20 kHz
sensor, NA4 was drawn against FM4's fault line, alarm charts had no y unit, two titles were clipped,
the envelope legend's "possible" read as the log's verdict)."""

from __future__ import annotations

import shutil

import pytest

FS_HZ = 20000.0  # the scuffing rig's accelerometer (configs/scuffing-rig.toml)


@pytest.fixture(scope="module")
def figures(short_rig_log, rig_config, tmp_path_factory):
    import monitor.report.alarm_charts as alarm_charts
    import monitor.report.diagnosis as diagnosis
    import monitor.report.html as html
    from monitor.offline.analyze import run_analysis

    # under the demo's log name: the titles that name the log were clipped on it
    folder = tmp_path_factory.mktemp("fig")
    log = folder / "scuffing-rig-1200rpm-20Nm-40to80C.mcap"
    shutil.copy(short_rig_log, log)
    out = run_analysis([str(log)], rig_config, folder / "out", progress=False, report=False)
    drawn: list[tuple[object, bool | None]] = []

    def capture(fig, *, dpi=110, tight=None):
        drawn.append((fig, tight))
        return b"png"

    got = {}
    with pytest.MonkeyPatch.context() as mp:
        for module in (html, diagnosis, alarm_charts):
            mp.setattr(module, "png_bytes", capture)
        jobs = [*html.figure_jobs(rig_config, out.analyses, out.table), html.twin_figure_job(rig_config, out.table)]
        jobs.append(("alarm timeline", alarm_charts.alarm_timeline_png, (out.alarms, int(out.table["start_ns"].min()))))
        for name, draw, args in jobs:
            drawn.clear()
            if draw(*args) is not None:
                got[name] = drawn[-1]
    return got


def _fig(figures, name):
    return figures[name if name == "alarm timeline" else f"accel_pinion-{name}"][0]


def test_the_spectrum_and_the_spectrogram_reach_half_the_sampling_rate(figures):
    spectrum = _fig(figures, "spectrum")
    full = spectrum.axes[0]
    assert full.get_xlim()[1] == pytest.approx(FS_HZ / 2)
    assert "to 10000 Hz (half the sampling rate)" in full.get_title()
    spectrogram = _fig(figures, "spectrogram")
    assert spectrogram.axes[0].get_ylim()[1] >= 0.99 * FS_HZ / 2


def test_na4_has_its_own_panel_without_fm4s_fault_line(figures):
    diag = _fig(figures, "diagnostics")
    panels = {ax: [str(ln.get_label()) for ln in ax.get_lines()] for ax in diag.axes}
    na4 = [labels for labels in panels.values() if any(lb.endswith("NA4") for lb in labels)]
    fm4 = [labels for labels in panels.values() if any(lb.endswith("FM4") for lb in labels)]
    assert len(na4) == 1 and len(fm4) == 1 and na4 != fm4
    assert not any("localized fault" in lb for lb in na4[0])
    assert any("localized fault" in lb for lb in fm4[0])


def test_every_alarm_chart_says_its_unit(figures):
    axes = _fig(figures, "alarm timeline").axes
    assert axes and all(ax.get_ylabel() for ax in axes), [ax.get_title() for ax in axes if not ax.get_ylabel()]


def test_the_envelope_legend_says_its_verdicts_are_one_windows(figures):
    env = _fig(figures, "envelope")
    labels = [t.get_text() for t in env.axes[0].get_legend().get_texts()]
    defects = [lb for lb in labels if "×1–3" in lb]
    assert defects and all(lb.endswith("in this window") for lb in defects), labels
    assert "the log's verdict over all windows: the summary" in env.axes[0].get_title()


def _layout_problems(name, fig):
    """What a figure drawn without cropping shows wrongly: a panel's drawn extent (its titles, axis
    labels, tick labels, legend, text) past the figure's edge, or on another panel's (a twin axis
    shares its panel's place and is let be)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    width, height = fig.bbox.width, fig.bbox.height
    boxes = [(ax, ax.get_tightbbox(renderer)) for ax in fig.axes]
    problems = []
    for ax, box in boxes:
        if box.x0 < -1 or box.y0 < -1 or box.x1 > width + 1 or box.y1 > height + 1:
            problems.append((name, ax.get_title() or ax.get_ylabel(), "past the edge", box.bounds, (width, height)))
    for i, (a, box_a) in enumerate(boxes):
        for b, box_b in boxes[i + 1 :]:
            same_place = a.get_position().bounds == b.get_position().bounds
            overlap_w = min(box_a.x1, box_b.x1) - max(box_a.x0, box_b.x0)
            overlap_h = min(box_a.y1, box_b.y1) - max(box_a.y0, box_b.y0)
            if not same_place and overlap_w > 1 and overlap_h > 1:
                problems.append((name, a.get_title() or a.get_ylabel(), "on", b.get_title() or b.get_ylabel()))
    return problems


def test_nothing_a_figure_draws_lies_past_it_or_on_another_panel(figures):
    # every report figure is drawn once with fixed margins (twin.plots.fixed_layout), not cropped to
    # what it draws: a title, label or legend that does not fit is cut off ("cel_pinion: envelope ...
    # (strongest bearir" was), and a panel's title can sit on the x labels of the panel above
    problems = []
    checked = 0
    for name, (fig, tight) in figures.items():
        assert tight is False, f"{name} is cropped (drawn twice): place it with twin.plots.fixed_layout"
        problems += _layout_problems(name, fig)
        checked += len(fig.axes)
    assert not problems, problems
    assert checked >= 20  # the spectrum's two panels, the diagnostics' four, the twin's four, ...


def test_the_order_map_and_the_life_figure_fit_too(tmp_path, rig_config):
    # the two figures the 12 s run does not draw: a run-up's order map (its colour bar) and the
    # remaining useful life of a [life] config (the shipped pronostia one), from a table built here
    import numpy as np
    import pandas as pd

    import monitor.report.html as html
    from features import SpectrumSummary
    from monitor.config import builtin_configs, load_config

    drawn = []

    def capture(fig, *, dpi=110, tight=None):
        drawn.append((fig, tight))
        return b"png"

    n, bins = 12, 200
    freq = np.linspace(0.0, 10000.0, bins + 1)  # the spectrogram's bins are freq[1:]
    spectrogram = [-60.0 + 40.0 * np.exp(-(((freq[1:] - 16 * (10 + k)) / 30.0) ** 2)) for k in range(n)]
    sp = SpectrumSummary(freq_hz=freq, sum_amplitude=np.ones(bins + 1), count=n, spectrogram_db=spectrogram,
                         spectrogram_t_ns=[k * 500_000_000 for k in range(n)])  # fmt: skip
    speed = pd.DataFrame({"speed_rad_s": 2 * np.pi * (10.0 + np.arange(n))})
    life_config = load_config(builtin_configs()["pronostia"])
    t = np.arange(n) * 600.0
    life = life_config.life
    table = pd.DataFrame({"time_s": t, "end_ns": (t * 1e9).astype(np.int64), life.input: np.linspace(1.0, 30.0, n),
                          "life.health": np.linspace(1.0, 28.0, n), "life.onset": (np.arange(n) >= 4).astype(float),
                          "life.rul_h": np.linspace(2.0, 0.1, n), "life.rul_low_h": np.linspace(1.0, 0.05, n),
                          "life.rul_high_h": np.linspace(4.0, 0.2, n)})  # fmt: skip
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(html, "png_bytes", capture)
        assert html._order_map_plot(rig_config, sp, speed, "accel_pinion") is not None
        assert html._life_plot(life_config, table) is not None
    assert len(drawn) == 2 and all(tight is False for _, tight in drawn)
    problems = _layout_problems("order map", drawn[0][0]) + _layout_problems("life", drawn[1][0])
    assert not problems, problems
