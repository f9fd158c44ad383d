"""The live dashboard in a real headless Chromium (Debian's chromium and chromedriver, driven by
Selenium): the page loads, its RMS tile updates as frames arrive, and the Acknowledge button
changes the alarm's state in the store, asking for the token once."""

from __future__ import annotations

import os
import sqlite3
import time
from pathlib import Path

import pytest

from tests.conftest import headless_chromium
from tests.service_helpers import SCUFFING_OVERLAY, Serve

# paced live sources (a replay at a speed, a bus, a growing file) shed what a starved worker cannot
# take: these run on their own after the parallel part of the suite (pyproject's serial marker)
pytestmark = pytest.mark.serial

TOKEN = "dash-t0ken"


@pytest.fixture()
def browser():
    with headless_chromium("--window-size=1400,1100") as driver:
        yield driver


def _scuffing_episode(folder, duration_s):
    """The scuffing overlay and a run of `duration_s` at 1200 rpm whose torque steps 20 -> 100 N*m
    at 4 s while the oil ramps 60 -> 110 degC: the S_B rule raises (service_helpers.SCUFFING_OVERLAY)."""
    from monitor.config import builtin_configs, load_config
    from monitor.offline.simulate import Episode, rig_run_spec, simulate_to_log

    overlay = folder / "scuffing-oil.toml"
    overlay.write_text(SCUFFING_OVERLAY)
    cfg = load_config(builtin_configs()["scuffing-rig"], [overlay])
    log = folder / "episode.mcap"
    spec = rig_run_spec(cfg, speed_rpm=1200.0, torque_nm=20.0, oil_temp_c=(60.0, 110.0), duration_s=duration_s)
    simulate_to_log(cfg, spec, log, model="twin", episode=Episode(4.0, duration_s, 100.0))
    return overlay, log


def _poll(fn, timeout_s=60.0, what=""):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        got = fn()
        if got:
            return got
        time.sleep(0.2)
    raise AssertionError(f"timed out waiting for {what}")


def test_dashboard_updates_live_and_acknowledges_an_alarm(browser, tmp_path):
    from selenium.common.exceptions import NoAlertPresentException
    from selenium.webdriver.common.by import By

    overlay, log = _scuffing_episode(tmp_path, 40.0)
    db = tmp_path / "store.sqlite"
    serve = Serve([f"--gearbox=scuffing-rig,{overlay}", f"--source=replay://{log}?speed=2", f"--db={db}"], tmp_path, token=TOKEN)
    try:
        browser.get(serve.base + "/")
        rms = lambda: browser.find_element(By.ID, "rms-value").text  # noqa: E731
        first = _poll(lambda: rms() not in ("", "–") and rms(), 60, "a first RMS value")
        assert float(first) > 0
        # the tile follows the stream: a later frame's RMS (the torque step at 4 s lifts it)
        _poll(lambda: rms() not in (first, "–"), 60, "the RMS to update")
        assert float(rms()) > 0
        assert _poll(lambda: browser.find_element(By.ID, "frames-value").text.split(" ")[0] not in ("", "0"), 10, "frames")
        row = "tr[data-alarm='scuffing']"
        _poll(lambda: browser.find_elements(By.CSS_SELECTOR, f"{row}.unacknowledged"), 60, "the scuffing alarm")
        button = browser.find_element(By.CSS_SELECTOR, f"{row} button.ack")
        assert button.is_enabled()
        button.click()
        prompt = _poll(lambda: _alert(browser, NoAlertPresentException), 10, "the token prompt")
        prompt.send_keys(TOKEN)
        prompt.accept()
        _poll(lambda: browser.find_elements(By.CSS_SELECTOR, f"{row}.acknowledged"), 20, "the acknowledged row")
        con = sqlite3.connect(db)
        assert con.execute("SELECT state FROM alarm_states WHERE alarm = 'scuffing'").fetchone() == ("acknowledged",)
        assert con.execute("SELECT count(*) FROM alarm_events WHERE alarm = 'scuffing' AND kind = 'acknowledge'").fetchone() == (
            1,
        )
        # the token is asked once per session: shelving needs no second prompt
        browser.find_element(By.CSS_SELECTOR, f"{row} button.shelve").click()
        _poll(lambda: browser.find_elements(By.CSS_SELECTOR, f"{row}.shelved"), 20, "the shelved row")
        assert _alert(browser, NoAlertPresentException) is None
        shot = os.environ.get("GEARWATCH_DASHBOARD_SCREENSHOT")  # docs/figures/dashboard.png is made this way
        if shot:
            time.sleep(3)
            Path(shot).parent.mkdir(parents=True, exist_ok=True)
            browser.save_screenshot(shot)
    finally:
        serve.stop()


def _alert(browser, missing):
    try:
        alert = browser.switch_to.alert
        _ = alert.text
        return alert
    except missing:
        return None


def test_after_a_restart_the_dashboard_shows_the_stored_history_limits_events_and_every_action(browser, tmp_path):
    """Issue 34: "the dashboard shows no alarm limits on its charts and only the first accelerometer,
    has no note field, a fixed 1 h shelve, no remove/return buttons; after a restart the charts
    start empty although the store has every frame". A run is analyzed by one service, which stops;
    a second starts on the same store (every frame already evaluated) and the page, opened then,
    draws the stored hour with each rule's limits, lists the stored events, and its note, shelf
    duration and remove/return buttons write what they say into the store."""
    from selenium.common.exceptions import NoAlertPresentException
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import Select

    overlay, log = _scuffing_episode(tmp_path, 20.0)
    db = tmp_path / "store.sqlite"
    args = [f"--gearbox=scuffing-rig,{overlay}", f"--source=replay://{log}?speed=0", f"--db={db}"]
    first = Serve([*args, "--exit-when-done"], tmp_path, token=TOKEN)
    assert first.proc.wait(120) == 0
    stored = sqlite3.connect(db).execute("SELECT count(*) FROM feature_frames").fetchone()[0]
    assert stored == 39
    serve = Serve(args, tmp_path, token=TOKEN)
    try:
        serve.wait_for(lambda: serve.source_ended("scuffing-rig"), what="the replay (all resumed)")
        assert serve.get("/api/gearboxes/scuffing-rig")["frames"] == 0  # nothing new this run
        browser.get(serve.base + "/")
        points = _poll(lambda: browser.execute_script("return (state.trend[state.current] || []).length"), 30, "the trend")
        assert points == stored  # the stored hour, not an empty chart
        rms = browser.find_element(By.ID, "chart-rms")
        # the chart is drawn on the browser's next frame after the trend arrives: polled, as a
        # loaded machine (three serial tests at once) drew it after the first look
        series = _poll(lambda: rms.get_attribute("data-series"), 30, "the RMS chart's series")
        assert series.split("|")[0] == "RMS accel_pinion"
        # the limits of the rules on each chart's input (rms_high's fixed levels; the S_B rule's)
        limits = _poll(lambda: rms.get_attribute("data-limits"), 30, "the RMS chart's limits")
        assert {"rms_high alert high", "rms_high danger high"} <= set(limits.split("|"))
        sb_chart = browser.find_element(By.ID, "chart-sb")
        sb = _poll(lambda: sb_chart.get_attribute("data-limits"), 30, "the S_B chart's limits").split("|")
        assert {"S_B = 1", "scuffing alert low", "scuffing danger low"} <= set(sb)
        history = serve.get("/api/gearboxes/scuffing-rig/history?limit=20000")
        assert len(history) == stored and serve.get("/api/gearboxes/scuffing-rig/limits")
        # the event log, from the store
        events = _poll(lambda: browser.find_elements(By.CSS_SELECTOR, "#event-rows tr"), 30, "the event log")
        assert any(tr.get_attribute("class") == "raise" for tr in events)
        # a shelf of a chosen length with a note
        row = "tr[data-alarm='scuffing']"
        browser.find_element(By.ID, "action-note").send_keys("oil cooler valve stuck, fitter on the way")
        Select(browser.find_element(By.ID, "shelve-duration")).select_by_visible_text("15 min")
        browser.find_element(By.CSS_SELECTOR, f"{row} button.shelve").click()
        prompt = _poll(lambda: _alert(browser, NoAlertPresentException), 10, "the token prompt")
        prompt.send_keys(TOKEN)
        prompt.accept()
        _poll(lambda: browser.find_elements(By.CSS_SELECTOR, f"{row}.shelved"), 20, "the shelved row")
        con = sqlite3.connect(db)
        note = con.execute("SELECT note FROM alarm_events WHERE alarm = 'scuffing' AND kind = 'shelve'").fetchone()[0]
        assert "oil cooler valve stuck, fitter on the way" in note and "(for 900 s)" in note
        _poll(lambda: any("fitter on the way" in tr.text for tr in browser.find_elements(By.CSS_SELECTOR, "#event-rows tr")),
              20, "the shelf in the event log")  # fmt: skip
        browser.find_element(By.CSS_SELECTOR, f"{row} button.shelve").click()  # unshelve
        _poll(lambda: not browser.find_elements(By.CSS_SELECTOR, f"{row}.shelved"), 20, "the unshelved row")
        # remove from service, and return
        service = browser.find_element(By.CSS_SELECTOR, f"{row} button.service")
        assert service.text == "Remove from service"
        service.click()
        _poll(lambda: browser.find_elements(By.CSS_SELECTOR, f"{row}.out_of_service"), 20, "the row out of service")
        assert browser.find_element(By.CSS_SELECTOR, f"{row} button.service").text == "Return to service"
        browser.find_element(By.CSS_SELECTOR, f"{row} button.service").click()
        _poll(lambda: not browser.find_elements(By.CSS_SELECTOR, f"{row}.out_of_service"), 20, "the row back in service")
        kinds = [k for (k,) in con.execute("SELECT kind FROM alarm_events WHERE alarm = 'scuffing' ORDER BY id")]
        assert kinds[-4:] == ["shelve", "unshelve", "remove_from_service", "return_to_service"]
    finally:
        serve.stop()
