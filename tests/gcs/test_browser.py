"""The dashboard in headless Debian Chromium (selenium + chromedriver): an alarm posted by a
client appears live with its incident, its image shows, it is on the Leaflet map in WGS84 (the
tile server unreachable: the offline grid layer), "confirm" changes its state in the database,
deep links with a token open the right page, the header's export links work in private mode;
screenshots are saved to tests/gcs/artifacts/."""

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

from .conftest import ARTIFACTS, LiveServer, live_server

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
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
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


@pytest.fixture
def mapped(tmp_path: Path) -> LiveServer:
    """A station with an origin and an unreachable tile server (port 9, discard)."""
    srv = live_server(tmp_path, "--origin", "42.0,-8.0", "--tiles",
                      "http://127.0.0.1:9/{z}/{x}/{y}.png")
    yield srv
    srv.stop()


def _console_errors(browser) -> list[str]:  # type: ignore[no-untyped-def]
    try:
        logs = browser.get_log("browser")
    except Exception:
        return []
    return [e["message"] for e in logs if e.get("level") == "SEVERE"
            and "127.0.0.1:9/" not in e["message"]]  # the unreachable tiles are expected


def test_dashboard_live_confirm(mapped: LiveServer, browser, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    from selenium.webdriver.common.by import By

    server = mapped
    browser.get(f"{server.url}/#token={server.operator}")
    _until(lambda: browser.find_element(By.ID, "live").text == "live")
    assert browser.find_elements(By.CSS_SELECTOR, "#alarms tbody tr") == []
    # a UAV posts an alarm through its outbox while the page is open
    client = GcsClient(server.url, server.uav, tmp_path / "uav.outbox")
    det = Detection("fire", 5, (60, 50, 50, 40), 2000, 0.93, (85.0, 70.0))
    client.send(Alarm("uav-1-ui1", "uav-1", 1000.0, state="confirmed", track_id=5,
                      position=(120.0, 80.0), position_sigma=6.0, detections=(det,),
                      evidence=(_fire_image(),), message="browser test"),
                uav_position=(100.0, 40.0, 60.0))
    assert client.flush(15)
    client.close()
    irow = _until(lambda: browser.find_element(By.CSS_SELECTOR, "#incidents tr[data-incident-id]"))
    assert irow.find_element(By.CSS_SELECTOR, "td:nth-child(4)").text == "1"
    # the live page re-renders its rows on updates: find them afresh at each try (a row found
    # once can be replaced before it is clicked: StaleElementReferenceException)
    row_css = 'tr[data-alarm-id="uav-1-ui1"]'
    _until(lambda: browser.execute_script(
        "return arguments[0].complete && arguments[0].naturalWidth",
        browser.find_element(By.CSS_SELECTOR, f"{row_css} img.thumb")) == 160)
    _until(lambda: browser.find_element(By.CSS_SELECTOR, row_css).click() or True)
    _until(lambda: browser.find_element(By.ID, "d-id").text == "uav-1-ui1")
    ev = _until(lambda: browser.find_element(By.CSS_SELECTOR, "#d-images img"))
    _until(lambda: browser.execute_script("return arguments[0].naturalWidth", ev) == 160)
    rects = browser.find_elements(By.CSS_SELECTOR, "#d-images svg rect.det")
    assert len(rects) == 1 and rects[0].get_attribute("width") == "50"
    # the Leaflet map: the fire, its incident with the uncertainty circle, the UAV track, and
    # the offline grid after the tile server failed
    _until(lambda: browser.find_elements(By.CSS_SELECTOR,
                                         '#map path.fire[data-alarm-id="uav-1-ui1"]'))
    _until(lambda: browser.find_elements(By.CSS_SELECTOR, "#map path.incident"))
    _until(lambda: browser.find_elements(By.CSS_SELECTOR, "#map path.incident-sigma"))
    _until(lambda: browser.find_elements(By.CSS_SELECTOR, "#map path.track"))
    _until(lambda: browser.find_elements(By.CSS_SELECTOR, "#map canvas.leaflet-tile"))
    assert "offline" in browser.find_element(By.ID, "map-frame").text
    # the layer switcher is a text label (the package ships no image files)
    toggle = browser.find_element(By.CSS_SELECTOR, ".leaflet-control-layers-toggle")
    assert browser.execute_script(
        "return getComputedStyle(arguments[0], '::after').content", toggle) == '"Layers"'
    assert browser.execute_script(
        "return getComputedStyle(arguments[0]).backgroundImage", toggle) == "none"
    # local (120 E, 80 N) m from the origin 42, -8 shown in WGS84
    shown = browser.find_element(By.CSS_SELECTOR, "#d-info").text
    assert "42.00072" in shown and "-7.99855" in shown, shown
    assert browser.find_element(By.ID, "d-status").text == "new"
    browser.find_element(By.ID, "btn-confirm").click()
    _until(lambda: browser.find_element(By.ID, "d-status").text == "confirmed")
    _until(lambda: browser.find_element(
        By.CSS_SELECTOR, 'tr[data-alarm-id="uav-1-ui1"]').get_attribute("data-status")
        == "confirmed")
    ARTIFACTS.mkdir(exist_ok=True)
    shot = ARTIFACTS / "dashboard.png"
    browser.save_screenshot(str(shot))
    assert shot.stat().st_size > 10_000
    s = Store(server.db)
    a = s.get_alarm("uav-1-ui1")
    inc_id = a["incident_id"] if a else None
    s.close()
    assert a is not None and a["status"] == "confirmed" and a["status_by"] == "op1"
    assert a["status_changes"][0]["by"] == "op1"
    # the incident page by deep link, token first: confirm the incident there
    browser.get(f"{server.url}/#token={server.operator}&/incident/{inc_id}")
    _until(lambda: browser.find_element(By.ID, "i-id").text == inc_id)
    assert "#token" not in browser.current_url and browser.current_url.endswith(inc_id)
    assert browser.find_elements(By.CSS_SELECTOR, '#i-alarms li[data-alarm-id="uav-1-ui1"]')
    browser.find_element(By.ID, "i-confirm").click()
    _until(lambda: browser.find_element(By.ID, "i-status").text == "confirmed")
    browser.save_screenshot(str(ARTIFACTS / "incident.png"))
    assert _console_errors(browser) == []


def test_private_mode_links_and_deep_link(tmp_path: Path, browser) -> None:  # type: ignore[no-untyped-def]
    """--private: the header's GeoJSON/CSV links carry the token (they used to 401), and
    ``#token=…&/alarm/ID`` opens the alarm."""
    import httpx
    from selenium.webdriver.common.by import By

    srv = live_server(tmp_path, "--private", "--tiles", "none")
    try:
        r = httpx.post(srv.url + "/api/v1/alarms", headers={"Authorization": f"Bearer {srv.uav}"},
                       json={"alarm_id": "uav-1-p1", "uav_id": "uav-1", "t": 5.0})
        assert r.status_code == 201
        browser.get(f"{srv.url}/#token={srv.operator}&/alarm/uav-1-p1")
        _until(lambda: browser.find_element(By.ID, "d-id").text == "uav-1-p1")
        for name in ("GeoJSON", "CSV"):
            href = browser.find_element(By.LINK_TEXT, name).get_attribute("href")
            assert "access_token=" in href
            assert httpx.get(href).status_code == 200
        assert "no position" in browser.find_element(By.ID, "d-info").text
        assert browser.find_elements(By.CSS_SELECTOR, "#map canvas.leaflet-tile")  # offline
    finally:
        srv.stop()
