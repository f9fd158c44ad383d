"""The HTML report in a real headless Chromium (Debian's chromium and chromedriver, driven by
Selenium): a campaign of two 8 s array logs of a 16/27-tooth pair at 1200 rpm -- a healthy run and
one with a damaged pinion tooth and an outer-race defect (the simulated faults of
tests/test_gear_diagnosis.py and tests/test_bearing.py) -- analyzed against the healthy run as
baseline. The page must open on the executive summary naming both faults, carry the trend across
the two logs, the diagnosis figures with captions in words, every image decoded, and no JSON dump.

The report screenshots in docs/figures (report-summary.png, report-envelope.png,
report-order-spectrum.png, report-tsa-residual.png) are made by this test with
``GEARWATCH_REPORT_SCREENSHOTS=docs/figures``; without it, the test takes them again and checks that
they render (not blank) and match the ones in docs in width and, within 15 %, in height.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import headless_chromium
from tests.test_bearing import BEARING_TOML, _frequencies, _impulses
from tests.test_gear_diagnosis import FS, GEAR_RIG, _healthy, _tooth_impacts

DOCS = Path(__file__).resolve().parent.parent / "docs" / "figures"
SHOTS = ("summary", "envelope", "order-spectrum", "tsa-residual")

# the gear rig of tests/test_gear_diagnosis.py with the input bearing of tests/test_bearing.py
RIG = (
    GEAR_RIG.replace('["time", "mesh", "sidebands", "tsa"]', '["time", "mesh", "sidebands", "severity", "tsa", "envelope"]')
    + BEARING_TOML
)
assert '"envelope"' in RIG, "GEAR_RIG's feature list changed: update RIG"


@pytest.fixture()
def browser():
    with headless_chromium("--window-size=1280,1000", "--hide-scrollbars", "--force-device-scale-factor=1") as driver:
        yield driver


def _campaign(tmp_path):
    """Two logs and the report of their analysis against the healthy one."""
    from monitor.cli import main

    n = int(8 * FS)
    rng = np.random.default_rng(21)
    healthy = _healthy(rng, n)
    impacts = _tooth_impacts(rng, n)
    race = _impulses(rng, n, _frequencies(20.0)["bpfo"])  # an outer-race defect's impulse train
    damaged = _healthy(rng, n) + impacts * (10 ** (-10 / 20) / np.sqrt(np.mean(impacts**2)))
    damaged += race * (10 ** (-6 / 20) / np.sqrt(np.mean(race**2)))
    np.save(tmp_path / "run1-healthy.npy", healthy.astype(np.float32))
    np.save(tmp_path / "run2-damaged.npy", damaged.astype(np.float32))
    (tmp_path / "rig.toml").write_text(RIG)
    out = tmp_path / "out"
    logs = [str(tmp_path / "run1-healthy.npy"), str(tmp_path / "run2-damaged.npy")]
    args = ["analyze", *logs, "--gearbox", str(tmp_path / "rig.toml"), "--speed-rpm", "1200", "--out", str(out),
            "--baseline", logs[0]]  # fmt: skip
    assert main(args) == 0
    return out / "report.html"


def _png_size(png: bytes) -> tuple[int, int, float]:
    from PIL import Image

    img = Image.open(io.BytesIO(png)).convert("L")
    a = np.asarray(img, dtype=float)
    return img.width, img.height, float(a.std())


def test_the_report_tells_the_story_in_a_browser(tmp_path, browser):
    from selenium.webdriver.common.by import By

    report = _campaign(tmp_path)
    browser.get(report.as_uri())
    headings = [h.text for h in browser.find_elements(By.TAG_NAME, "h2")]
    assert headings[0] == "Summary" and "Trend across the logs" in headings[:3], headings
    summary = browser.find_element(By.ID, "summary").text
    assert "pinion shaft: localized tooth fault" in summary, summary
    assert "outer race (BPFO): likely" in summary, summary
    assert "Gear baseline: the healthy runs run1-healthy.npy" in summary
    trend_rows = browser.find_elements(By.CSS_SELECTOR, "#trend tr")
    assert [r.find_elements(By.TAG_NAME, "td")[0].text for r in trend_rows[1:]] == ["run1-healthy.npy", "run2-damaged.npy"]
    # every image decoded, captions in words (no figure slugs), the JSON a download and not a dump
    sizes = browser.execute_script("return [...document.images].map(i => [i.alt, i.naturalWidth, i.naturalHeight])")
    assert sizes and all(w > 100 and h > 100 for _, w, h in sizes), sizes
    captions = [c.text for c in browser.find_elements(By.TAG_NAME, "figcaption")]
    assert not [c for c in captions if c.startswith(("de-", "twin-"))], captions
    for want in ("bearing diagnosis", "order spectrum of the measured shaft", "TSA residual of each shaft"):
        assert any(want in c for c in captions), (want, captions)
    body = browser.find_element(By.TAG_NAME, "body").text
    assert '"gearbox":' not in body and "download summary.json" in body
    # the screenshots: the summary section, and the three diagnosis figures
    shots = {"summary": browser.find_element(By.ID, "summary").screenshot_as_png}
    for name in SHOTS[1:]:
        fig = browser.find_element(By.CSS_SELECTOR, f"figure img[alt='de-{name}']")
        browser.execute_script("arguments[0].scrollIntoView()", fig)
        shots[name] = fig.screenshot_as_png
    target = os.environ.get("GEARWATCH_REPORT_SCREENSHOTS")
    for name, png in shots.items():
        w, h, spread = _png_size(png)
        assert w > 300 and h > 100 and spread > 10, (name, w, h, spread)  # drawn, not a blank box
        if target:
            Path(target).mkdir(parents=True, exist_ok=True)
            (Path(target) / f"report-{name}.png").write_bytes(png)
            continue
        docs = DOCS / f"report-{name}.png"
        assert docs.exists(), f"{docs} is missing: run this test with GEARWATCH_REPORT_SCREENSHOTS=docs/figures"
        dw, dh, _ = _png_size(docs.read_bytes())
        assert dw == w and abs(dh - h) <= 0.15 * h, (name, (w, h), (dw, dh))
