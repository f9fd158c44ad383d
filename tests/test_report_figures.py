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


def test_no_title_runs_past_its_figure(figures):
    # a figure saved without cropping (a layout engine placed it, or tight=False) shows only what
    # lies inside it: "cel_pinion: envelope ... (strongest bearir" was cut there
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    checked = 0
    for name, (fig, tight) in figures.items():
        if tight is True or (tight is None and fig.get_layout_engine() is None):
            continue  # cropped to what it draws (bbox_inches="tight")
        FigureCanvasAgg(fig).draw()
        width = fig.bbox.width
        for ax in fig.axes:
            for title in (ax.title, ax._left_title, ax._right_title):
                if title.get_text():
                    box = title.get_window_extent()
                    assert box.x0 >= -1 and box.x1 <= width + 1, (name, title.get_text(), box.x0, box.x1, width)
                    checked += 1
    assert checked >= 8  # the spectrum's two, the envelope's, the order spectrum's, the TSA's, ...
