"""The dashboard in headless Debian Chromium (selenium + chromedriver): an alarm posted by a
client appears live, its image shows, "confirm" changes its state in the database; a screenshot
is saved to tests/gcs/artifacts/dashboard.png."""

from __future__ import annotations

import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

from firesight.gcs.client import GcsClient
from firesight.gcs.store import Store
from firesight.types import Alarm, Detection

from .conftest import ARTIFACTS, LiveServer

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
DRIVER = shutil.which("chromedriver")


@pytest.fixture
def browser():  # type: ignore[no-untyped-def]
    if CHROMIUM is None or DRIVER is None:
        pytest.skip("Debian chromium and chromium-driver are not installed")
    webdriver = pytest.importorskip("selenium.webdriver")
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    profile = tempfile.mkdtemp(prefix="fs-chromium-")
    for flag in ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                 "--disable-quic", "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--window-size=1400,1000",
                 f"--user-data-dir={profile}"]:
        opts.add_argument(flag)
    drv = webdriver.Chrome(service=Service(DRIVER), options=opts)
    drv.set_page_load_timeout(30)
    yield drv
    drv.quit()
    shutil.rmtree(profile, ignore_errors=True)


def _fire_image() -> np.ndarray:
    img = np.full((120, 160, 3), (40, 70, 40), np.uint8)
    img[50:90, 60:110] = (255, 140, 20)
    return img


def _until(pred, timeout: float = 15.0):  # type: ignore[no-untyped-def]
    end = time.monotonic() + timeout
    last = None
    while time.monotonic() < end:
        try:
            last = pred()
            if last:
                return last
        except Exception:  # element not there yet
            pass
        time.sleep(0.1)
    raise AssertionError("timed out waiting in the browser")


def test_dashboard_live_confirm(server: LiveServer, browser, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    from selenium.webdriver.common.by import By

    browser.get(f"{server.url}/#token={server.operator}")
    _until(lambda: browser.find_element(By.ID, "live").text == "live")
    assert browser.find_elements(By.CSS_SELECTOR, "#alarms tbody tr") == []
    # a UAV posts an alarm through its outbox while the page is open
    client = GcsClient(server.url, server.uav, tmp_path / "uav.outbox")
    det = Detection("fire", 5, (60, 50, 50, 40), 2000, 0.93, (85.0, 70.0))
    client.send(Alarm("ui-1", "uav-1", 1000.0, state="confirmed", track_id=5,
                      position=(120.0, 80.0), position_sigma=6.0, detections=(det,),
                      evidence=(_fire_image(),), message="browser test"),
                uav_position=(100.0, 40.0, 60.0))
    assert client.flush(15)
    client.close()
    row = _until(lambda: browser.find_element(By.CSS_SELECTOR, 'tr[data-alarm-id="ui-1"]'))
    thumb = row.find_element(By.CSS_SELECTOR, "img.thumb")
    _until(lambda: browser.execute_script(
        "return arguments[0].complete && arguments[0].naturalWidth", thumb) == 160)
    row.click()
    _until(lambda: browser.find_element(By.ID, "d-id").text == "ui-1")
    ev = _until(lambda: browser.find_element(By.CSS_SELECTOR, "#d-images img"))
    _until(lambda: browser.execute_script("return arguments[0].naturalWidth", ev) == 160)
    rects = browser.find_elements(By.CSS_SELECTOR, "#d-images svg rect.det")
    assert len(rects) == 1 and rects[0].get_attribute("width") == "50"
    assert browser.find_elements(By.CSS_SELECTOR, "#map circle.fire")
    _until(lambda: browser.find_elements(By.CSS_SELECTOR, "#map polyline.track"))
    assert browser.find_element(By.ID, "d-status").text == "new"
    browser.find_element(By.ID, "btn-confirm").click()
    _until(lambda: browser.find_element(By.ID, "d-status").text == "confirmed")
    _until(lambda: browser.find_element(
        By.CSS_SELECTOR, 'tr[data-alarm-id="ui-1"]').get_attribute("data-status") == "confirmed")
    ARTIFACTS.mkdir(exist_ok=True)
    shot = ARTIFACTS / "dashboard.png"
    browser.save_screenshot(str(shot))
    assert shot.stat().st_size > 10_000
    s = Store(server.db)
    a = s.get_alarm("ui-1")
    s.close()
    assert a is not None and a["status"] == "confirmed" and a["status_by"] == "op1"
    assert a["status_changes"][0]["by"] == "op1"
